//! grasp_exec: the grasp trial as an explicit state machine. On a goal of the Trial action (/pincer/trial):
//! check_reach (is there an object, can the camera and the gripper get to it) -> approach (the approach node's
//! learned stepping) -> observe (grasp pixel from grasp_point or tool_id over a few frames, back-projected with
//! the pinhole model, gripper yaw from the minimum-area rectangle; the grasp patch kept for SIFT) -> descend
//! (motion node: pre-grasp, then a straight line down) -> close (force > 10 % of max, else the attempt failed)
//! -> lift -> recheck (force still there: grasped). A failed attempt releases, re-approaches and re-tracks the
//! patch with SIFT; after `max_attempts` failures one visual-servo attempt grasps under the optical axis once
//! the approach has centred the object. Every wait is bounded on sim time; every trial ends with exactly one
//! result (the action's, also written to `result_dir/<trial_id>.json`); each stage is a feedback message; a
//! cancel stops the arm, opens the gripper and ends the trial with reason `cancelled`.
use anyhow::{anyhow, Result};
use clap::Parser;
use futures::StreamExt;
use grasp_exec::planning::{choose, Choice, FailedGrasps, GripHeights};
use grasp_exec::track::{onto_long_axis, Patch, TrackOptions};
use grasp_exec::trial::{grip_holds, median, Attempt, Reason, Stage, TrialRecord};
use grasp_planner::{Gripper, Plan, PlannerParams, Scene, P2};
use motion::{look_down, Chain, MotionClient};
use nalgebra::{Isometry3, Vector3};
use opencv::core::{Mat, Point, Scalar, Vector as CvVector};
use opencv::prelude::*;
use pincer_common::action::{ActionCaller, FeedbackTx};
use pincer_common::image::{to_mat, Pinhole};
use pincer_common::kinematics::Robot;
use pincer_common::msg::pincer::{
    Approach, ApproachFeedback, ApproachGoal, ApproachResult, GraspCandidates, GraspPlan, GripperCommand, GripperState, MotionGoal, MotionResult,
    ObjectObservation, PlannedGrasp, ToolClassification, Trial, TrialAttempt, TrialFeedback, TrialGoal, TrialResult,
};
use pincer_common::msg::{CameraInfo, DiagnosticArray, DiagnosticStatus, Image, Point as PointMsg, PolygonStamped};
use pincer_common::names;
use pincer_common::ros::{diag_status, diagnostics_publisher, qos, JointCache, SimClock};
use pincer_common::tf::to_pose;
use pincer_common::{NodeArgs, PincerNode};
use projection::parallax::{outline_height, Axis};
use projection::DepthSource;
use ros2_client::ParameterValue as P;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

#[derive(Parser)]
#[command(
    about = "The grasp trial: approach, grasp point, descend, close, force check, lift, recheck, retries with SIFT re-tracking, visual-servo fallback"
)]
struct Cli {
    #[command(flatten)]
    node: NodeArgs,
}

fn main() {
    pincer_common::ros::run_node("grasp_exec", run(Cli::parse()));
}

const KEEP: usize = 30;

#[derive(Default)]
struct Latest {
    obs: BTreeMap<i64, ObjectObservation>,
    cands: BTreeMap<i64, GraspCandidates>,
    tools: BTreeMap<i64, ToolClassification>,
    images: BTreeMap<i64, Image>,
    hulls: BTreeMap<i64, PolygonStamped>,
    info: Option<CameraInfo>,
    gripper: Option<GripperState>,
}

fn keep<T>(m: &mut BTreeMap<i64, T>, n: usize) {
    while m.len() > n {
        m.pop_first();
    }
}

struct Cfg {
    board_z: f64,
    plane_h: f64,
    tcp_h: f64,
    heights: GripHeights,
    approach_h: f64,
    descend_speed: f64,
    force_fraction: f64,
    grip_force: f64,
    closed_gap: f64,
    open_gap: f64,
    settle: f64,
    observe_frames: usize,
    frame_timeout: f64,
    no_object_frames: usize,
    approach_timeout: f64,
    motion_timeout: f64,
    close_timeout: f64,
    trial_timeout: f64,
    max_attempts: u32,
    default_source: String,
    policy: String,
    result_dir: PathBuf,
    gripper: Gripper,
    planner: PlannerParams,
    parallax_shift: f64,
    max_object_height: f64,
}

struct Ctx {
    cam_chain: Chain,
    joints: JointCache,
    latest: Arc<Mutex<Latest>>,
    clock: SimClock,
    cfg: Cfg,
    track: TrackOptions,
    motion: MotionClient,
    approach: ActionCaller<ApproachGoal, ApproachResult, ApproachFeedback>,
    gripper_pub: ros2_client::Publisher<GripperCommand>,
    /// the running trial's feedback (its stage events), and its record as of the last stage (what a cancel reports)
    feedback: Mutex<Option<FeedbackTx<TrialFeedback>>>,
    snapshot: Mutex<Option<TrialRecord>>,
    plan_pub: ros2_client::Publisher<GraspPlan>,
    log: pincer_common::ros::Logger,
}

/// One camera frame's view of the object: observation, the chosen source's grasp pixel, the image.
struct Frame {
    obs: ObjectObservation,
    pixel: Option<(f64, f64)>,
    tool: Option<String>,
    image: Option<Image>,
    hull: Vec<(f64, f64)>,
}

fn has_object(o: &ObjectObservation) -> bool {
    matches!(o.status, ObjectObservation::STATUS_OK | ObjectObservation::STATUS_SEVERAL_BLOBS | ObjectObservation::STATUS_TOUCHES_EDGE)
        && o.area_px > 0.0
}

fn now(c: &SimClock) -> f64 {
    c.now().to_sec()
}

async fn sleep_ms(ms: u64) {
    tokio::time::sleep(std::time::Duration::from_millis(ms)).await
}

impl Ctx {
    fn joints(&self) -> Option<Vec<f64>> {
        self.joints.get(&self.cam_chain.joint_names)
    }

    fn event(&self, trial: &str, attempt: u32, stage: Stage, message: String) {
        if let Some(fb) = self.feedback.lock().unwrap().as_ref() {
            let _ = fb.send(TrialFeedback { trial_id: trial.into(), attempt, stage: stage.name().into(), message: message.clone() });
        }
        self.log.info(format!("trial {trial} attempt {attempt}: {} {message}", stage.name()));
    }

    /// Sim-time wait until `f` gives Some, or None after `timeout` s.
    async fn wait_for<T>(&self, timeout: f64, mut f: impl FnMut(&mut Latest) -> Option<T>) -> Option<T> {
        let t0 = now(&self.clock);
        loop {
            if let Some(v) = f(&mut self.latest.lock().unwrap()) {
                return Some(v);
            }
            if now(&self.clock) - t0 > timeout {
                return None;
            }
            sleep_ms(10).await;
        }
    }

