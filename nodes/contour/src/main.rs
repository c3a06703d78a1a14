//! contour: the workspace board and the object on it, for every checked camera frame.
//! Publishes pincer_msgs/ObjectObservation (the focused object, see pincer_msgs/ObjectFocus on /pincer/focus,
//! else the largest), pincer_msgs/DetectedObjects (every object, with ids tracked across frames) and the board
//! hull as geometry_msgs/PolygonStamped (pixels).
use anyhow::Result;
use clap::Parser;
use contour::{Finder, Params, Status};
use futures::StreamExt;
use pincer_common::image::to_mat;
use pincer_common::msg::pincer::{DetectedObject, DetectedObjects, ObjectFocus, ObjectObservation};
use pincer_common::msg::{DiagnosticArray, DiagnosticStatus, Image, Point32, Polygon, PolygonStamped};
use pincer_common::names;
use pincer_common::ros::{diag_status, diagnostics_publisher, qos};
use pincer_common::{NodeArgs, PincerNode};
use std::collections::BTreeMap;

#[derive(Parser)]
#[command(about = "Finds the blue workspace board and the object on it (contour, centroid, area, minimum-area rectangle)")]
struct Cli {
    #[command(flatten)]
    node: NodeArgs,
}

fn main() {
    pincer_common::ros::run_node("contour", run(Cli::parse()));
}

pub fn observation_msg(o: &contour::Observation, header: pincer_common::msg::Header, text: Option<String>) -> ObjectObservation {
    let st = o.status();
    ObjectObservation {
        header,
        status: st as u8,
        status_text: text.unwrap_or_else(|| st.text().to_string()),
        blob_count: o.blob_count as u32,
        area_px: o.area,
        centroid_u: o.centroid.0,
        centroid_v: o.centroid.1,
        rect_center_u: o.rect.center.0,
        rect_center_v: o.rect.center.1,
        rect_long: o.rect.long,
        rect_short: o.rect.short,
        rect_angle: o.rect.angle,
        contour: points(&o.contour),
        board_bgr: [o.board_bgr[0] as f32, o.board_bgr[1] as f32, o.board_bgr[2] as f32],
        board_fraction: o.board_fraction as f32,
    }
}

fn points(c: &[(i32, i32)]) -> Vec<Point32> {
    c.iter().map(|&(x, y)| Point32 { x: x as f32, y: y as f32, z: 0.0 }).collect()
}

/// Every object of one frame with the tracker's ids; the frame status is ObjectObservation's (OK, NO_BOARD,
/// NO_OBJECT, LOW_CONTRAST: an object touching the edge or several of them are per-object facts here).
pub fn objects_msg(
    o: &contour::Observation,
    ids: &[contour::track::Tracked],
    observed_id: u32,
    header: pincer_common::msg::Header,
) -> DetectedObjects {
    let st = match o.status() {
        Status::SeveralBlobs | Status::TouchesEdge => Status::Ok,
        s => s,
    };
    let objects = o
        .objects
        .iter()
        .zip(ids)
        .map(|(b, t)| {
            let (status, text) = if t.touching_ids.len() > 1 {
                (DetectedObject::STATUS_TOUCHING, "objects touching: one blob holds every id in touching_ids")
            } else if b.touches_board_edge || b.touches_image_border {
                (DetectedObject::STATUS_TOUCHES_EDGE, Status::TouchesEdge.text())
            } else {
                (DetectedObject::STATUS_OK, "ok")
            };
            DetectedObject {
                id: t.id,
                status,
                status_text: text.to_string(),
                area_px: b.area,
                centroid_u: b.centroid.0,
                centroid_v: b.centroid.1,
                rect_center_u: b.rect.center.0,
                rect_center_v: b.rect.center.1,
                rect_long: b.rect.long,
                rect_short: b.rect.short,
                rect_angle: b.rect.angle,
                contour: points(&b.contour),
                touching_ids: t.touching_ids.clone(),
            }
        })
        .collect();
    DetectedObjects {
        header,
        status: st as u8,
        status_text: st.text().to_string(),
        objects,
        observed_id,
        board_bgr: [o.board_bgr[0] as f32, o.board_bgr[1] as f32, o.board_bgr[2] as f32],
        board_fraction: o.board_fraction as f32,
    }
}

