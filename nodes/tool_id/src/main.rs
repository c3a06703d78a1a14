//! tool_id: for every checked frame with an object, the tool's type (PCA + MLP), size class and rule-based grasp
//! region, published as pincer_msgs/ToolClassification.
use anyhow::Result;
use clap::Parser;
use futures::StreamExt;
use grasp_point::features::mask_from_contour;
use opencv::prelude::*;
use pincer_common::image::to_mat;
use pincer_common::msg::pincer::{ObjectObservation, ToolClassification};
use pincer_common::msg::{DiagnosticArray, DiagnosticStatus, Image, Point32};
use pincer_common::names;
use pincer_common::pair::StampPairs;
use pincer_common::ros::{diag_status, diagnostics_publisher, qos};
use pincer_common::{NodeArgs, PincerNode};
use std::path::PathBuf;
use tool_id::model::Model;
use tool_id::{grasp_region, preprocess, refine_mask, SIZES, TOOLS};

#[derive(Parser)]
#[command(about = "Recognises the hand tool on the board (PCA + MLP), its size class and grasp region")]
struct Cli {
    #[command(flatten)]
    node: NodeArgs,
}

fn main() {
    pincer_common::ros::run_node("tool_id", run(Cli::parse()));
}

async fn run(cli: Cli) -> Result<()> {
    use tool_id::ToolIdConfig;
    let (mut n, cfg) = PincerNode::start_config::<ToolIdConfig>("tool_id", &cli.node, &ToolIdConfig::READ_ONLY)?;
    let model = Model::load(&PathBuf::from(&cfg.model_dir))?;
    // classifying costs ~40 ms of CPU a frame (PCA of 4 flips): a rate limit on the frames' stamps leaves the
    // CPU to the simulator when nobody needs every frame (0 = every frame)
    let min_gap = |rate: f64| if rate > 0.0 { (1e9 / rate) as i64 } else { 0 };
    let (mut diff_threshold, mut min_gap_ns) = (cfg.board_distance, min_gap(cfg.max_rate_hz));
    let mut seen = n.live.version();
    let mut last_stamp: Option<i64> = None;
    let img_sub = n.subscribe::<Image>(names::IMAGE, Image::TYPE, &qos::sensor(3))?;
    let obs_sub = n.subscribe::<ObjectObservation>(names::OBSERVATION, ObjectObservation::TYPE, &qos::reliable(10))?;
    let out = n.publisher::<ToolClassification>(names::TOOL_CLASSIFICATION, ToolClassification::TYPE, &qos::reliable(10))?;
    let diag = diagnostics_publisher(&mut n)?;
    n.log.info(format!("tool_id up: model from {}, classifications on {}", cfg.model_dir, names::TOOL_CLASSIFICATION));
    // frames pair by stamp and the oldest are evicted: forged future stamps would evict every real frame
    let future = pincer_common::ros::FutureStamps::new(&n.clock, &n.log);
    let img_s = future.stream(names::IMAGE, img_sub.async_stream());
    let obs_s = future.stream(names::OBSERVATION, obs_sub.async_stream());
    futures::pin_mut!(img_s, obs_s);
    let mut tick = tokio::time::interval(std::time::Duration::from_secs_f64(cfg.diagnostics_period_s.max(0.05)));
    // frames wait here (by stamp) until both their image and their observation are in
    let mut pairs: StampPairs<Image, ObjectObservation> = StampPairs::new(6);
    let mut gaps = pincer_common::rate::FrameGaps::new(cfg.camera_hz);
    let (mut frames, mut classified, mut errors, mut last_error, mut last_tool) = (0u64, 0u64, 0u64, String::new(), String::new());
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
                let msg = if !last_error.is_empty() { last_error.clone() } else if let Some(w) = slow { w } else if frames == 0 { "no frames yet".into() } else { format!("{classified} frames classified, last: {last_tool}") };
                let mut values = vec![("frames", frames.to_string()), ("classified", classified.to_string()), ("errors", errors.to_string())];
                values.push(("future_stamps_dropped", future.dropped().to_string()));
                values.extend(gaps.values());
                let _ = diag.async_publish(DiagnosticArray { header: n.header(""), status: vec![diag_status(level, "tool_id: classification", &msg, &values)] }).await;
                continue
            }
        }
        let Some((img, obs)) = pair else { continue };
        n.live.apply_changed(&mut seen, &n.log, "this frame", |c: ToolIdConfig| {
            (diff_threshold, min_gap_ns) = (c.board_distance, min_gap(c.max_rate_hz));
            Ok(())
        });
        let t = obs.header.stamp.to_nanos();
        // (a stamp going back means the simulation restarted)
        if min_gap_ns > 0 && last_stamp.is_some_and(|l| t >= l && t - l < min_gap_ns) {
            continue;
        }
        last_stamp = Some(t);
        frames += 1;
        let mut msg = ToolClassification {
            header: obs.header.clone(),
            observation_status: obs.status,
            tool_names: TOOLS.iter().map(|s| s.to_string()).collect(),
            ..Default::default()
        };
        if obs.sees_object() && obs.contour.len() >= 3 {
            let res = to_mat(&img).map_err(|e| anyhow::anyhow!("{e}")).and_then(|bgr| {
                let contour: Vec<(i32, i32)> = obs.contour.iter().map(|q| (q.x.round() as i32, q.y.round() as i32)).collect();
                let filled = mask_from_contour(bgr.cols(), bgr.rows(), &contour)?;
                let board = [obs.board_bgr[0] as f64, obs.board_bgr[1] as f64, obs.board_bgr[2] as f64];
                let mask = refine_mask(&bgr, &filled, board, diff_threshold)?;
                let Some((x, clean, frame, area)) = preprocess(&bgr, &mask, model.meta.options.min_area_px)? else { return Ok(None) };
                let pr = model.predict(&x, area)?;
                let r = grasp_region(TOOLS[pr.tool], &clean, &frame, model.meta.options.half_band_px)?;
                Ok(Some((pr, r, area)))
            });
            match res {
                Ok(Some((pr, r, area))) => {
                    classified += 1;
                    msg.has_tool = true;
                    msg.tool = TOOLS[pr.tool].into();
                    last_tool = msg.tool.clone();
                    msg.scores = pr.scores.to_vec();
                    msg.size = SIZES[pr.size].into();
                    msg.area_px = area;
                    (msg.grasp_u, msg.grasp_v) = r.point;
                    msg.rule = r.rule.into();
                    msg.region = r.corners.iter().map(|&(x, y)| Point32 { x: x as f32, y: y as f32, z: 0.0 }).collect();
                    msg.axis_angle = r.angle;
                    last_error.clear();
                }
                Ok(None) => {}
                Err(e) => {
                    errors += 1;
                    last_error = format!("frame not classified: {e:#}");
                    n.log.error(last_error.clone());
                }
            }
        }
        let _ = out.async_publish(msg).await;
    }
    n.log.info("tool_id: shutting down");
    Ok(())
}