    /// The first frame stamped at least `settle` s from now that has what is asked for: its observation, the
    /// source's grasp pixel when the object is seen (grasp_point or tool_id may not answer every frame) and its
    /// image. None after `frame_timeout` s.
    async fn frame(&self, source: Option<&str>, want_image: bool) -> Option<Frame> {
        let after = ((now(&self.clock) + self.cfg.settle) * 1e9) as i64;
        self.wait_for(self.cfg.settle + self.cfg.frame_timeout, |l| {
            for (t, obs) in l.obs.range(after..) {
                let image = l.images.get(t).cloned();
                if want_image && image.is_none() {
                    continue;
                }
                let hull: Vec<(f64, f64)> =
                    l.hulls.get(t).map(|h| h.polygon.points.iter().map(|q| (q.x as f64, q.y as f64)).collect()).unwrap_or_default();
                if source.is_none() || !has_object(obs) {
                    return Some(Frame { obs: obs.clone(), pixel: None, tool: None, image, hull });
                }
                let (pixel, tool) = match source {
                    Some("tool_id") => match l.tools.get(t) {
                        // the washer's region is its ring: a parallel gripper holds it by the rim, the jaws closing
                        // across its diameter about its centre (the paper's rule for the washer)
                        Some(c) if c.has_tool && c.rule == "ring" => (Some(Some((obs.centroid_u, obs.centroid_v))), Some(c.tool.clone())),
                        Some(c) if c.has_tool => (Some(Some((c.grasp_u, c.grasp_v))), Some(c.tool.clone())),
                        Some(_) => (Some(None), None),
                        None => (None, None),
                    },
                    _ => match l.cands.get(t) {
                        Some(c) if !c.candidates.is_empty() => (Some(Some((c.grasp_u, c.grasp_v))), None),
                        Some(_) => (Some(None), None),
                        None => (None, None),
                    },
                };
                if let Some(pixel) = pixel {
                    return Some(Frame { obs: obs.clone(), pixel, tool, image, hull });
                }
            }
            None
        })
        .await
    }

    async fn motion(&self, tip: &str, pose: &Isometry3<f64>, straight: bool, speed: f64, check_only: bool) -> MotionResult {
        let goal =
            MotionGoal { frame_id: "base".into(), tip: tip.into(), pose: to_pose(pose), straight_line: straight, max_speed: speed, check_only };
        self.motion.request(goal, self.cfg.motion_timeout).await
    }

    /// Commands the gripper (`force_limit` N, 0 = the gripper's maximum) and waits (sim time) until the fingers
    /// stop, at least 0.3 s; the state then.
    async fn gripper(&self, opening: f64, force_limit: f64) -> Option<GripperState> {
        let _ = self.gripper_pub.async_publish(GripperCommand { header: header(&self.clock, "right_gripper"), position: opening, force_limit }).await;
        let t0 = now(&self.clock);
        let clock = self.clock.clone();
        self.wait_for(self.cfg.close_timeout, |l| {
            l.gripper.as_ref().filter(|g| now(&clock) - t0 > 0.3 && !g.moving && g.header.stamp.to_sec() > t0 + 0.25).cloned()
        })
        .await
        .or_else(|| self.latest.lock().unwrap().gripper.clone())
    }

    /// An approach, told the object's height (NaN: unknown) so that its first step is scaled for the top.
    async fn approach(&self, object_height: f64) -> Option<ApproachResult> {
        let g = ApproachGoal { policy: self.cfg.policy.clone(), max_steps: 0, use_marker: true, object_height };
        match self.approach.call(g, self.cfg.approach_timeout, |_| {}).await {
            Ok((_, r)) => Some(r),
            Err(e) => {
                self.log.warn(format!("approach: {e}"));
                None
            }
        }
    }

    fn camera(&self) -> Option<Isometry3<f64>> {
        self.joints().map(|q| self.cam_chain.fk(&q))
    }

    /// Publishes a plan (for inspection and projection's debug image): its grasps on the plane `z`, the chosen one.
    async fn publish_plan(&self, trial: &str, attempt: u32, f: &Frame, pl: &Plan, z: f64, chosen: Option<usize>, height: (f64, f64)) {
        let grasps = pl
            .grasps
            .iter()
            .map(|g| PlannedGrasp {
                x: g.center[0],
                y: g.center[1],
                z,
                closing_angle: g.angle,
                gripper_yaw: g.gripper_yaw(),
                width: g.width,
                score: g.score,
                reason: g.reason.clone(),
            })
            .collect();
        let header = pincer_common::msg::Header { stamp: f.obs.header.stamp.clone(), frame_id: "base".into() };
        let _ = self
            .plan_pub
            .async_publish(GraspPlan {
                header,
                trial_id: trial.into(),
                attempt,
                chosen: chosen.map(|c| c as i32).unwrap_or(-1),
                object_height: height.0,
                object_height_sigma: height.1,
                jaw_opening: self.cfg.gripper.open_gap,
                finger_width: self.cfg.gripper.finger_width,
                finger_thickness: self.cfg.gripper.finger_thickness,
                summary: pl.summary(),
                grasps,
            })
            .await;
    }

