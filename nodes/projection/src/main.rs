//! projection: the grasp pixel (the object's centroid, or grasp_point's grasp pixel) back-projected with the pinhole model at a known
//! depth into the base frame, grasp yaw from the minimum-area rectangle; publishes pincer_msgs/GraspTarget,
//! the grasp as geometry_msgs/PoseStamped and the annotated debug image (sensor_msgs/CompressedImage).
use anyhow::Result;
use clap::Parser;
use futures::StreamExt;
use nalgebra::Vector3;
use pincer_common::image::{to_mat, Pinhole};
use pincer_common::msg::pincer::{GraspCandidates, GraspPlan, GraspTarget, MarkerDetections, ObjectObservation};
use pincer_common::msg::{
    Bytes, CameraInfo, CompressedImage, DiagnosticArray, DiagnosticStatus, Header, Image, PolygonStamped, PoseStamped, TFMessage, Time,
};
use pincer_common::names;
use pincer_common::ros::{diag_status, diagnostics_publisher, qos};
use pincer_common::tf::{pose_to_iso, to_pose, TfBuffer};
use pincer_common::{NodeArgs, PincerNode};
use projection::draw::{annotate, encode, project_base, MarkerAxes, Overlay};
use projection::{grasp, grasp_plane};
use std::collections::BTreeMap;

#[derive(Parser)]
#[command(about = "Back-projects the grasp pixel into the base frame (pinhole model, known depth) and draws the debug image")]
struct Cli {
    #[command(flatten)]
    node: NodeArgs,
}

fn main() {
    pincer_common::ros::run_node("projection", run(Cli::parse()));
}

#[derive(Default)]
struct Pending {
    obs: Option<ObjectObservation>,
    dets: Option<MarkerDetections>,
    cands: Option<GraspCandidates>,
    img: Option<Image>,
    hull: Vec<(i32, i32)>,
    drawn: Option<(Overlay, Pinhole)>,
}