/// The object asked for on /pincer/focus (a track id), while its track lives.
#[derive(Default)]
struct Focus {
    id: u32,
}

impl Focus {
    /// A new focus; the log line to write.
    fn set(&mut self, id: u32, tracker: &contour::track::Tracker) -> Option<String> {
        if id == self.id {
            return None;
        }
        self.id = id;
        Some(match id {
            ObjectFocus::ID_NONE => "focus: the largest object".to_string(),
            id if tracker.alive(id) => format!("focus: object {id}"),
            id => {
                self.id = ObjectFocus::ID_NONE;
                format!("focus on object {id} refused: no such object in view; the largest is reported")
            }
        })
    }

    /// Makes the focused object the observation's (or none, while it is not in this frame; the largest after
    /// its track ended). The id observed and the status text, when it is not the status's own.
    fn choose(
        &mut self,
        o: &mut contour::Observation,
        ids: &[contour::track::Tracked],
        tracker: &contour::track::Tracker,
        log: &pincer_common::ros::Logger,
    ) -> (u32, Option<String>) {
        if self.id != ObjectFocus::ID_NONE && !tracker.alive(self.id) {
            log.warn(format!("focus on object {} ended: it was not seen for more than track_max_missed frames", self.id));
            self.id = ObjectFocus::ID_NONE;
        }
        if self.id == ObjectFocus::ID_NONE {
            return (ids.first().map(|t| t.id).unwrap_or(0), None);
        }
        match ids.iter().position(|t| t.id == self.id || t.touching_ids.contains(&self.id)) {
            Some(i) => {
                o.report(i);
                let text =
                    (o.status() == Status::SeveralBlobs).then(|| format!("several blobs on the board: the focused object {} is reported", self.id));
                (ids[i].id, text)
            }
            None => {
                o.report_none();
                let text = (o.status() == Status::NoObject).then(|| format!("the focused object {} is not in this frame", self.id));
                (0, text)
            }
        }
    }
}

