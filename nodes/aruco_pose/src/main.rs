//! aruco_pose: ArUco markers in every checked camera frame, pose by solvePnP (IPPE_SQUARE) with the live
//! camera_info. Publishes every frame's detections (pincer_msgs/MarkerDetections, empty when none), the
//! nearest marker as geometry_msgs/PoseStamped, and a /tf frame `aruco_<id>` per marker.
use anyhow::Result;
use aruco_pose::{estimate_pose, Detector};
use clap::Parser;
use futures::StreamExt;
use pincer_common::image::{to_mat, Pinhole};
use pincer_common::msg::pincer::{MarkerDetections, MarkerPose};
use pincer_common::msg::{CameraInfo, DiagnosticArray, DiagnosticStatus, Image, PoseStamped, TFMessage, TransformStamped};
use pincer_common::names;
use pincer_common::ros::{diag_status, diagnostics_publisher, qos};
use pincer_common::tf::{from_iso, to_pose};
use pincer_common::{NodeArgs, PincerNode};

#[derive(Parser)]
#[command(about = "Detects ArUco markers and estimates their pose with the camera_info intrinsics")]
struct Cli {
    #[command(flatten)]
    node: NodeArgs,
}

fn main() {
    pincer_common::ros::run_node("aruco_pose", run(Cli::parse()));
}