    /// The object's height above the board from motion parallax, with its one-sigma uncertainty: the camera
    /// moves `parallax_shift` m along its image u, or v for a long outline lying along u ([`Axis::across`]) (height and
    /// orientation kept), towards the object, and the top's edge (see [`far_edge_match_along`]) is triangulated from the two views
    /// with their FK poses. Returns the estimate (None when unmeasured: no shift asked, the move failed, the
    /// object left the view or touches an edge, or the height falls outside [-1 cm, max_object_height]) and
    /// the newest frame.
    async fn parallax(&self, first: &Frame, k: &Pinhole, cam: &Isometry3<f64>) -> (Option<(f64, f64)>, Frame) {
        let c = &self.cfg;
        let none = |f: Frame| (None, f);
        let same = |f: &Frame| Frame { obs: f.obs.clone(), pixel: f.pixel, tool: f.tool.clone(), image: None, hull: f.hull.clone() };
        let ok = |f: &Frame| has_object(&f.obs) && f.obs.status == ObjectObservation::STATUS_OK;
        if c.parallax_shift <= 0.0 || !ok(first) {
            return none(same(first));
        }
        let outline = |f: &Frame| f.obs.contour.iter().map(|p| (p.x as f64, p.y as f64)).collect::<Vec<_>>();
        let a = outline(first);
        // along u, or across a long outline lying along u (Axis::across)
        let axis = Axis::across(first.obs.rect_angle, first.obs.rect_long, first.obs.rect_short);
        let (centre, cam_axis) = match axis {
            Axis::U => (first.obs.centroid_u - k.cx, Vector3::x()),
            Axis::V => (first.obs.centroid_v - k.cy, Vector3::y()),
        };
        // towards the object: its image moves towards the centre, and the approach that follows starts over it
        // (moving away once left an object out of view when the approach then went down to its height)
        let image_dir = if centre >= 0.0 { -1.0 } else { 1.0 };
        // the camera's +x (+y) moves the image towards -u (-v)
        let shifted = Isometry3::from_parts((cam.translation.vector - cam.rotation * cam_axis * (image_dir * c.parallax_shift)).into(), cam.rotation);
        if self.motion("right_hand_camera_optical", &shifted, false, 0.0, false).await.outcome != MotionResult::OUTCOME_REACHED {
            return none(same(first));
        }
        // a frame taken while the arm still settles would pair an image with the wrong pose: the pose before
        // and after the frame must agree within 0.2 mm
        let mut got = None;
        for _ in 0..3 {
            let before = self.camera();
            let Some(f) = self.frame(None, false).await else { return none(same(first)) };
            let after = self.camera();
            match (before, after) {
                (Some(p), Some(q)) if (p.translation.vector - q.translation.vector).norm() < 2e-4 => {
                    got = Some((f, q));
                    break;
                }
                _ => got = None,
            }
        }
        let Some((after, cam2)) = got else { return none(same(first)) };
        if !ok(&after) {
            return none(after);
        }
        let (m, h) = outline_height(k, cam, &a, &cam2, &outline(&after), axis, c.board_z, c.max_object_height);
        self.log.info(format!(
            "parallax: camera moved {:.1} mm along image {axis:?}, top edge {} over {} rows: height {}",
            (cam2.translation.vector - cam.translation.vector).norm() * 1e3,
            m.map(|m| format!("{:.1} px (spread {:.1})", (m.b.0 - m.a.0).hypot(m.b.1 - m.a.1), m.spread)).unwrap_or_else(|| "unmatched".into()),
            m.map(|m| m.rows).unwrap_or(0),
            h.map(|(h, s)| format!("{:.1} +- {:.1} mm", h * 1e3, s * 1e3)).unwrap_or_else(|| "not measured".into())
        ));
        (h.map(|(h, s)| (h.max(0.0), s)), after)
    }

    fn intrinsics(&self) -> Option<Pinhole> {
        let info = self.latest.lock().unwrap().info.clone();
        info.and_then(|i| Pinhole::from_info(&i).ok())
    }
}

fn header(c: &SimClock, frame: &str) -> pincer_common::msg::Header {
    pincer_common::msg::Header { stamp: c.now(), frame_id: frame.into() }
}

fn rect_of(o: &ObjectObservation) -> contour::RotRect {
    contour::RotRect { center: (o.rect_center_u, o.rect_center_v), long: o.rect_long, short: o.rect_short, angle: o.rect_angle }
}

/// The object's outline filled: where the grasp patch's keypoints may come from (the tracker grows it).
fn object_mask(o: &ObjectObservation, w: i32, h: i32) -> opencv::Result<Mat> {
    let mut m = Mat::new_rows_cols_with_default(h, w, opencv::core::CV_8UC1, Scalar::all(0.0))?;
    let pts: CvVector<Point> = o.contour.iter().map(|p| Point::new(p.x as i32, p.y as i32)).collect();
    if pts.len() >= 3 {
        let mut polys = CvVector::<CvVector<Point>>::new();
        polys.push(pts);
        opencv::imgproc::fill_poly_def(&mut m, &polys, Scalar::all(255.0))?;
    }
    Ok(m)
}

/// The yaw equivalent to `yaw` modulo pi nearest `reference` (a parallel gripper is symmetric; this keeps the
/// wrist from turning half a circle).
fn nearest_equivalent(yaw: f64, reference: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let mut y = yaw;
    while y - reference > pi / 2.0 {
        y -= pi
    }
    while y - reference < -pi / 2.0 {
        y += pi
    }
    y
}

struct Target {
    position: Vector3<f64>,
    yaw: f64,
    width: f64,
    center: P2,
    angle: f64,
    centroid: P2,
    rank: usize,
}

/// Why an observation gave no target: try again (no frame, no pixel), or end the trial.
enum NoTarget {
    Retry(String),
    NoGrasp(String),
    Exhausted(String),
}

/// Image pixels onto the horizontal plane `plane_z` of the base frame (x, y); None when a ray misses it.
fn on_plane(k: &Pinhole, cam: &Isometry3<f64>, px: impl Iterator<Item = (f64, f64)>, plane_z: f64) -> Option<Vec<P2>> {
    px.map(|(u, v)| {
        projection::depth_on_plane(k, cam, u, v, plane_z).ok().map(|z| {
            let p = projection::to_base(k, cam, u, v, z);
            [p.x, p.y]
        })
    })
    .collect()
}

/// The planner's view of one frame: the object's outline and the board hull on their planes, the priors.
fn plan_frame(
    k: &Pinhole,
    cam: &Isometry3<f64>,
    f: &Frame,
    object_z: f64,
    board_z: f64,
    priors: &[(f64, f64)],
    gripper: &Gripper,
    params: &PlannerParams,
) -> Result<Plan, String> {
    let object =
        on_plane(k, cam, f.obs.contour.iter().map(|q| (q.x as f64, q.y as f64)), object_z).ok_or("the outline does not project onto the board")?;
    // the hull is clipped by the image border: only a hull that lies inside the image bounds the fingers
    let (w, h) = (k.width as f64, k.height as f64);
    let clipped = f.hull.iter().any(|&(u, v)| u <= 1.0 || v <= 1.0 || u >= w - 2.0 || v >= h - 2.0);
    let workspace = if f.hull.len() >= 3 && !clipped { on_plane(k, cam, f.hull.iter().copied(), board_z) } else { None };
    let priors = on_plane(k, cam, priors.iter().copied(), object_z).unwrap_or_default();
    grasp_planner::plan(&Scene { object, obstacles: vec![], workspace, priors }, gripper, params).map_err(|e| e.to_string())
}