async fn run(cli: Cli) -> Result<()> {
    let defaults = contour::Params::defaults();
    // the board filter, the object test and the tracker change at run time (`param set`)
    let runtime: Vec<&str> = defaults.iter().map(|(k, _)| *k).filter(|k| !contour::READ_ONLY.contains(k)).collect();
    let mut n =
        PincerNode::start_with_runtime("contour", &defaults, &cli.node, &runtime, |p| Params::from_ros(p).map(|_| ()).map_err(|e| e.to_string()))?;
    n.document(&Params::docs());
    let mut finder = Finder::new(Params::from_ros(&n.params)?)?;
    let (diagnostics_period_s, camera_hz) = (finder.params.diagnostics_period_s, finder.params.camera_hz);
    let mut tracker = contour::track::Tracker::new(finder.params.track_gate_px, finder.params.track_max_missed, finder.params.track_max_shift_px);
    let mut seen = n.live.version();
    let sub = n.subscribe::<Image>(names::IMAGE, Image::TYPE, &qos::sensor(2))?;
    let focus_sub = n.subscribe::<ObjectFocus>(names::FOCUS, ObjectFocus::TYPE, &qos::reliable(10))?;
    let mut focus = Focus::default();
    let obs_pub = n.publisher::<ObjectObservation>(names::OBSERVATION, ObjectObservation::TYPE, &qos::reliable(10))?;
    let objs_pub = n.publisher::<DetectedObjects>(names::OBJECTS, DetectedObjects::TYPE, &qos::reliable(10))?;
    let ws_pub = n.publisher::<PolygonStamped>(names::WORKSPACE, PolygonStamped::TYPE, &qos::reliable(10))?;
    let diag = diagnostics_publisher(&mut n)?;
    n.log.info(format!("contour up: {} -> {}, {}", names::IMAGE, names::OBSERVATION, names::OBJECTS));
    let future = pincer_common::ros::FutureStamps::new(&n.clock, &n.log);
    let frames = future.stream(names::IMAGE, sub.async_stream());
    futures::pin_mut!(frames);
    let focus_msgs = pincer_common::ros::readable(focus_sub.async_stream());
    futures::pin_mut!(focus_msgs);
    let mut tick = tokio::time::interval(std::time::Duration::from_secs_f64(diagnostics_period_s.max(0.05)));
    let mut counts: BTreeMap<&'static str, u64> = BTreeMap::new();
    let (mut frames_n, mut errors, mut ms_sum, mut last_status) = (0u64, 0u64, 0.0f64, None::<Status>);
    let mut gaps = pincer_common::rate::FrameGaps::new(camera_hz);
    loop {
        tokio::select! {
            _ = pincer_common::ros::shutdown_signal() => break,
            Some((f, _)) = focus_msgs.next() => {
                if let Some(line) = focus.set(f.id, &tracker) {
                    n.log.info(line);
                }
            }
            Some((img, _)) = frames.next() => {
                gaps.observe(img.header.stamp.to_nanos());
                if let Some(live) = n.live.changed(&mut seen) {
                    match Params::from_ros(&live).map_err(|e| e.to_string()).and_then(|q| finder.set_params(q).map_err(|e| e.to_string())) {
                        Ok(()) => {
                            tracker.gate_px = finder.params.track_gate_px;
                            tracker.max_missed = finder.params.track_max_missed;
                            tracker.max_shift_px = finder.params.track_max_shift_px;
                            n.log.info("parameters changed: the new values apply from this frame")
                        }
                        Err(e) => n.log.error(format!("parameters not applied: {e}")),
                    }
                }
                let t0 = std::time::Instant::now();
                let result = to_mat(&img).map_err(|e| e.to_string()).and_then(|mat| finder.observe(&mat).map_err(|e| e.to_string()));
                match result {
                    Ok(mut o) => {
                        let ids = tracker.update(&o.objects);
                        let (observed, text) = focus.choose(&mut o, &ids, &tracker, &n.log);
                        ms_sum += t0.elapsed().as_secs_f64() * 1e3;
                        frames_n += 1;
                        let st = o.status();
                        *counts.entry(st.name()).or_default() += 1;
                        if last_status != Some(st) {
                            n.log.info(format!("status: {} (blobs {})", st.text(), o.blob_count));
                            last_status = Some(st);
                        }
                        let hull = Polygon { points: o.hull.iter().map(|&(x, y)| Point32 { x: x as f32, y: y as f32, z: 0.0 }).collect() };
                        let _ = ws_pub.async_publish(PolygonStamped { header: img.header.clone(), polygon: hull }).await;
                        let _ = obs_pub.async_publish(observation_msg(&o, img.header.clone(), text)).await;
                        let _ = objs_pub.async_publish(objects_msg(&o, &ids, observed, img.header.clone())).await;
                    }
                    Err(e) => {
                        errors += 1;
                        n.log.error(format!("frame rejected: {e}"));
                    }
                }
            }
            _ = tick.tick() => {
                let slow = gaps.warning();
                let level = if errors > 0 || frames_n == 0 || slow.is_some() { DiagnosticStatus::WARN } else { DiagnosticStatus::OK };
                let msg = match (slow, last_status) { (Some(w), _) => w, (None, Some(s)) => s.text().to_string(), (None, None) => "no frames yet".into() };
                let mut values = vec![("frames", frames_n.to_string()), ("errors", errors.to_string()),
                                      ("mean_ms", format!("{:.2}", if frames_n > 0 { ms_sum / frames_n as f64 } else { 0.0 }))];
                values.push(("future_stamps_dropped", future.dropped().to_string()));
                values.extend(gaps.values());
                let per: Vec<(String, String)> = counts.iter().map(|(k, v)| (format!("status_{k}"), v.to_string())).collect();
                values.extend(per.iter().map(|(k, v)| (k.as_str(), v.clone())));
                let _ = diag.async_publish(DiagnosticArray { header: n.header(""), status: vec![diag_status(level, "contour: object", &msg, &values)] }).await;
            }
        }
    }
    n.log.info("contour: shutting down");
    Ok(())
}
