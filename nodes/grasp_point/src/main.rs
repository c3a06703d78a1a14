//! grasp_point: for every checked frame with an object, scores the object's 10x10 px patches (shape context
//! + the trained classifier) and publishes the best grasp pixels as pincer_msgs/GraspCandidates.
use anyhow::Result;
use clap::Parser;
use futures::StreamExt;
use grasp_point::features::{mask_from_contour, PATCH_PX};
use grasp_point::model::{Classifier, Kind};
use opencv::prelude::*;
use pincer_common::image::to_mat;
use pincer_common::msg::pincer::{GraspCandidate, GraspCandidates, ObjectObservation};
use pincer_common::msg::{DiagnosticArray, DiagnosticStatus, Image};
use pincer_common::names;
use pincer_common::pair::StampPairs;
use pincer_common::ros::{diag_status, diagnostics_publisher, qos};
use pincer_common::{NodeArgs, PincerNode};
use std::path::PathBuf;

#[derive(Parser)]
#[command(about = "Scores the object's patches with the grasp-point classifier (shape context + SVM or LR) and publishes the best grasp pixels")]
struct Cli {
    #[command(flatten)]
    node: NodeArgs,
}

fn main() {
    pincer_common::ros::run_node("grasp_point", run(Cli::parse()));
}