async fn run(cli: Cli) -> Result<()> {
    let defaults = [
        ("urdf", P::String("urdf/baxter_right_arm.urdf".into())),
        ("board_plane_z", P::Double(pincer_common::scene::Scene::defaults().board_plane_z)),
        ("grasp_height", P::Double(0.015)),
        ("tcp_grasp_height", P::Double(0.011)),
        ("pregrasp_height", P::Double(0.10)),
        ("lift_height", P::Double(0.10)),
        ("finger_above_tcp_m", P::Double(0.08)),
        ("fingertip_below_tcp_m", P::Double(0.01)),
        ("top_clearance_m", P::Double(0.015)),
        ("approach_height", P::Double(0.35)),
        ("descend_speed", P::Double(0.12)),
        ("force_fraction", P::Double(0.1)),
        ("grip_force_n", P::Double(20.0)),
        ("closed_gap_m", P::Double(0.0011)),
        ("open_gap_m", P::Double(pincer_common::scene::Scene::defaults().open_gap_m)),
        ("settle_s", P::Double(0.25)),
        ("observe_frames", P::Integer(3)),
        ("frame_timeout_s", P::Double(3.0)),
        ("no_object_frames", P::Integer(3)),
        ("approach_timeout_s", P::Double(60.0)),
        ("motion_timeout_s", P::Double(15.0)),
        ("close_timeout_s", P::Double(3.0)),
        ("trial_timeout_s", P::Double(240.0)),
        ("max_attempts", P::Integer(5)),
        ("default_grasp_source", P::String("grasp_point".into())),
        ("approach_policy", P::String("lspi".into())),
        ("result_dir", P::String("out/trial/results".into())),
        ("track_half_window_px", P::Integer(160)),
        ("track_min_inliers", P::Integer(4)),
        ("track_contrast", P::Double(0.005)),
        ("grasp_margin_m", P::Double(Gripper::default().margin)),
        ("finger_width_m", P::Double(Gripper::default().finger_width)),
        ("finger_thickness_m", P::Double(Gripper::default().finger_thickness)),
        ("friction_cone_deg", P::Double(Gripper::default().friction_cone_deg)),
        ("parallax_shift_m", P::Double(0.06)),
        ("max_object_height", P::Double(0.20)),
    ];
    let mut n = PincerNode::start("grasp_exec", &defaults, &cli.node)?;
    let p = n.params.clone();
    let robot = Robot::from_file(&PathBuf::from(p.string("urdf")))?;
    let cam_chain = Chain::new(&robot, "base", "right_hand_camera_optical").map_err(|e| anyhow!("{e}"))?;
    let default_source = p.string("default_grasp_source");
    if default_source != "grasp_point" && default_source != "tool_id" {
        anyhow::bail!("default_grasp_source must be grasp_point or tool_id, got '{default_source}'")
    }
    let max_attempts = p.i64("max_attempts");
    if !(1..=20).contains(&max_attempts) {
        anyhow::bail!("max_attempts must be 1..20, got {max_attempts}")
    }
    let grip_force = p.f64("grip_force_n");
    if !(grip_force > 0.0 && grip_force.is_finite()) {
        anyhow::bail!("grip_force_n must be a positive force in N, got {grip_force}")
    }
    let cfg = Cfg {
        board_z: p.f64("board_plane_z"),
        plane_h: p.f64("grasp_height"),
        tcp_h: p.f64("tcp_grasp_height"),
        heights: GripHeights {
            grasp: p.f64("tcp_grasp_height"),
            pregrasp: p.f64("pregrasp_height"),
            lift: p.f64("lift_height"),
            finger_above_tcp: p.f64("finger_above_tcp_m"),
            tip_below_tcp: p.f64("fingertip_below_tcp_m"),
            clearance: p.f64("top_clearance_m"),
        },
        approach_h: p.f64("approach_height"),
        descend_speed: p.f64("descend_speed"),
        force_fraction: p.f64("force_fraction"),
        grip_force,
        closed_gap: p.f64("closed_gap_m"),
        open_gap: p.f64("open_gap_m"),
        settle: p.f64("settle_s"),
        observe_frames: p.i64("observe_frames").max(1) as usize,
        frame_timeout: p.f64("frame_timeout_s"),
        no_object_frames: p.i64("no_object_frames").max(1) as usize,
        approach_timeout: p.f64("approach_timeout_s"),
        motion_timeout: p.f64("motion_timeout_s"),
        close_timeout: p.f64("close_timeout_s"),
        trial_timeout: p.f64("trial_timeout_s"),
        max_attempts: max_attempts as u32,
        default_source,
        policy: p.string("approach_policy"),
        result_dir: PathBuf::from(p.string("result_dir")),
        gripper: Gripper {
            open_gap: p.f64("open_gap_m"),
            margin: p.f64("grasp_margin_m"),
            finger_width: p.f64("finger_width_m"),
            finger_thickness: p.f64("finger_thickness_m"),
            friction_cone_deg: p.f64("friction_cone_deg"),
        },
        planner: PlannerParams::default(),
        parallax_shift: p.f64("parallax_shift_m"),
        max_object_height: p.f64("max_object_height"),
    };
    // the planner checks its gripper: a bad one is refused here, not at the first trial
    grasp_planner::plan(
        &Scene { object: grasp_planner::shapes::rect([0.0, 0.0], 0.02, 0.01, 0.0), ..Default::default() },
        &cfg.gripper,
        &cfg.planner,
    )
    .map_err(|e| anyhow!("grasp planner settings: {e}"))?;
    if !(cfg.parallax_shift >= 0.0 && cfg.parallax_shift <= 0.1) {
        anyhow::bail!("parallax_shift_m must be in [0, 0.1], got {}", cfg.parallax_shift)
    }
    let contrast = p.f64("track_contrast");
    if !(contrast > 0.0 && contrast < 1.0) {
        anyhow::bail!("track_contrast must be in (0, 1), got {contrast}")
    }
    let track = TrackOptions {
        half_window: p.i64("track_half_window_px") as i32,
        min_inliers: p.i64("track_min_inliers") as usize,
        contrast,
        ..TrackOptions::default()
    };
    let latest = Arc::new(Mutex::new(Latest::default()));
    macro_rules! sub {
        ($ty:ty, $topic:expr, $q:expr, |$l:ident, $m:ident| $body:expr) => {{
            let s = n.subscribe::<$ty>($topic, <$ty>::TYPE, &$q)?;
            let l2 = latest.clone();
            tokio::spawn(async move {
                let st = s.async_stream();
                futures::pin_mut!(st);
                while let Some(m) = st.next().await {
                    if let Ok(($m, _)) = m {
                        let mut $l = l2.lock().unwrap();
                        $body;
                    }
                }
            });
        }};
    }
    let joints = JointCache::subscribe(&mut n, names::JOINT_STATES)?;
    sub!(ObjectObservation, names::OBSERVATION, qos::reliable(10), |l, m| {
        l.obs.insert(m.header.stamp.to_nanos(), m);
        keep(&mut l.obs, KEEP)
    });
    sub!(GraspCandidates, names::GRASP_CANDIDATES, qos::reliable(10), |l, m| {
        l.cands.insert(m.header.stamp.to_nanos(), m);
        keep(&mut l.cands, KEEP)
    });
    sub!(ToolClassification, names::TOOL_CLASSIFICATION, qos::reliable(10), |l, m| {
        l.tools.insert(m.header.stamp.to_nanos(), m);
        keep(&mut l.tools, KEEP)
    });
    sub!(Image, names::IMAGE, qos::sensor(3), |l, m| {
        l.images.insert(m.header.stamp.to_nanos(), m);
        keep(&mut l.images, 5)
    });
    sub!(CameraInfo, names::CAMERA_INFO, qos::sensor(5), |l, m| l.info = Some(m));
    sub!(PolygonStamped, names::WORKSPACE, qos::reliable(10), |l, m| {
        l.hulls.insert(m.header.stamp.to_nanos(), m);
        keep(&mut l.hulls, KEEP)
    });
    sub!(GripperState, names::GRIPPER_STATE, qos::reliable(10), |l, m| l.gripper = Some(m));
    let motion = MotionClient::new(&mut n, names::MOTION_ACTION)?;
    let approach = n.action_caller(names::APPROACH_ACTION, (Approach::PACKAGE, Approach::NAME))?;
    let gripper_pub = n.publisher::<GripperCommand>(names::GRIPPER_COMMAND, GripperCommand::TYPE, &qos::reliable(10))?;
    let plan_pub = n.publisher::<GraspPlan>(names::GRASP_PLAN, GraspPlan::TYPE, &qos::reliable(10))?;
    let action = names::TRIAL_ACTION;
    let server = n.action_server::<TrialGoal, TrialResult, TrialFeedback>(action, (Trial::PACKAGE, Trial::NAME))?;
    let diag = diagnostics_publisher(&mut n)?;
    std::fs::create_dir_all(&cfg.result_dir).map_err(|e| anyhow!("result_dir {}: {e}", cfg.result_dir.display()))?;
    let ctx = Ctx {
        cam_chain,
        joints,
        latest: latest.clone(),
        clock: n.clock.clone(),
        cfg,
        track,
        motion,
        approach,
        gripper_pub,
        feedback: Mutex::new(None),
        snapshot: Mutex::new(None),
        plan_pub,
        log: n.log.clone(),
    };
    n.log.info(format!("grasp_exec up: trial action {action}, results in {}", ctx.cfg.result_dir.display()));
    let counts = Arc::new(Mutex::new((0u64, 0u64)));
    {
        let (counts, clock) = (counts.clone(), n.clock.clone());
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(std::time::Duration::from_secs(1));
            loop {
                tick.tick().await;
                let (trials, grasped) = *counts.lock().unwrap();
                let st = diag_status(
                    DiagnosticStatus::OK,
                    "grasp_exec",
                    &format!("{trials} trials, {grasped} grasped"),
                    &[("trials", trials.to_string()), ("grasped", grasped.to_string())],
                );
                let _ = diag.async_publish(DiagnosticArray { header: header(&clock, ""), status: vec![st] }).await;
            }
        });
    }
    let (ctx, counts) = (&ctx, &counts);
    let started = Mutex::new(0.0f64);
    let started = &started;
    pincer_common::action::serve(
        &server,
        &n.log,
        |g: &TrialGoal| match g.grasp_source.as_str() {
            "" | "grasp_point" | "tool_id" => Ok(()),
            other => Err(format!("grasp_source must be grasp_point, tool_id or empty, got '{other}'")),
        },
        |goal: TrialGoal, fb| async move {
            let number = {
                let mut c = counts.lock().unwrap();
                c.0 += 1;
                c.0
            };
            let id = if goal.trial_id.is_empty() { format!("trial_{number:04}") } else { goal.trial_id.clone() };
            let source = if goal.grasp_source.is_empty() { ctx.cfg.default_source.clone() } else { goal.grasp_source.clone() };
            let attempts = if goal.max_attempts == 0 { ctx.cfg.max_attempts } else { goal.max_attempts };
            let t0 = now(&ctx.clock);
            *started.lock().unwrap() = t0;
            *ctx.feedback.lock().unwrap() = Some(fb);
            let mut rec = TrialRecord::new(&id, &source);
            *ctx.snapshot.lock().unwrap() = Some(rec.clone());
            let timeout = ctx.cfg.trial_timeout;
            match ctx.clock.timeout(timeout, run_trial(ctx, &mut rec, &source, attempts)).await {
                Some((reason, msg)) => (rec.reason, rec.message) = (reason, msg),
                None => (rec.reason, rec.message) = (Reason::Timeout, format!("the trial took more than {timeout:.0} s of sim time")),
            }
            rec.sim_seconds = now(&ctx.clock) - t0;
            if rec.reason == Reason::Grasped {
                counts.lock().unwrap().1 += 1;
            }
            let r = finish(ctx, rec);
            (r.success, r)
        },
        || async move {
            let mut rec = ctx.snapshot.lock().unwrap().take().unwrap_or_else(|| TrialRecord::new("cancelled", ""));
            ctx.event(&rec.trial_id, rec.attempts.len() as u32, Stage::Cancel, "stopping the arm, opening the gripper".into());
            let stopped = safe_stop(ctx).await;
            (rec.reason, rec.message) = (Reason::Cancelled, format!("cancelled by the client; {stopped}"));
            rec.sim_seconds = now(&ctx.clock) - *started.lock().unwrap();
            finish(ctx, rec)
        },
    )
    .await;
    n.log.info("grasp_exec: shutting down");
    Ok(())
}