async fn run(cli: Cli) -> Result<()> {
    use projection::ProjectionConfig;
    let (mut n, cfg) = PincerNode::start_config::<ProjectionConfig>("projection", &cli.node, &ProjectionConfig::READ_ONLY)?;
    let (board_z, base) = (cfg.board_plane_z, cfg.base_frame.clone());
    // the others change at run time (`param set`), from the next frame
    let (mut grasp_h, mut tol, mut marker_min_px, mut max_height) =
        (cfg.grasp_height, cfg.tf_tolerance_s, cfg.marker_min_side_px, cfg.max_object_height);
    let (mut debug, mut fmt, mut quality) = (cfg.debug_image, cfg.debug_format.clone(), cfg.debug_jpeg_quality as i32);
    let mut use_candidates = cfg.pixel_source == "grasp_point";
    let mut seen = n.live.version();
    let cand_sub = n.subscribe::<GraspCandidates>(names::GRASP_CANDIDATES, GraspCandidates::TYPE, &qos::reliable(10))?;
    let obs_sub = n.subscribe::<ObjectObservation>(names::OBSERVATION, ObjectObservation::TYPE, &qos::reliable(10))?;
    let det_sub = n.subscribe::<MarkerDetections>(names::MARKER_DETECTIONS, MarkerDetections::TYPE, &qos::reliable(10))?;
    let ws_sub = n.subscribe::<PolygonStamped>(names::WORKSPACE, PolygonStamped::TYPE, &qos::reliable(10))?;
    let img_sub = n.subscribe::<Image>(names::IMAGE, Image::TYPE, &qos::sensor(3))?;
    let ci_sub = n.subscribe::<CameraInfo>(names::CAMERA_INFO, CameraInfo::TYPE, &qos::sensor(5))?;
    let tf_sub = n.subscribe::<TFMessage>("/tf", TFMessage::TYPE, &qos::reliable(100))?;
    let plan_sub = n.subscribe::<GraspPlan>(names::GRASP_PLAN, GraspPlan::TYPE, &qos::reliable(10))?;
    let mut draw_top = cfg.plan_draw_top as usize;
    let tfs_sub = n.subscribe::<TFMessage>("/tf_static", TFMessage::TYPE, &qos::latched())?;
    let target_pub = n.publisher::<GraspTarget>(names::GRASP_TARGET, GraspTarget::TYPE, &qos::reliable(10))?;
    let pose_pub = n.publisher::<PoseStamped>(names::GRASP_POSE, PoseStamped::TYPE, &qos::reliable(10))?;
    let dbg_pub = n.publisher::<CompressedImage>(names::DEBUG_IMAGE, CompressedImage::TYPE, &qos::sensor(2))?;
    let diag = diagnostics_publisher(&mut n)?;
    n.log.info(format!("projection up: grasp targets on {} in '{base}'", names::GRASP_TARGET));
    // frames are stored by stamp and the oldest evicted: forged future stamps would evict every real frame
    let future = pincer_common::ros::FutureStamps::new(&n.clock, &n.log);
    let (obs_s, det_s, img_s, ci_s, tf_s, tfs_s) = (
        future.stream(names::OBSERVATION, obs_sub.async_stream()),
        future.stream(names::MARKER_DETECTIONS, det_sub.async_stream()),
        future.stream(names::IMAGE, img_sub.async_stream()),
        pincer_common::ros::readable(ci_sub.async_stream()),
        pincer_common::ros::readable(tf_sub.async_stream()),
        pincer_common::ros::readable(tfs_sub.async_stream()),
    );
    let (ws_s, cand_s, plan_s) = (
        future.stream(names::WORKSPACE, ws_sub.async_stream()),
        future.stream(names::GRASP_CANDIDATES, cand_sub.async_stream()),
        pincer_common::ros::readable(plan_sub.async_stream()),
    );
    futures::pin_mut!(obs_s, det_s, img_s, ci_s, tf_s, tfs_s, ws_s, cand_s, plan_s);
    // grasp_exec's newest plan: drawn on every frame until the next one (it is in base, so any view can show it)
    let mut plan: Option<GraspPlan> = None;
    let mut tick = tokio::time::interval(std::time::Duration::from_secs_f64(cfg.diagnostics_period_s.max(0.05)));
    let mut tf = TfBuffer::default();
    let mut info: Option<CameraInfo> = None;
    let mut pending: BTreeMap<i64, Pending> = BTreeMap::new();
    let (mut targets, mut skipped, mut last_error) = (0u64, 0u64, String::new());
    let mut jumps = pincer_common::ros::ClockJumps::new(&n.clock, &n.log, "the waiting frames and the dynamic transforms");
    loop {
        if jumps.ran_back() {
            pending.clear();
            tf.clear_dynamic();
        }
        let stamp: Option<i64>;
        tokio::select! {
            _ = pincer_common::ros::shutdown_signal() => break,
            Some((m, _)) = tf_s.next() => { tf.insert_msg(&m, false); continue }
            Some((m, _)) = tfs_s.next() => { tf.insert_msg(&m, true); continue }
            Some((m, _)) = ci_s.next() => { info = Some(m); continue }
            Some((m, _)) = plan_s.next() => { plan = Some(m); continue }
            Some((m, _)) = ws_s.next() => {
                if debug { pending.entry(m.header.stamp.to_nanos()).or_default().hull = m.polygon.points.iter().map(|q| (q.x as i32, q.y as i32)).collect(); }
                continue
            }
            Some((m, _)) = obs_s.next() => { let t = m.header.stamp.to_nanos(); pending.entry(t).or_default().obs = Some(m); stamp = Some(t) }
            Some((m, _)) = det_s.next() => { let t = m.header.stamp.to_nanos(); pending.entry(t).or_default().dets = Some(m); stamp = Some(t) }
            Some((m, _)) = cand_s.next() => {
                if !use_candidates { continue }
                let t = m.header.stamp.to_nanos(); pending.entry(t).or_default().cands = Some(m); stamp = Some(t)
            }
            Some((m, _)) = img_s.next() => {
                if !debug { continue }
                let t = m.header.stamp.to_nanos(); pending.entry(t).or_default().img = Some(m); stamp = Some(t)
            }
            _ = tick.tick() => {
                let (level, msg) = if !last_error.is_empty() { (DiagnosticStatus::WARN, last_error.clone()) } else { (DiagnosticStatus::OK, format!("{targets} grasp targets")) };
                let values = [("targets", targets.to_string()), ("skipped", skipped.to_string()), ("pending", pending.len().to_string()),
                              ("future_stamps_dropped", future.dropped().to_string())];
                let _ = diag.async_publish(DiagnosticArray { header: n.header(""), status: vec![diag_status(level, "projection: grasp", &msg, &values)] }).await;
                continue
            }
        }
        let Some(t) = stamp else { continue };
        n.live.apply_changed(&mut seen, &n.log, "this frame", |c: ProjectionConfig| {
            (grasp_h, tol, marker_min_px, max_height) = (c.grasp_height, c.tf_tolerance_s, c.marker_min_side_px, c.max_object_height);
            (debug, fmt, quality) = (c.debug_image, c.debug_format.clone(), c.debug_jpeg_quality as i32);
            (use_candidates, draw_top) = (c.pixel_source == "grasp_point", c.plan_draw_top as usize);
            Ok(())
        });
        // frames older than 8 newer ones never completed: dropped
        while pending.len() > 8 {
            if let Some((_, e)) = pending.pop_first() {
                if e.drawn.is_none() {
                    skipped += 1;
                }
            }
        }
        let Some(e) = pending.get_mut(&t) else { continue };
        // the grasp target goes out as soon as the frame's observation and marker detections are in;
        // the debug image follows when the frame's image is there too
        if e.drawn.is_none() && e.obs.is_some() && e.dets.is_some() && (!use_candidates || e.cands.is_some()) {
            let (obs, dets, cands) = (e.obs.take().unwrap(), e.dets.take().unwrap(), e.cands.take());
            let Some(k) = info.as_ref().and_then(|ci| Pinhole::from_info(ci).ok()) else {
                last_error = "no calibrated camera_info: cannot project".into();
                skipped += 1;
                pending.remove(&t);
                continue;
            };
            let cam = match tf.lookup(&base, &obs.header.frame_id, Some(&obs.header.stamp), tol) {
                Ok(c) => c,
                Err(err) => {
                    last_error = format!("tf {base} <- {}: {err}", obs.header.frame_id);
                    skipped += 1;
                    pending.remove(&t);
                    continue;
                }
            };
            let mut overlay = Overlay {
                hull: std::mem::take(&mut e.hull),
                contour: obs.contour.iter().map(|p| (p.x as i32, p.y as i32)).collect(),
                lines: vec![format!("t={:.2}  {}", Time::to_sec(&obs.header.stamp), obs.status_text)],
                ..Default::default()
            };
            if let Some(pl) = &plan {
                for (i, g) in pl.grasps.iter().enumerate().take(draw_top) {
                    let (d, e) = (
                        Vector3::new(g.closing_angle.cos(), g.closing_angle.sin(), 0.0),
                        Vector3::new(-g.closing_angle.sin(), g.closing_angle.cos(), 0.0),
                    );
                    let c = Vector3::new(g.x, g.y, g.z);
                    let foot = |sign: f64| -> Option<[(f64, f64); 4]> {
                        let (s0, s1, hw) = (sign * pl.jaw_opening / 2.0, sign * (pl.jaw_opening / 2.0 + pl.finger_thickness), pl.finger_width / 2.0);
                        let q = |s: f64, t: f64| project_base(&k, &cam, &(c + d * s + e * t));
                        Some([q(s0, -hw)?, q(s1, -hw)?, q(s1, hw)?, q(s0, hw)?])
                    };
                    if let (Some(a), Some(b)) = (foot(1.0), foot(-1.0)) {
                        overlay.planned.push(([a, b], i, pl.chosen == i as i32));
                    }
                }
                if let Some(g) = usize::try_from(pl.chosen).ok().and_then(|i| pl.grasps.get(i)) {
                    overlay.lines.push(format!(
                        "plan ({} att {}): grasp {} of {}, width {:.1} mm, height {}",
                        pl.trial_id,
                        pl.attempt,
                        pl.chosen + 1,
                        pl.grasps.len(),
                        g.width * 1e3,
                        height_text(pl)
                    ));
                } else if !pl.summary.is_empty() {
                    overlay.lines.push(format!("plan ({} att {}): {}", pl.trial_id, pl.attempt, pl.summary.chars().take(90).collect::<String>()));
                    if pl.object_height.is_finite() {
                        overlay.lines.push(format!("object height {} (parallax)", height_text(pl)));
                    }
                }
            }
            overlay.markers = dets
                .markers
                .iter()
                .map(|m| {
                    let iso = pose_to_iso(&m.pose);
                    MarkerAxes { id: m.id, position: iso.translation.vector, rotation: iso.rotation, side: m.side }
                })
                .collect();
            let has_object = obs.sees_object() && obs.area_px > 0.0;
            if has_object {
                // the grasp pixel: grasp_point's (the consensus of its best candidates) when asked for and there is one, else the centroid
                let best = cands.as_ref().filter(|c| !c.candidates.is_empty()).map(|c| ((c.grasp_u, c.grasp_v), c.classifier.clone()));
                let (pixel, pixel_source) = best.unwrap_or(((obs.centroid_u, obs.centroid_v), "centroid".to_string()));
                let rect = contour::RotRect {
                    center: (obs.rect_center_u, obs.rect_center_v),
                    long: obs.rect_long,
                    short: obs.rect_short,
                    angle: obs.rect_angle,
                };
                // depth: the plane of the marker nearest the grasp pixel, else the board plane raised by grasp_height
                let marker = dets.markers.iter().min_by(|a, b| {
                    let d = |m: &pincer_common::msg::pincer::MarkerPose| {
                        let u = (m.corners[0] + m.corners[2] + m.corners[4] + m.corners[6]) as f64 / 4.0;
                        let v = (m.corners[1] + m.corners[3] + m.corners[5] + m.corners[7]) as f64 / 4.0;
                        (u - pixel.0).hypot(v - pixel.1)
                    };
                    d(a).total_cmp(&d(b))
                });
                let marker_z = marker.and_then(|m| {
                    let c = [(m.corners[0], m.corners[1]), (m.corners[2], m.corners[3]), (m.corners[4], m.corners[5]), (m.corners[6], m.corners[7])];
                    projection::marker_plane_z(&cam, &pose_to_iso(&m.pose).translation.vector, &c, board_z, marker_min_px, max_height)
                });
                // then the object's top at grasp_exec's parallax height (its plan of this trial), then the board
                let height = plan.as_ref().map(|pl| pl.object_height);
                let (plane_z, source) = grasp_plane(marker_z, height, board_z, grasp_h);
                match grasp(&k, &cam, pixel, &rect, plane_z, source) {
                    Ok(g) => {
                        let header = Header { stamp: obs.header.stamp.clone(), frame_id: base.clone() };
                        let msg = GraspTarget {
                            header: header.clone(),
                            pose: to_pose(&g.pose),
                            pixel_u: pixel.0,
                            pixel_v: pixel.1,
                            depth: g.depth,
                            depth_source: source.name().into(),
                            plane_z,
                            yaw: g.yaw,
                            width: g.width,
                            observation_status: obs.status,
                            pixel_source: pixel_source.clone(),
                        };
                        let _ = target_pub.async_publish(msg).await;
                        let _ = pose_pub.async_publish(PoseStamped { header, pose: to_pose(&g.pose) }).await;
                        targets += 1;
                        last_error.clear();
                        let y = g.pose.rotation * Vector3::y() * (g.width / 2.0 + 0.01);
                        let c = g.pose.translation.vector;
                        overlay.jaws = project_base(&k, &cam, &(c + y)).zip(project_base(&k, &cam, &(c - y)));
                        overlay.grasp_pixel = Some(pixel);
                        overlay.centroid = Some((obs.centroid_u, obs.centroid_v));
                        overlay.rect = Some(rect);
                        overlay.lines.push(format!(
                            "grasp {:.3} {:.3} {:.3} m  yaw {:.1} deg  width {:.1} mm  Z {:.3} m ({})",
                            c.x,
                            c.y,
                            c.z,
                            g.yaw.to_degrees(),
                            g.width * 1e3,
                            g.depth,
                            source.name()
                        ));
                        overlay.lines.push(format!("grasp pixel ({:.0}, {:.0}) from {pixel_source}", pixel.0, pixel.1));
                    }
                    Err(err) => {
                        last_error = err.to_string();
                        skipped += 1;
                    }
                }
            }
            e.drawn = Some((overlay, k));
        }
        let done = pending.get(&t).is_some_and(|e| e.drawn.is_some() && (!debug || e.img.is_some()));
        if !done {
            continue;
        }
        let e = pending.remove(&t).unwrap();
        if let (Some(img), Some((overlay, k))) = (e.img.filter(|_| debug), e.drawn) {
            if let Ok(mat) = to_mat(&img) {
                if let Ok(Ok(bytes)) = annotate(&mat, &k, &overlay).map(|a| encode(&a, &fmt, quality)) {
                    let _ = dbg_pub.async_publish(CompressedImage { header: img.header.clone(), format: fmt.clone(), data: Bytes(bytes) }).await;
                }
            }
        }
    }
    n.log.info("projection: shutting down");
    Ok(())
}

/// The plan's parallax height for the debug image: "120 +- 2 mm", or "?" when not measured.
fn height_text(pl: &GraspPlan) -> String {
    if !pl.object_height.is_finite() {
        return "?".into();
    }
    if pl.object_height_sigma.is_finite() {
        format!("{:.0} +- {:.0} mm", pl.object_height * 1e3, pl.object_height_sigma * 1e3)
    } else {
        format!("{:.0} mm", pl.object_height * 1e3)
    }
}