async fn run(cli: Cli) -> Result<()> {
    use grasp_point::GraspPointConfig;
    let (mut n, cfg) = PincerNode::start_config::<GraspPointConfig>("grasp_point", &cli.node, &GraspPointConfig::READ_ONLY)?;
    let mut kind = Kind::parse(&cfg.classifier).map_err(anyhow::Error::msg)?;
    let (mut top_k, mut consensus_k) = (cfg.top_k as usize, cfg.consensus_k as usize);
    let model_dir = PathBuf::from(&cfg.model_dir);
    let mut model = Classifier::load(&model_dir, kind)?;
    let mut seen = n.live.version();
    let img_sub = n.subscribe::<Image>(names::IMAGE, Image::TYPE, &qos::sensor(3))?;
    let obs_sub = n.subscribe::<ObjectObservation>(names::OBSERVATION, ObjectObservation::TYPE, &qos::reliable(10))?;
    let out = n.publisher::<GraspCandidates>(names::GRASP_CANDIDATES, GraspCandidates::TYPE, &qos::reliable(10))?;
    let diag = diagnostics_publisher(&mut n)?;
    n.log.info(format!(
        "grasp_point up: {} classifier{} from {}, candidates on {}",
        kind.name(),
        if model.compact.is_some() { " (and its compact-footprint model)" } else { "" },
        cfg.model_dir,
        names::GRASP_CANDIDATES
    ));
    // frames pair by stamp and the oldest are evicted: forged future stamps would evict every real frame
    let future = pincer_common::ros::FutureStamps::new(&n.clock, &n.log);
    let img_s = future.stream(names::IMAGE, img_sub.async_stream());
    let obs_s = future.stream(names::OBSERVATION, obs_sub.async_stream());
    futures::pin_mut!(img_s, obs_s);
    let mut tick = tokio::time::interval(std::time::Duration::from_secs_f64(cfg.diagnostics_period_s.max(0.05)));
    // frames wait here (by stamp) until both their image and their observation are in
    let mut pairs: StampPairs<Image, ObjectObservation> = StampPairs::new(6);
    let (mut frames, mut scored, mut errors, mut ms_sum, mut last_error) = (0u64, 0u64, 0u64, 0.0f64, String::new());
    let mut compact_frames = 0u64;
    let mut gaps = pincer_common::rate::FrameGaps::new(cfg.camera_hz);
    let mut jumps = pincer_common::ros::ClockJumps::new(&n.clock, &n.log, "the frames waiting for their pair");
    loop {
        if jumps.ran_back() {
            pairs.clear();
        }
        let pair: Option<(Image, ObjectObservation)>;
        tokio::select! {
            _ = pincer_common::ros::shutdown_signal() => break,
            Some((m, _)) = img_s.next() => { gaps.observe(m.header.stamp.to_nanos()); pair = pairs.push_a(m.header.stamp.to_nanos(), m); }
            Some((m, _)) = obs_s.next() => { pair = pairs.push_b(m.header.stamp.to_nanos(), m); }
            _ = tick.tick() => {
                let slow = gaps.warning();
                let level = if errors > 0 || frames == 0 || slow.is_some() { DiagnosticStatus::WARN } else { DiagnosticStatus::OK };
                let msg = if !last_error.is_empty() { last_error.clone() } else if let Some(w) = slow { w } else if frames == 0 { "no frames yet".into() } else { format!("{scored} frames scored") };
                let mut values = vec![("frames", frames.to_string()), ("scored", scored.to_string()), ("errors", errors.to_string()),
                              ("mean_ms", format!("{:.2}", if scored > 0 { ms_sum / scored as f64 } else { 0.0 })), ("classifier", kind.name().to_string()), ("compact_frames", compact_frames.to_string())];
                values.push(("future_stamps_dropped", future.dropped().to_string()));
                values.extend(gaps.values());
                let _ = diag.async_publish(DiagnosticArray { header: n.header(""), status: vec![diag_status(level, "grasp_point: candidates", &msg, &values)] }).await;
                continue
            }
        }
        let Some((img, obs)) = pair else { continue };
        // a classifier switch loads its model; a model that does not load leaves the old one in use
        n.live.apply_changed(&mut seen, &n.log, "this frame", |c: GraspPointConfig| {
            let k = Kind::parse(&c.classifier)?;
            if k != kind {
                model = Classifier::load(&model_dir, k).map_err(|e| e.to_string())?;
                kind = k;
            }
            (top_k, consensus_k) = (c.top_k as usize, c.consensus_k as usize);
            Ok(())
        });
        frames += 1;
        let mut msg = GraspCandidates {
            header: obs.header.clone(),
            classifier: kind.name().into(),
            threshold: model.elongated.meta.threshold,
            observation_status: obs.status,
            patch_px: PATCH_PX as u32,
            patches: 0,
            scoring_ms: 0.0,
            grasp_u: 0.0,
            grasp_v: 0.0,
            consensus_k: consensus_k as u32,
            candidates: vec![],
        };
        let has_object = obs.sees_object() && obs.contour.len() >= 3;
        if has_object {
            let t0 = std::time::Instant::now();
            let res = to_mat(&img).map_err(|e| anyhow::anyhow!("{e}")).and_then(|bgr| {
                let contour: Vec<(i32, i32)> = obs.contour.iter().map(|q| (q.x.round() as i32, q.y.round() as i32)).collect();
                let mask = mask_from_contour(bgr.cols(), bgr.rows(), &contour)?;
                let s = grasp_point::score_frame(&model, &bgr, &mask)?;
                let g = grasp_point::grasp_pixel(&s.candidates, &mask, consensus_k);
                Ok((s, g))
            });
            match res {
                Ok((s, g)) => {
                    let c = s.candidates;
                    if s.by_compact_model {
                        compact_frames += 1;
                    }
                    if let Some((u, v)) = g {
                        msg.grasp_u = u;
                        msg.grasp_v = v;
                    }
                    let ms = t0.elapsed().as_secs_f64() * 1e3;
                    ms_sum += ms;
                    scored += 1;
                    msg.patches = c.len() as u32;
                    msg.scoring_ms = ms as f32;
                    msg.candidates = c
                        .iter()
                        .take(top_k)
                        .map(|x| GraspCandidate { u: x.u, v: x.v, patch_u: x.patch.x, patch_v: x.patch.y, score: x.score })
                        .collect();
                    last_error.clear();
                }
                Err(e) => {
                    errors += 1;
                    last_error = format!("frame not scored: {e:#}");
                    n.log.error(last_error.clone());
                }
            }
        }
        let _ = out.async_publish(msg).await;
    }
    n.log.info("grasp_point: shutting down");
    Ok(())
}