/// After a cancel: the motion and approach goals in flight are cancelled (the arm holds where it is), the
/// gripper opens and the arm is waited for until it stands still. What was done, for the result message.
async fn safe_stop(ctx: &Ctx) -> String {
    let had_approach = ctx.approach.cancel_active();
    let had_motion = ctx.motion.cancel();
    let g = ctx.gripper(ctx.cfg.open_gap, 0.0).await;
    let still = ctx
        .wait_for(ctx.cfg.motion_timeout, {
            let mut last: Option<Vec<f64>> = None;
            let names = ctx.cam_chain.joint_names.clone();
            let joints = ctx.joints.clone();
            move |_| {
                let q = joints.get(&names)?;
                let steady = last.as_ref().is_some_and(|p| p.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-4));
                last = Some(q);
                steady.then_some(())
            }
        })
        .await
        .is_some();
    format!(
        "{}{}gripper {}, arm {}",
        if had_approach { "approach cancelled, " } else { "" },
        if had_motion { "motion cancelled, " } else { "" },
        match g {
            Some(g) if !g.moving => format!("open at {:.1} mm", g.position * 1000.0),
            Some(_) => "still moving".into(),
            None => "state unknown".into(),
        },
        if still { "still" } else { "still moving" }
    )
}

/// The end of a trial: the done event, the record written to result_dir, and the action's result.
fn finish(ctx: &Ctx, mut rec: TrialRecord) -> TrialResult {
    rec.success = rec.reason == Reason::Grasped;
    ctx.event(
        &rec.trial_id,
        rec.attempts.len() as u32,
        Stage::Done,
        format!("{} after {} attempts ({})", rec.reason.name(), rec.attempts.len(), rec.message),
    );
    *ctx.feedback.lock().unwrap() = None;
    let path = ctx.cfg.result_dir.join(format!("{}.json", rec.trial_id));
    if let Err(e) =
        serde_json::to_string_pretty(&rec).map_err(anyhow::Error::from).and_then(|s| std::fs::write(&path, s).map_err(anyhow::Error::from))
    {
        ctx.log.error(format!("could not write {}: {e}", path.display()));
    }
    let totals = rec.stage_totals();
    let mut r = TrialResult {
        record_file: std::fs::canonicalize(&path).unwrap_or(path).display().to_string(),
        stamp: ctx.clock.now(),
        trial_id: rec.trial_id.clone(),
        success: rec.success,
        reason: rec.reason.name().into(),
        message: rec.message.clone(),
        attempts: rec.attempts.len() as u32,
        used_fallback: rec.used_fallback,
        attempt_log: rec
            .attempts
            .iter()
            .map(|a| TrialAttempt {
                attempt: a.attempt,
                pixel_source: a.pixel_source.clone(),
                outcome: a.outcome.clone(),
                message: a.message.clone(),
                position: PointMsg { x: a.position[0], y: a.position[1], z: a.position[2] },
                yaw: a.yaw,
                force_closed: a.force_closed,
                force_lifted: a.force_lifted,
            })
            .collect(),
        stage_names: totals.iter().map(|s| s.0.clone()).collect(),
        stage_seconds: totals.iter().map(|s| s.1).collect(),
        sim_seconds: rec.sim_seconds,
        grasp_source: rec.grasp_source.clone(),
        tool: rec.tool.clone(),
        object_height: rec.object_height,
        object_height_sigma: rec.object_height_sigma,
    };
    let cuts = pincer_common::action::fit_reply(&mut r, |r| {
        let mut v: Vec<&mut String> = r.attempt_log.iter_mut().map(|a| &mut a.message).collect();
        v.push(&mut r.message);
        v
    });
    if cuts > 0 {
        ctx.log
            .info(format!("trial {}: result texts shortened ({cuts} cuts) to fit one datagram; the whole record is {}", r.trial_id, r.record_file));
    }
    r
}