async fn run(cli: Cli) -> Result<()> {
    use aruco_pose::ArucoConfig;
    let (mut n, cfg) = PincerNode::start_config::<ArucoConfig>("aruco_pose", &cli.node, &ArucoConfig::READ_ONLY)?;
    // the dictionary, the marker side and the /tf frames change at run time (`param set`), from the next frame
    let (mut dict, mut side) = (cfg.dictionary.clone(), cfg.marker_side);
    let mut detector = Detector::new(&dict)?;
    let mut seen_params = n.live.version();
    let img_sub = n.subscribe::<Image>(names::IMAGE, Image::TYPE, &qos::sensor(2))?;
    let ci_sub = n.subscribe::<CameraInfo>(names::CAMERA_INFO, CameraInfo::TYPE, &qos::sensor(5))?;
    let det_pub = n.publisher::<MarkerDetections>(names::MARKER_DETECTIONS, MarkerDetections::TYPE, &qos::reliable(10))?;
    let pose_pub = n.publisher::<PoseStamped>(names::MARKER_POSE, PoseStamped::TYPE, &qos::reliable(10))?;
    let tf_pub = n.publisher::<TFMessage>("/tf", TFMessage::TYPE, &qos::reliable(100))?;
    let diag = diagnostics_publisher(&mut n)?;
    let (mut publish_tf, mut prefix) = (cfg.publish_tf, cfg.frame_prefix.clone());
    n.log.info(format!("aruco_pose up: dictionary {dict}, marker side {side} m"));
    let future = pincer_common::ros::FutureStamps::new(&n.clock, &n.log);
    let imgs = future.stream(names::IMAGE, img_sub.async_stream());
    let infos = pincer_common::ros::readable(ci_sub.async_stream());
    futures::pin_mut!(imgs, infos);
    let mut tick = tokio::time::interval(std::time::Duration::from_secs_f64(cfg.diagnostics_period_s.max(0.05)));
    let mut info: Option<CameraInfo> = None;
    let (mut frames, mut seen, mut last_error) = (0u64, 0u64, String::new());
    let mut gaps = pincer_common::rate::FrameGaps::new(cfg.camera_hz);
    let name = "aruco_pose: markers";
    loop {
        tokio::select! {
            _ = pincer_common::ros::shutdown_signal() => break,
            Some((ci, _)) = infos.next() => info = Some(ci),
            Some((img, _)) = imgs.next() => {
                gaps.observe(img.header.stamp.to_nanos());
                n.live.apply_changed(&mut seen_params, &n.log, "this frame", |c: ArucoConfig| {
                    if c.dictionary != dict {
                        detector = Detector::new(&c.dictionary).map_err(|e| e.to_string())?;
                    }
                    (dict, side, publish_tf, prefix) = (c.dictionary, c.marker_side, c.publish_tf, c.frame_prefix);
                    Ok(())
                });
                // intrinsics: the live camera_info, which must be calibrated
                let k = match info.as_ref().map(Pinhole::from_info) {
                    None => Err("no camera_info received yet: cannot estimate marker poses".to_string()),
                    Some(Err(e)) => Err(format!("{e}: cannot estimate marker poses")),
                    Some(Ok(k)) => Ok(k),
                };
                let k = match k {
                    Ok(k) => k,
                    Err(e) => {
                        if e != last_error {
                            n.log.error(&e);
                            let _ = diag.async_publish(DiagnosticArray { header: n.header(""), status: vec![diag_status(DiagnosticStatus::ERROR, name, &e, &[])] }).await;
                        }
                        last_error = e;
                        continue;
                    }
                };
                let mat = match to_mat(&img) { Ok(m) => m, Err(e) => { n.log.error(format!("frame rejected: {e}")); continue } };
                frames += 1;
                let found = match detector.detect(&mat) { Ok(f) => f, Err(e) => { n.log.error(format!("detection failed: {e}")); continue } };
                let mut out = MarkerDetections { header: img.header.clone(), markers: vec![] };
                let mut tfs = vec![];
                for d in &found {
                    let Ok(mp) = estimate_pose(d, side, &k) else { continue };
                    let iso = nalgebra::Isometry3::from_parts(nalgebra::Translation3::from(mp.position), mp.rotation);
                    let mut corners = [0f32; 8];
                    for (i, c) in d.corners.iter().enumerate() { corners[2 * i] = c.0; corners[2 * i + 1] = c.1; }
                    out.markers.push(MarkerPose { header: img.header.clone(), id: mp.id, dictionary: dict.clone(), side, pose: to_pose(&iso),
                                                  corners, reprojection_error: mp.reprojection_px });
                    tfs.push(TransformStamped { header: img.header.clone(), child_frame_id: format!("{prefix}{}", mp.id), transform: from_iso(&iso) });
                }
                seen += (!out.markers.is_empty()) as u64;
                let nearest = out.markers.iter().min_by(|a, b| {
                    let d = |m: &MarkerPose| m.pose.position.x.powi(2) + m.pose.position.y.powi(2) + m.pose.position.z.powi(2);
                    d(a).total_cmp(&d(b))
                });
                if let Some(m) = nearest {
                    let _ = pose_pub.async_publish(PoseStamped { header: img.header.clone(), pose: m.pose.clone() }).await;
                }
                if publish_tf && !tfs.is_empty() {
                    let _ = tf_pub.async_publish(TFMessage { transforms: tfs }).await;
                }
                let _ = det_pub.async_publish(out).await;
                last_error.clear();
            }
            _ = tick.tick() => {
                let slow = gaps.warning();
                let (level, msg) = if !last_error.is_empty() { (DiagnosticStatus::ERROR, last_error.clone()) }
                    else if let Some(w) = slow { (DiagnosticStatus::WARN, w) }
                    else if frames == 0 { (DiagnosticStatus::WARN, "no frames yet".to_string()) }
                    else { (DiagnosticStatus::OK, format!("markers in {seen} of {frames} frames")) };
                let mut values = vec![("frames", frames.to_string()), ("frames_with_markers", seen.to_string()), ("dictionary", dict.clone()), ("marker_side", side.to_string())];
                values.push(("future_stamps_dropped", future.dropped().to_string()));
                values.extend(gaps.values());
                let _ = diag.async_publish(DiagnosticArray { header: n.header(""), status: vec![diag_status(level, name, &msg, &values)] }).await;
            }
        }
    }
    n.log.info("aruco_pose: shutting down");
    Ok(())
}
