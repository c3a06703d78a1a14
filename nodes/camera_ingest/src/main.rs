//! camera_ingest: validates the hand camera stream (encoding, size/step/data, stamp, calibrated and paired
//! camera_info), republishes checked frames, reports rate, drops and rejections on /diagnostics.
use anyhow::Result;
use camera_ingest::{rate, Checker};
use clap::Parser;
use futures::StreamExt;
use pincer_common::image::from_mat;
use pincer_common::msg::{CameraInfo, DiagnosticArray, DiagnosticStatus, Header, Image};
use pincer_common::names;
use pincer_common::ros::{diag_status, diagnostics_publisher, qos, SteadyStream};
use pincer_common::{NodeArgs, PincerNode};
use std::collections::{BTreeMap, VecDeque};

#[derive(Parser)]
#[command(about = "Validates the hand camera stream and republishes checked frames")]
struct Cli {
    #[command(flatten)]
    node: NodeArgs,
}

fn main() {
    pincer_common::ros::run_node("camera_ingest", run(Cli::parse()));
}

async fn run(cli: Cli) -> Result<()> {
    let mut n = PincerNode::start("camera_ingest", &camera_ingest::IngestConfig::defaults(), &cli.node)?;
    n.document(&camera_ingest::IngestConfig::docs());
    let cfg = camera_ingest::IngestConfig::from_params(&n.params)?;
    // the simulator's camera streams flow while it runs: readers made again when they hear nothing (SteadyStream)
    let img_sub = SteadyStream::<Image>::subscribe(&mut n, names::CAMERA_RAW, Image::TYPE, &qos::sensor(5))?;
    let ci_sub = SteadyStream::<CameraInfo>::subscribe(&mut n, names::CAMERA_RAW_INFO, CameraInfo::TYPE, &qos::sensor(10))?;
    let img_pub = n.publisher::<Image>(names::IMAGE, Image::TYPE, &qos::sensor(5))?;
    let ci_pub = n.publisher::<CameraInfo>(names::CAMERA_INFO, CameraInfo::TYPE, &qos::sensor(5))?;
    let diag = diagnostics_publisher(&mut n)?;
    let expected = cfg.camera_hz;
    n.log.info(format!("camera_ingest up: {} -> {}", names::CAMERA_RAW, names::IMAGE));

    let mut checker = Checker::default();
    let (mut received, mut forwarded) = (0u64, 0u64);
    // frames missing between two checked ones (a gap of more than 1.5 periods) count as dropped
    let mut gaps = pincer_common::rate::FrameGaps::new(expected);
    let mut rejected: BTreeMap<&'static str, u64> = BTreeMap::new();
    let mut stamps: VecDeque<f64> = VecDeque::new();
    let mut last_error = String::new();
    // the stamp-order check would refuse every real frame after one forged future stamp
    let future = pincer_common::ros::FutureStamps::new(&n.clock, &n.log);
    let keep = future.clone();
    let imgs = img_sub.spawn_stream(5).filter(move |m: &Image| futures::future::ready(keep.keep(names::CAMERA_RAW, &m.header.stamp)));
    let infos = ci_sub.spawn_stream(10);
    futures::pin_mut!(imgs, infos);
    let mut tick = tokio::time::interval(std::time::Duration::from_secs_f64(cfg.diagnostics_period_s.max(0.05)));
    let name = "camera_ingest: right_hand_camera";
    // an image can arrive before its camera_info: it waits (at most `max_waiting` frames) for the pair
    let mut waiting: VecDeque<Image> = VecDeque::new();
    let max_waiting = 3;
    let mut jumps = pincer_common::ros::ClockJumps::new(&n.clock, &n.log, "the stamp order and the frames waiting for their camera_info");
    loop {
        if jumps.ran_back() {
            checker = Checker::default();
            waiting.clear();
            stamps.clear();
        }
        let mut ready: Vec<(Image, Result<(CameraInfo, Option<opencv::core::Mat>), camera_ingest::Reject>)> = vec![];
        tokio::select! {
            _ = pincer_common::ros::shutdown_signal() => break,
            Some(ci) = infos.next() => {
                let t = ci.header.stamp.clone();
                checker.add_info(ci);
                if let Some(i) = waiting.iter().position(|w| w.header.stamp == t) {
                    // frames older than the paired one never got their camera_info
                    for old in waiting.drain(..i) { let r = checker.check(&old); ready.push((old, r)); }
                    let img = waiting.pop_front().unwrap();
                    let r = checker.check(&img);
                    ready.push((img, r));
                }
            }
            Some(img) = imgs.next() => {
                received += 1;
                match checker.check(&img) {
                    Err(camera_ingest::Reject::Unpaired(..)) | Err(camera_ingest::Reject::NoInfo) => {
                        waiting.push_back(img);
                        while waiting.len() > max_waiting { let old = waiting.pop_front().unwrap(); let r = checker.check(&old); ready.push((old, r)); }
                    }
                    r => ready.push((img, r)),
                }
            }
            _ = tick.tick() => {
                let hz = rate(&stamps);
                let total_rej: u64 = rejected.values().sum();
                let (level, msg) = if received == 0 { (DiagnosticStatus::WARN, "no frames yet".to_string()) }
                    else if expected > 0.0 && hz < 0.8 * expected { (DiagnosticStatus::WARN, format!("rate {hz:.1} Hz below expected {expected:.1} Hz")) }
                    else { (DiagnosticStatus::OK, format!("{hz:.1} Hz")) };
                let mut values = vec![("rate_hz", format!("{hz:.2}")), ("received", received.to_string()), ("forwarded", forwarded.to_string()),
                                      ("dropped", gaps.missed.to_string()), ("rejected", total_rej.to_string()), ("last_error", last_error.clone()),
                                      ("future_stamps_dropped", future.dropped().to_string())];
                let per: Vec<(String, String)> = rejected.iter().map(|(k, v)| (format!("rejected_{k}"), v.to_string())).collect();
                values.extend(per.iter().map(|(k, v)| (k.as_str(), v.clone())));
                let st = diag_status(level, name, &msg, &values);
                let _ = diag.async_publish(DiagnosticArray { header: n.header(""), status: vec![st] }).await;
            }
        }

        for (img, result) in ready {
            match result {
                Ok((ci, mat)) => {
                    gaps.observe(img.header.stamp.to_nanos());
                    stamps.push_back(img.header.stamp.to_sec());
                    while stamps.len() > 50 {
                        stamps.pop_front();
                    }
                    // canonical frames (bgr8/mono8, tight rows) go out as they came, others converted to BGR
                    let out = match mat {
                        None => img,
                        Some(mat) => match from_mat(&mat, Header { stamp: img.header.stamp.clone(), frame_id: img.header.frame_id.clone() }) {
                            Ok(o) => o,
                            Err(e) => {
                                n.log.error(format!("conversion back to Image failed: {e}"));
                                continue;
                            }
                        },
                    };
                    let _ = ci_pub.async_publish(ci).await;
                    let _ = img_pub.async_publish(out).await;
                    forwarded += 1;
                }
                Err(r) => {
                    *rejected.entry(r.kind()).or_default() += 1;
                    last_error = r.to_string();
                    n.log.warn(format!("rejected frame: {r}"));
                    let st = diag_status(
                        DiagnosticStatus::ERROR,
                        name,
                        &format!("rejected frame: {r}"),
                        &[("reason", r.kind().to_string()), ("received", received.to_string()), ("forwarded", forwarded.to_string())],
                    );
                    let _ = diag.async_publish(DiagnosticArray { header: n.header(""), status: vec![st] }).await;
                }
            }
        }
    }
    n.log.info("camera_ingest: shutting down");
    Ok(())
}