/// Times stages into the record.
struct Stages {
    current: Option<(Stage, f64)>,
}
impl Stages {
    async fn enter(&mut self, ctx: &Ctx, rec: &mut TrialRecord, attempt: u32, stage: Stage, msg: String) {
        self.close(ctx, rec);
        self.current = Some((stage, now(&ctx.clock)));
        ctx.event(&rec.trial_id, attempt, stage, msg);
        *ctx.snapshot.lock().unwrap() = Some(rec.clone());
    }
    fn close(&mut self, ctx: &Ctx, rec: &mut TrialRecord) {
        if let Some((s, t)) = self.current.take() {
            rec.stages.push((s.name().into(), now(&ctx.clock) - t));
        }
    }
}

/// The state machine of one trial; returns the reason it ended and a message. Attempts go into `rec`.
async fn run_trial(ctx: &Ctx, rec: &mut TrialRecord, source: &str, max_attempts: u32) -> (Reason, String) {
    let mut st = Stages { current: None };
    let r = trial_body(ctx, rec, source, max_attempts, &mut st).await;
    st.close(ctx, rec);
    r
}

async fn trial_body(ctx: &Ctx, rec: &mut TrialRecord, source: &str, max_attempts: u32, st: &mut Stages) -> (Reason, String) {
    let c = &ctx.cfg;
    // ---- check_reach: is there an object, and can the camera and the gripper get to it
    st.enter(ctx, rec, 0, Stage::CheckReach, String::new()).await;
    // a new trial has no plan yet: an empty one clears the last trial's from the debug image
    let _ = ctx
        .plan_pub
        .async_publish(GraspPlan {
            header: header(&ctx.clock, "base"),
            trial_id: rec.trial_id.clone(),
            chosen: -1,
            object_height: f64::NAN,
            object_height_sigma: f64::NAN,
            summary: "planning".into(),
            ..Default::default()
        })
        .await;
    ctx.gripper(c.open_gap, 0.0).await;
    let mut seen = None;
    let mut last_status = String::new();
    for _ in 0..c.no_object_frames {
        match ctx.frame(None, false).await {
            None => return (Reason::Timeout, "no camera frames".into()),
            Some(f) if has_object(&f.obs) => {
                seen = Some(f);
                break;
            }
            Some(f) => last_status = f.obs.status_text,
        }
    }
    let Some(first) = seen else {
        return (Reason::NoObject, format!("no object on the board in {} frames (contour: {last_status})", c.no_object_frames));
    };
    let (Some(k), Some(cam)) = (ctx.intrinsics(), ctx.camera()) else {
        return (Reason::Error, "no calibrated camera_info or joint states".into());
    };
    let plane = c.board_z + c.plane_h;
    let Ok(g0) = projection::grasp(&k, &cam, (first.obs.centroid_u, first.obs.centroid_v), &rect_of(&first.obs), plane, DepthSource::Board) else {
        return (Reason::Error, "the object's centroid does not project onto the board".into());
    };
    let o = g0.pose.translation.vector;
    let view = look_down(Vector3::new(o.x, o.y, c.board_z + c.approach_h), std::f64::consts::FRAC_PI_2);
    let r = ctx.motion("right_hand_camera_optical", &view, false, 0.0, true).await;
    if r.outcome != MotionResult::OUTCOME_REACHABLE {
        return (Reason::OutOfReach, format!("the camera cannot look down on the object at ({:.3}, {:.3}): {}", o.x, o.y, r.message));
    }
    let grasp = look_down(Vector3::new(o.x, o.y, c.board_z + c.tcp_h), g0.yaw);
    let r = ctx.motion("right_gripper", &grasp, false, 0.0, true).await;
    if r.outcome != MotionResult::OUTCOME_REACHABLE {
        return (Reason::OutOfReach, format!("the gripper cannot reach the object at ({:.3}, {:.3}): {}", o.x, o.y, r.message));
    }
    // the object's height from a sideways camera move, then: can any grasp fit it at all (no margin)?
    let (est, latest) = ctx.parallax(&first, &k, &cam).await;
    let height = est.map(|e| e.0);
    rec.object_height = height.unwrap_or(f64::NAN);
    rec.object_height_sigma = est.map(|e| e.1).unwrap_or(f64::NAN);
    let object_z = c.board_z + height.unwrap_or(c.plane_h);
    // the gripper's heights for this object: the grasp, the pre-grasp above it, the lift's end
    let (grasp_h, pre_h, lift_h) = c.heights.for_object(height);
    if latest.obs.status == ObjectObservation::STATUS_OK {
        if let Some(cam) = ctx.camera() {
            let loose = Gripper { margin: 0.0, ..c.gripper };
            match plan_frame(&k, &cam, &latest, object_z, c.board_z, &[], &loose, &c.planner) {
                Ok(pl) if pl.grasps.is_empty() => {
                    ctx.publish_plan(&rec.trial_id, 0, &latest, &pl, object_z, None, (rec.object_height, rec.object_height_sigma)).await;
                    return (Reason::NoGrasp, pl.summary());
                }
                Ok(_) => {}
                Err(e) => return (Reason::Error, format!("grasp planner: {e}")),
            }
        }
    }

    let mut patch: Option<Patch> = None;
    let mut last_seen = o;
    let mut failed = FailedGrasps::default();
    let mut tried: Option<(P2, P2, f64)> = None;
    for attempt in 1..=max_attempts + 1 {
        // the previous attempt's grasp failed (a success returns): remembered where the object lay
        if let Some((centroid, center, angle)) = tried.take() {
            failed.record(centroid, center, angle);
        }
        let fallback = attempt > max_attempts;
        // ---- approach: the learned policy centres the camera over the object (again after a failure)
        st.enter(ctx, rec, attempt, Stage::Approach, String::new()).await;
        if attempt > 1 {
            // back to the view the policy was trained for (camera yaw 90 deg, approach height) over where the
            // object was last seen: the grasp turned the hand, and the policy's steps assume that view
            let v = look_down(Vector3::new(last_seen.x, last_seen.y, c.board_z + c.approach_h), std::f64::consts::FRAC_PI_2);
            let r = ctx.motion("right_hand_camera_optical", &v, false, 0.0, false).await;
            if r.outcome != MotionResult::OUTCOME_REACHED {
                return (Reason::Timeout, format!("could not return to the approach view: {}", r.message));
            }
        }
        let Some(ar) = ctx.approach(rec.object_height).await else {
            return (Reason::Timeout, format!("no approach result within {:.0} s", c.approach_timeout));
        };
        match ar.outcome.as_str() {
            ApproachResult::OUTCOME_ALIGNED | ApproachResult::OUTCOME_HOVER | ApproachResult::OUTCOME_BUDGET => {}
            ApproachResult::OUTCOME_LOST | ApproachResult::OUTCOME_LEFT_VIEW => {
                return (Reason::NoObject, format!("approach {}: {}", ar.outcome, ar.message))
            }
            ApproachResult::OUTCOME_UNREACHABLE => return (Reason::OutOfReach, format!("approach: {}", ar.message)),
            _ => return (Reason::Timeout, format!("approach {}: {}", ar.outcome, ar.message)),
        }
        let mut a = Attempt { attempt, ..Default::default() };
        // ---- observe (and on retries re-track the grasp patch; the fallback servos on the optical axis)
        let stage = if fallback {
            Stage::Servo
        } else if patch.is_some() {
            Stage::Retrack
        } else {
            Stage::Observe
        };
        st.enter(ctx, rec, attempt, stage, String::new()).await;
        let target = match observe(ctx, source, stage, &mut patch, &mut a, rec, object_z, c.board_z + grasp_h, &mut failed).await {
            Ok(t) => t,
            Err(NoTarget::Retry(msg)) => {
                a.outcome = "no_target".into();
                a.note(msg);
                rec.attempts.push(a);
                continue;
            }
            Err(NoTarget::NoGrasp(msg)) => {
                a.outcome = "no_grasp".into();
                a.note(&msg);
                rec.attempts.push(a);
                return (Reason::NoGrasp, msg);
            }
            Err(NoTarget::Exhausted(msg)) => {
                a.outcome = "exhausted".into();
                a.note(&msg);
                rec.attempts.push(a);
                return (Reason::AttemptsExhausted, msg);
            }
        };
        tried = Some((target.centroid, target.center, target.angle));
        a.width = target.width;
        a.grasp_rank = target.rank + 1;
        a.position = [target.position.x, target.position.y, target.position.z];
        last_seen = target.position;
        a.yaw = target.yaw;
        rec.used_fallback = fallback;
        // ---- descend: open, pre-grasp above the target, straight down
        st.enter(
            ctx,
            rec,
            attempt,
            Stage::Descend,
            format!(
                "to ({:.3}, {:.3}) yaw {:.1} deg, width {:.1} mm",
                target.position.x,
                target.position.y,
                target.yaw.to_degrees(),
                target.width * 1e3
            ),
        )
        .await;
        ctx.gripper(c.open_gap, 0.0).await;
        let cam_yaw = ctx
            .camera()
            .map(|t| {
                let x = t.rotation * Vector3::x();
                x.y.atan2(x.x)
            })
            .unwrap_or(0.0);
        // the gripper's x (the jaw line's normal) along the object's long side; the hand yaw nearest the camera's
        let yaw = nearest_equivalent(target.yaw, cam_yaw - std::f64::consts::FRAC_PI_2);
        let pre = look_down(Vector3::new(target.position.x, target.position.y, c.board_z + pre_h), yaw);
        let down = look_down(target.position, yaw);
        let r = ctx.motion("right_gripper", &pre, false, 0.0, false).await;
        if r.outcome != MotionResult::OUTCOME_REACHED {
            let o = if r.outcome == MotionResult::OUTCOME_UNREACHABLE { "unreachable" } else { "timeout" };
            fail_attempt(ctx, rec, st, a, o, format!("pre-grasp: {}", r.message), None).await;
            continue;
        }
        let r = ctx.motion("right_gripper", &down, true, c.descend_speed, false).await;
        if r.outcome != MotionResult::OUTCOME_REACHED {
            let o = if r.outcome == MotionResult::OUTCOME_UNREACHABLE { "unreachable" } else { "timeout" };
            fail_attempt(ctx, rec, st, a, o, format!("descent: {}", r.message), Some(&pre)).await;
            continue;
        }
        // ---- close: the force must exceed force_fraction of the maximum
        st.enter(ctx, rec, attempt, Stage::Close, String::new()).await;
        let Some(gs) = ctx.gripper(0.0, c.grip_force).await else { return (Reason::Timeout, "no gripper state".into()) };
        a.force_closed = gs.force;
        if !grip_holds(gs.force, gs.max_force, gs.position, c.closed_gap, c.force_fraction) {
            let note = format!("closed to {:.1} mm with {:.1} N (need > {:.1} N)", gs.position * 1e3, gs.force, c.force_fraction * gs.max_force);
            fail_attempt(ctx, rec, st, a, "no_force", note, Some(&pre)).await;
            continue;
        }
        // ---- lift, then check the force again
        st.enter(ctx, rec, attempt, Stage::Lift, format!("{:.1} N", gs.force)).await;
        let up = look_down(Vector3::new(target.position.x, target.position.y, c.board_z + lift_h), yaw);
        let r = ctx.motion("right_gripper", &up, true, c.descend_speed, false).await;
        if r.outcome != MotionResult::OUTCOME_REACHED {
            // a grip that keeps the hand from rising is not a grasp (a finger pressing the object down)
            fail_attempt(ctx, rec, st, a, "lift_blocked", format!("lift: {} ({})", r.outcome, r.message), Some(&pre)).await;
            continue;
        }
        st.enter(ctx, rec, attempt, Stage::Recheck, r.outcome.clone()).await;
        let t_check = now(&ctx.clock) + c.settle;
        let clock = ctx.clock.clone();
        let gs = ctx
            .wait_for(c.close_timeout, |l| l.gripper.as_ref().filter(|g| g.header.stamp.to_sec() >= t_check && now(&clock) >= t_check).cloned())
            .await;
        let Some(gs) = gs else { return (Reason::Timeout, "no gripper state after the lift".into()) };
        a.force_lifted = gs.force;
        if grip_holds(gs.force, gs.max_force, gs.position, c.closed_gap, c.force_fraction) {
            a.outcome = "ok".into();
            a.note(format!("holding with {:.1} N at {:.1} mm", gs.force, gs.position * 1e3));
            rec.attempts.push(a);
            return (Reason::Grasped, format!("attempt {attempt}{}", if fallback { " (visual-servo fallback)" } else { "" }));
        }
        fail_attempt(ctx, rec, st, a, "dropped", format!("force {:.1} N after the lift", gs.force), Some(&pre)).await;
    }
    (Reason::AttemptsExhausted, format!("{max_attempts} attempts and the visual-servo fallback failed"))
}

/// Ends a failed attempt: its outcome and note, the jaws opened and the hand back at the pre-grasp pose (when
/// the descent had begun), the attempt recorded.
async fn fail_attempt(ctx: &Ctx, rec: &mut TrialRecord, st: &mut Stages, mut a: Attempt, outcome: &str, note: String, pre: Option<&Isometry3<f64>>) {
    a.outcome = outcome.into();
    a.note(note);
    if let Some(pre) = pre {
        release(ctx, rec, a.attempt, st, pre).await;
    }
    rec.attempts.push(a);
}

async fn release(ctx: &Ctx, rec: &mut TrialRecord, attempt: u32, st: &mut Stages, pre: &Isometry3<f64>) {
    st.enter(ctx, rec, attempt, Stage::Release, String::new()).await;
    ctx.gripper(ctx.cfg.open_gap, 0.0).await;
    let _ = ctx.motion("right_gripper", pre, true, 0.0, false).await;
}

/// The grasp target of one attempt. Observe: the source's grasp pixel over `observe_frames` frames (median),
/// and the grasp patch kept. Retrack: the patch found again by SIFT (the source's pixel when SIFT fails).
/// Servo: the pixel on the optical axis (the approach has just centred the object there). The outline is
/// planned on the plane `object_z`; the target's TCP goes to `grasp_z`.
async fn observe(
    ctx: &Ctx,
    source: &str,
    stage: Stage,
    patch: &mut Option<Patch>,
    a: &mut Attempt,
    rec: &mut TrialRecord,
    object_z: f64,
    grasp_z: f64,
    failed: &mut FailedGrasps,
) -> Result<Target, NoTarget> {
    let c = &ctx.cfg;
    let want_image = stage != Stage::Servo;
    let mut frames = vec![];
    for _ in 0..c.observe_frames * 3 {
        // the fallback servos on the centroid: it needs no classifier's answer
        let Some(f) = ctx.frame(if stage == Stage::Servo { None } else { Some(source) }, want_image).await else {
            return Err(NoTarget::Retry(format!("no frame with a {source} answer within {:.0} s", c.frame_timeout)));
        };
        if has_object(&f.obs) && (f.pixel.is_some() || stage == Stage::Servo) {
            frames.push(f);
        }
        if frames.len() >= c.observe_frames {
            break;
        }
    }
    let Some(last) = frames.last() else { return Err(NoTarget::Retry(format!("no {source} grasp pixel in {} frames", c.observe_frames * 3))) };
    let (Some(k), Some(cam)) = (ctx.intrinsics(), ctx.camera()) else {
        return Err(NoTarget::Retry("no calibrated camera_info or joint states".into()));
    };
    if let Some(t) = frames.iter().rev().find_map(|f| f.tool.clone()) {
        rec.tool = t;
    }
    let mut pixel = match stage {
        Stage::Servo => {
            a.pixel_source = "servo".into();
            (k.cx, k.cy)
        }
        _ => {
            a.pixel_source = source.into();
            let us: Vec<f64> = frames.iter().filter_map(|f| f.pixel.map(|p| p.0)).collect();
            let vs: Vec<f64> = frames.iter().filter_map(|f| f.pixel.map(|p| p.1)).collect();
            (median(&us), median(&vs))
        }
    };
    if let Some(img) = last.image.as_ref().and_then(|i| to_mat(i).ok()) {
        let mask = object_mask(&last.obs, img.cols(), img.rows()).unwrap_or_default();
        match (stage, patch.as_ref()) {
            (Stage::Retrack, Some(pt)) => match pt.locate_on(&img, &Mat::default(), &mask) {
                // the tracked patch must land on the object as it is now
                Ok(l) if mask.at_2d::<u8>(l.pixel.1 as i32, l.pixel.0 as i32).map(|v| *v > 0).unwrap_or(false) => {
                    a.pixel_source = "sift".into();
                    pixel = onto_long_axis(l.pixel, &rect_of(&last.obs));
                    a.note(format!("patch re-tracked: {} of {} candidate matches agree ({} distinctive), moved to ({:.0}, {:.0}) px ({:.0}, {:.0} on the long axis), turned {:.1} deg",
                        l.inliers, l.candidates, l.distinctive, l.pixel.0, l.pixel.1, pixel.0, pixel.1, l.angle.to_degrees()));
                }
                Ok(l) => a.note(format!("SIFT match off the object at ({:.0}, {:.0}); using {source}", l.pixel.0, l.pixel.1)),
                Err(e) => a.note(format!("SIFT: {e}; using {source}")),
            },
            (Stage::Observe, _) => match Patch::capture(&img, &mask, pixel, &ctx.track) {
                Ok(pt) => {
                    a.note(format!("grasp patch: {} SIFT keypoints", pt.keypoints()));
                    *patch = Some(pt)
                }
                Err(e) => a.note(format!("no grasp patch kept: {e}")),
            },
            _ => {}
        }
    }
    // the planner: grasps over the object's outline on the plane of its top, the source's (or SIFT's) pixel as the prior
    let pl = plan_frame(&k, &cam, last, object_z, c.board_z, &[pixel], &c.gripper, &c.planner).map_err(NoTarget::Retry)?;
    let failed_here = failed.for_object(pl.centroid, c.planner.distinct_dist / 2.0);
    let n_failed = failed_here.len();
    let choice = choose(&pl, failed_here, &c.planner);
    let chosen = if let Choice::Grasp(_, rank) = choice { Some(rank) } else { None };
    ctx.publish_plan(&rec.trial_id, a.attempt, last, &pl, object_z, chosen, (rec.object_height, rec.object_height_sigma)).await;
    let (g, rank) = match choice {
        Choice::Grasp(g, rank) => (g, rank),
        Choice::NoGrasp => return Err(NoTarget::NoGrasp(pl.summary())),
        Choice::Exhausted => {
            return Err(NoTarget::Exhausted(format!(
                "all {} distinct grasps failed on the object where it lies ({} failed)",
                pl.grasps.len(),
                n_failed
            )))
        }
    };
    a.note(format!("planner: {}; took {}", pl.summary(), g.reason));
    Ok(Target {
        position: Vector3::new(g.center[0], g.center[1], grasp_z),
        yaw: g.gripper_yaw(),
        width: g.width,
        center: g.center,
        angle: g.angle,
        centroid: pl.centroid,
        rank,
    })
}
