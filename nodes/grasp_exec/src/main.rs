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
use grasp_exec::config::GraspExecConfig;
use grasp_exec::machine::{has_object, run_trial, safe_stop, Frame, Machine, Robot, SharedConfig};
use grasp_exec::select::Seen;
use grasp_exec::trial::{check_trial_id, Reason, Stage, TrialRecord};
use grasp_planner::Plan;
use motion::{Chain, MotionClient};
use nalgebra::Isometry3;
use pincer_common::action::{ActionCaller, FeedbackTx, GOAL_ANSWER_TIMEOUT_S};
use pincer_common::image::Pinhole;
use pincer_common::msg::pincer::{
    Approach, ApproachFeedback, ApproachGoal, ApproachResult, DetectedObjects, GraspCandidates, GraspPlan, GripperCommand, GripperState, MotionGoal,
    MotionResult, ObjectFocus, ObjectObservation, PlannedGrasp, ToolClassification, Trial, TrialAttempt, TrialFeedback, TrialGoal, TrialResult,
};
use pincer_common::msg::{CameraInfo, DiagnosticStatus, Image, Point as PointMsg, PolygonStamped, WrenchStamped};
use pincer_common::names;
use pincer_common::ros::{diag_status, qos, spawn_diagnostics, JointCache, SimClock, SteadyStream};
use pincer_common::tf::to_pose;
use pincer_common::{NodeArgs, PincerNode};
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
    objects: BTreeMap<i64, DetectedObjects>,
    info: Option<CameraInfo>,
    gripper: Option<GripperState>,
    wrench: Option<WrenchStamped>,
}

/// The outlines of a frame's objects other than the observed one (contour's observed_id; else the blob nearest
/// the observation's centroid).
fn other_outlines(d: &DetectedObjects, obs: &ObjectObservation) -> Vec<Vec<(f64, f64)>> {
    let dist = |o: &pincer_common::msg::pincer::DetectedObject| (o.centroid_u - obs.centroid_u).hypot(o.centroid_v - obs.centroid_v);
    let own = match d.objects.iter().position(|o| o.id == d.observed_id && d.observed_id != 0) {
        Some(i) => Some(i),
        None if !has_object(obs) => None,
        None => d.objects.iter().enumerate().min_by(|a, b| dist(a.1).total_cmp(&dist(b.1))).map(|(i, _)| i),
    };
    d.objects.iter().enumerate().filter(|(i, _)| Some(*i) != own).map(|(_, o)| o.contour.iter().map(|q| (q.x as f64, q.y as f64)).collect()).collect()
}

impl Latest {
    /// Drops every message kept by stamp (the clock ran back: their stamps would outrank every new one).
    fn clear_stamped(&mut self) {
        self.obs.clear();
        self.cands.clear();
        self.tools.clear();
        self.images.clear();
        self.hulls.clear();
        self.objects.clear();
    }
}

fn keep<T>(m: &mut BTreeMap<i64, T>, n: usize) {
    while m.len() > n {
        m.pop_first();
    }
}

struct Ctx<'n> {
    /// the node that made `gripper_pub` (its matched subscribers)
    node: &'n ros2_client::Node,
    cam_chain: Chain,
    joints: JointCache,
    latest: Arc<Mutex<Latest>>,
    clock: SimClock,
    cfg: SharedConfig,
    motion: MotionClient,
    approach: ActionCaller<ApproachGoal, ApproachResult, ApproachFeedback>,
    gripper_pub: ros2_client::Publisher<GripperCommand>,
    /// `names::GRIPPER_COMMAND` after the node's remappings
    gripper_topic: String,
    /// the running trial's feedback (its stage events), and its record as of the last stage (what a cancel reports)
    feedback: Mutex<Option<FeedbackTx<TrialFeedback>>>,
    snapshot: Mutex<Option<TrialRecord>>,
    plan_pub: ros2_client::Publisher<GraspPlan>,
    focus_pub: ros2_client::Publisher<ObjectFocus>,
    log: pincer_common::ros::Logger,
}

fn now(c: &SimClock) -> f64 {
    c.now().to_sec()
}

/// Asks `cancel` (a server's cancel-all, answered or None) until it answers: a request sent before the server is
/// matched is lost.
async fn until_answered<Fut: std::future::Future<Output = Option<usize>>>(cancel: impl Fn() -> Fut) -> Option<usize> {
    for _ in 0..10 {
        if let Some(k) = cancel().await {
            return Some(k);
        }
    }
    None
}

impl Ctx<'_> {
    /// Stops every goal of the approach and motion servers (what a grasp_exec that died mid-trial left running),
    /// bounded in wall time by `wall_s`: a DDS handshake, made while the clock may not run yet, and a graph
    /// without those servers must still come up. True when both servers answered.
    async fn stop_left_goals(&self, wall_s: f64) -> bool {
        let both = async { tokio::join!(until_answered(|| self.approach.cancel_all(0.5)), until_answered(|| self.motion.cancel_all(0.5))) };
        let (a, m) = tokio::time::timeout(std::time::Duration::from_secs_f64(wall_s), both).await.unwrap_or((None, None));
        if a.unwrap_or(0) + m.unwrap_or(0) > 0 {
            self.log.warn(format!("stopped goals left running: {} of approach, {} of motion", a.unwrap_or(0), m.unwrap_or(0)));
        }
        a.is_some() && m.is_some()
    }

    fn joints(&self) -> Option<Vec<f64>> {
        self.joints.get(&self.cam_chain.joint_names)
    }

    fn event(&self, trial: &str, attempt: u32, stage: Stage, message: String) {
        if let Some(fb) = self.feedback.lock().unwrap().as_ref() {
            let _ = fb.send(TrialFeedback { trial_id: trial.into(), attempt, stage: stage.name().into(), message: message.clone() });
        }
        self.log.info(format!("trial {trial} attempt {attempt}: {} {message}", stage.name()));
    }

    /// The first value `f` gives, checked now and at every step of the clock; None after `timeout` s of sim time.
    async fn wait_for<T>(&self, timeout: f64, mut f: impl FnMut(&mut Latest) -> Option<T>) -> Option<T> {
        let poll = async {
            loop {
                if let Some(v) = f(&mut self.latest.lock().unwrap()) {
                    return v;
                }
                self.clock.next_step().await;
            }
        };
        self.clock.timeout(timeout, poll).await
    }

    /// The first frame stamped at `from` (sim s) or later that has what is asked for: its observation, the
    /// source's grasp pixel when the object is seen (grasp_point or tool_id may not answer every frame) and its
    /// image. None `frame_timeout` s after `from` (after now when `from` has passed).
    async fn frame(&self, from: f64, source: Option<&str>, want_image: bool) -> Option<Frame> {
        let c = self.cfg.get();
        let after = (from * 1e9) as i64;
        self.wait_for((from - now(&self.clock)).max(0.0) + c.frame_timeout, |l| {
            for (t, obs) in l.obs.range(after..) {
                let image = l.images.get(t).cloned();
                if want_image && image.is_none() {
                    continue;
                }
                let hull: Vec<(f64, f64)> =
                    l.hulls.get(t).map(|h| h.polygon.points.iter().map(|q| (q.x as f64, q.y as f64)).collect()).unwrap_or_default();
                // every object of the frame but the observed one (contour publishes both per frame)
                let (others, objects, observed_id) = match l.objects.get(t) {
                    Some(d) => (other_outlines(d, obs), d.objects.iter().map(Seen::from_msg).collect(), d.observed_id),
                    None if !l.objects.is_empty() => continue,
                    None => (vec![], vec![], 0),
                };
                if source.is_none() || !has_object(obs) {
                    return Some(Frame { obs: obs.clone(), pixel: None, tool: None, image, hull, others, objects, observed_id });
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
                    return Some(Frame { obs: obs.clone(), pixel, tool, image, hull, others, objects, observed_id });
                }
            }
            None
        })
        .await
    }

    async fn motion(&self, tip: &str, pose: &Isometry3<f64>, straight: bool, speed: f64, check_only: bool) -> MotionResult {
        let goal =
            MotionGoal { frame_id: "base".into(), tip: tip.into(), pose: to_pose(pose), straight_line: straight, max_speed: speed, check_only };
        self.motion.request(goal, self.cfg.get().motion_timeout).await
    }

    /// Commands the gripper (`force_limit` N, 0 = the gripper's maximum) and waits (sim time) until the fingers
    /// stop, at least 0.3 s; the state then. A command with no reader would be lost and read as a close on
    /// nothing: when nothing subscribes to it within `close_timeout` s, it is not sent and the error names the topic.
    async fn gripper(&self, opening: f64, force_limit: f64) -> Result<GripperState, String> {
        let timeout = self.cfg.get().close_timeout;
        let driver = "the gripper's driver (sim_bridge)";
        pincer_common::ros::subscriber_within(&self.gripper_pub, self.node, &self.clock, timeout, &self.gripper_topic, driver).await?;
        let _ = self.gripper_pub.async_publish(GripperCommand { header: header(&self.clock, "right_gripper"), position: opening, force_limit }).await;
        let t0 = now(&self.clock);
        let clock = self.clock.clone();
        self.wait_for(timeout, |l| l.gripper.as_ref().filter(|g| now(&clock) - t0 > 0.3 && !g.moving && g.header.stamp.to_sec() > t0 + 0.25).cloned())
            .await
            .or_else(|| self.latest.lock().unwrap().gripper.clone())
            .ok_or_else(|| format!("no gripper state within {timeout:.0} s (sim_bridge)"))
    }

    /// An approach, told the object's height (NaN: unknown) so that its first step is scaled for the top.
    async fn approach(&self, object_height: f64) -> Option<ApproachResult> {
        let c = self.cfg.get();
        let g = ApproachGoal { policy: c.policy.clone(), max_steps: 0, use_marker: true, object_height };
        match self.approach.call_watched(g, c.approach_timeout, c.approach_silence, |_| {}).await {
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
        let gripper = &self.cfg.get().gripper;
        let _ = self
            .plan_pub
            .async_publish(GraspPlan {
                header,
                trial_id: trial.into(),
                attempt,
                chosen: chosen.map(|c| c as i32).unwrap_or(-1),
                object_height: height.0,
                object_height_sigma: height.1,
                jaw_opening: gripper.open_gap,
                finger_width: gripper.finger_width,
                finger_thickness: gripper.finger_thickness,
                summary: pl.summary(),
                grasps,
            })
            .await;
    }

    fn intrinsics(&self) -> Option<Pinhole> {
        let info = self.latest.lock().unwrap().info.clone();
        info.and_then(|i| Pinhole::from_info(&i).ok())
    }
}

/// The state machine's robot over DDS: the motion and approach actions, the gripper topic, the latest
/// perception messages, sim time.
impl Robot for Ctx<'_> {
    fn now(&self) -> f64 {
        now(&self.clock)
    }
    fn camera(&self) -> Option<Isometry3<f64>> {
        Ctx::camera(self)
    }
    fn intrinsics(&self) -> Option<Pinhole> {
        Ctx::intrinsics(self)
    }
    async fn frame(&self, from: f64, source: Option<&str>, want_image: bool) -> Option<Frame> {
        Ctx::frame(self, from, source, want_image).await
    }
    fn answered_since(&self, source: &str, t: f64) -> bool {
        let l = self.latest.lock().unwrap();
        let from = (t * 1e9) as i64;
        match source {
            "tool_id" => l.tools.range(from..).next().is_some(),
            _ => l.cands.range(from..).next().is_some(),
        }
    }
    async fn motion(&self, tip: &str, pose: &Isometry3<f64>, straight: bool, speed: f64, check_only: bool) -> MotionResult {
        Ctx::motion(self, tip, pose, straight, speed, check_only).await
    }
    async fn gripper(&self, opening: f64, force_limit: f64) -> Result<GripperState, String> {
        Ctx::gripper(self, opening, force_limit).await
    }
    async fn gripper_after(&self, t: f64, timeout: f64) -> Option<GripperState> {
        let clock = self.clock.clone();
        self.wait_for(timeout, |l| l.gripper.as_ref().filter(|g| g.header.stamp.to_sec() >= t && now(&clock) >= t).cloned()).await
    }
    async fn wrist_force_after(&self, t: f64, timeout: f64) -> Option<f64> {
        let clock = self.clock.clone();
        let w = self.wait_for(timeout, |l| l.wrench.as_ref().filter(|w| w.header.stamp.to_sec() >= t && now(&clock) >= t).cloned()).await?;
        let f = &w.wrench.force;
        Some((f.x * f.x + f.y * f.y + f.z * f.z).sqrt()).filter(|v| v.is_finite())
    }
    async fn approach(&self, object_height: f64) -> Option<ApproachResult> {
        Ctx::approach(self, object_height).await
    }
    async fn focus(&self, id: u32) {
        let _ = self.focus_pub.async_publish(ObjectFocus { header: header(&self.clock, ""), id }).await;
    }
    fn cancel_goals(&self) -> (bool, bool) {
        (self.approach.cancel_active(), self.motion.cancel())
    }
    async fn wait_still(&self, timeout: f64) -> bool {
        // still: every joint within 1e-4 rad of where it was STILL_S of sim time ago. (Two reads a few ms of wall
        // time apart can return the same joint-state message while the simulator is slow: not a sign of rest.)
        const STILL_S: f64 = 0.2;
        let mut since: Option<(Vec<f64>, f64)> = None;
        let names = self.cam_chain.joint_names.clone();
        let joints = self.joints.clone();
        let clock = self.clock.clone();
        self.wait_for(timeout, move |_| {
            let q = joints.get(&names)?;
            let t = now(&clock);
            match &since {
                Some((q0, t0)) if q0.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-4) => (t - t0 >= STILL_S).then_some(()),
                _ => {
                    since = Some((q, t));
                    None
                }
            }
        })
        .await
        .is_some()
    }
    fn event(&self, trial: &str, attempt: u32, stage: Stage, message: String) {
        Ctx::event(self, trial, attempt, stage, message)
    }
    fn snapshot(&self, rec: &TrialRecord) {
        *self.snapshot.lock().unwrap() = Some(rec.clone());
    }
    async fn publish_plan(&self, trial: &str, attempt: u32, f: &Frame, pl: &Plan, z: f64, chosen: Option<usize>, height: (f64, f64)) {
        Ctx::publish_plan(self, trial, attempt, f, pl, z, chosen, height).await
    }
    async fn clear_plan(&self, trial: &str) {
        let plan = GraspPlan {
            header: header(&self.clock, "base"),
            trial_id: trial.into(),
            chosen: -1,
            object_height: f64::NAN,
            object_height_sigma: f64::NAN,
            summary: "planning".into(),
            ..Default::default()
        };
        let _ = self.plan_pub.async_publish(plan).await;
    }
    fn log(&self, msg: String) {
        self.log.info(msg)
    }
}

fn header(c: &SimClock, frame: &str) -> pincer_common::msg::Header {
    pincer_common::msg::Header { stamp: c.now(), frame_id: frame.into() }
}

async fn run(cli: Cli) -> Result<()> {
    let defaults = GraspExecConfig::defaults();
    // every parameter but the robot, the result directory and the scene's shared values may change while the
    // node runs; a set is checked as a whole (the struct's validation, then the planner's gripper check) and
    // applies from the next trial
    let runtime: Vec<&str> = defaults.iter().map(|(k, _)| *k).filter(|k| !GraspExecConfig::READ_ONLY.contains(k)).collect();
    let mut n = PincerNode::start_with_runtime("grasp_exec", &defaults, &cli.node, &runtime, |p| {
        GraspExecConfig::from_params(p).map_err(|e| e.to_string())?.checked_trial_config().map(|_| ())
    })?;
    n.document(&GraspExecConfig::docs());
    let params = GraspExecConfig::from_params(&n.params)?;
    let robot = pincer_common::kinematics::Robot::from_file(&PathBuf::from(&params.urdf))?;
    let cam_chain = Chain::new(&robot, "base", "right_hand_camera_optical").map_err(|e| anyhow!("{e}"))?;
    // a bad gripper is refused here, not at the first trial
    let cfg = params.checked_trial_config().map_err(|e| anyhow!("{e}"))?;
    let seen_params = n.live.version();
    let latest = Arc::new(Mutex::new(Latest::default()));
    // messages stamped implausibly far ahead of the clock (forged, or another clock's), dropped and counted
    let future_stamps = pincer_common::ros::FutureStamps::new(&n.clock, &n.log);
    macro_rules! sub {
        ($ty:ty, $topic:expr, $q:expr, |$l:ident, $m:ident| $body:expr) => {{
            let s = n.subscribe::<$ty>($topic, <$ty>::TYPE, &$q)?;
            let l2 = latest.clone();
            let future = future_stamps.clone();
            tokio::spawn(async move {
                let st = future.stream($topic, s.async_stream());
                futures::pin_mut!(st);
                while let Some(($m, _)) = st.next().await {
                    let mut $l = l2.lock().unwrap();
                    $body;
                }
            });
        }};
    }
    // the simulator's gripper state and wrist wrench flow while it runs: readers made again when they hear nothing
    macro_rules! steady {
        ($ty:ty, $topic:expr, |$l:ident, $m:ident| $body:expr) => {{
            let s = SteadyStream::<$ty>::subscribe(&mut n, $topic, <$ty>::TYPE, &qos::reliable(10))?;
            let (l2, future) = (latest.clone(), future_stamps.clone());
            tokio::spawn(s.run(move |$m: $ty| {
                if future.keep($topic, &$m.header.stamp) {
                    let mut $l = l2.lock().unwrap();
                    $body;
                }
            }));
        }};
    }
    {
        let (l, mut jumps) =
            (latest.clone(), pincer_common::ros::ClockJumps::new(&n.clock, &n.log, "the frames, observations and candidates kept by stamp"));
        tokio::spawn(async move {
            loop {
                jumps.next().await;
                l.lock().unwrap().clear_stamped();
            }
        });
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
    steady!(GripperState, names::GRIPPER_STATE, |l, m| l.gripper = Some(m));
    steady!(WrenchStamped, names::WRIST_WRENCH, |l, m| l.wrench = Some(m));
    sub!(DetectedObjects, names::OBJECTS, qos::reliable(10), |l, m| {
        l.objects.insert(m.header.stamp.to_nanos(), m);
        keep(&mut l.objects, KEEP)
    });
    let motion = MotionClient::new(&mut n, names::MOTION_ACTION)?;
    let approach = n.action_caller(names::APPROACH_ACTION, (Approach::PACKAGE, Approach::NAME))?;
    let gripper_pub = n.publisher::<GripperCommand>(names::GRIPPER_COMMAND, GripperCommand::TYPE, &qos::reliable(10))?;
    let plan_pub = n.publisher::<GraspPlan>(names::GRASP_PLAN, GraspPlan::TYPE, &qos::reliable(10))?;
    let focus_pub = n.publisher::<ObjectFocus>(names::FOCUS, ObjectFocus::TYPE, &qos::reliable(10))?;
    let action = names::TRIAL_ACTION;
    let server = n.action_server::<TrialGoal, TrialResult, TrialFeedback>(action, (Trial::PACKAGE, Trial::NAME))?;
    std::fs::create_dir_all(&cfg.result_dir).map_err(|e| anyhow!("result_dir {}: {e}", cfg.result_dir.display()))?;
    let counts = Arc::new(Mutex::new((0u64, 0u64)));
    {
        let (counts, future) = (counts.clone(), future_stamps.clone());
        spawn_diagnostics(&mut n, move || {
            let (trials, grasped) = *counts.lock().unwrap();
            let future = future.dropped();
            diag_status(
                if future > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
                "grasp_exec",
                &format!(
                    "{trials} trials, {grasped} grasped{}",
                    if future > 0 { format!(", {future} messages stamped ahead of the clock dropped") } else { String::new() }
                ),
                &[("trials", trials.to_string()), ("grasped", grasped.to_string()), ("future_stamps_dropped", future.to_string())],
            )
        })?;
    }
    let gripper_topic = n.resolve(names::GRIPPER_COMMAND);
    let ctx = Ctx {
        node: &n.node,
        cam_chain,
        joints,
        latest: latest.clone(),
        clock: n.clock.clone(),
        cfg: SharedConfig::new(cfg),
        motion,
        approach,
        gripper_pub,
        gripper_topic,
        feedback: Mutex::new(None),
        snapshot: Mutex::new(None),
        plan_pub,
        focus_pub,
        log: n.log.clone(),
    };
    // goals a grasp_exec that died mid-trial left running are stopped before this process says it is up, so the
    // trial runner's next scene reset is not followed by the old approach stepping the arm away
    let stopped_at_start = ctx.stop_left_goals(5.0).await;
    n.log.info(format!("grasp_exec up: trial action {action}, results in {}", ctx.cfg.get().result_dir.display()));
    let shared = ctx.cfg.clone();
    let machine = Machine::new(ctx, shared.clone());
    let (live, seen_params, shared) = (n.live.clone(), Mutex::new(seen_params), &shared);
    let (live, seen_params) = (&live, &seen_params);
    let (m, ctx, counts) = (&machine, &machine.robot, &counts);
    let started = Mutex::new(0.0f64);
    let started = &started;
    pincer_common::action::serve(
        &server,
        &n.log,
        |g: &TrialGoal| {
            check_trial_id(&g.trial_id)?;
            match g.grasp_source.as_str() {
                "" | "grasp_point" | "tool_id" => Ok(()),
                other => Err(format!("grasp_source must be grasp_point, tool_id or empty, got '{other}'")),
            }
        },
        |goal: TrialGoal, fb| async move {
            let number = {
                let mut c = counts.lock().unwrap();
                c.0 += 1;
                c.0
            };
            // parameters set since the last trial apply from this one
            live.apply_changed(&mut seen_params.lock().unwrap(), &ctx.log, "this trial", |c: GraspExecConfig| {
                shared.set(c.checked_trial_config()?);
                Ok(())
            });
            let c = ctx.cfg.get(); // this trial's configuration
            let id = if goal.trial_id.is_empty() { format!("trial_{number:04}") } else { goal.trial_id.clone() };
            let source = if goal.grasp_source.is_empty() { c.default_source.clone() } else { goal.grasp_source.clone() };
            let attempts = if goal.max_attempts == 0 { c.max_attempts } else { goal.max_attempts };
            let t0 = now(&ctx.clock);
            *started.lock().unwrap() = t0;
            *ctx.feedback.lock().unwrap() = Some(fb);
            if number == 1 {
                // the first trial: left goals stopped now if a server did not answer at start-up, then the arm
                // must stand still
                if !stopped_at_start {
                    ctx.stop_left_goals(2.0 * GOAL_ANSWER_TIMEOUT_S).await;
                }
                if !ctx.wait_still(c.motion_timeout).await {
                    ctx.log.warn("the arm did not stand still before the first trial");
                }
            }
            let mut rec = TrialRecord::new(&id, &source);
            *ctx.snapshot.lock().unwrap() = Some(rec.clone());
            let timeout = c.trial_timeout;
            let pick_last: Vec<[f64; 2]> = goal.pick_last.iter().filter(|p| p.x.is_finite() && p.y.is_finite()).map(|p| [p.x, p.y]).collect();
            // a clock that runs back mid-trial is a new simulator: the trial's scene and every wait on its clock are gone
            let ran_back = ctx.clock.ran_back_after(ctx.clock.jumps_back());
            let run = tokio::select! {
                r = ctx.clock.timeout(timeout, run_trial(m, &mut rec, &source, attempts, goal.place, &pick_last)) => Some(r),
                _ = ran_back => None,
            };
            match run {
                None => {
                    let stopped = safe_stop(m).await;
                    (rec.reason, rec.message) = (
                        Reason::NodeLost,
                        format!(
                            "the clock ran back to {:.2} s during the trial (a new simulator): the trial's scene is gone; {stopped}",
                            ctx.clock.now().to_sec()
                        ),
                    );
                }
                Some(Some((reason, msg))) => (rec.reason, rec.message) = (reason, msg),
                Some(None) if now(&ctx.clock) - t0 < timeout => {
                    (rec.reason, rec.message) =
                        (Reason::Timeout, format!("the simulator's clock stopped ({:.0} s without /clock)", pincer_common::ros::CLOCK_STALL_S))
                }
                Some(None) => (rec.reason, rec.message) = (Reason::Timeout, format!("the trial took more than {timeout:.0} s of sim time")),
            }
            rec.sim_seconds = (now(&ctx.clock) - t0).max(0.0);
            if rec.reason == Reason::Grasped {
                counts.lock().unwrap().1 += 1;
            }
            let r = finish(ctx, rec);
            (r.success, r)
        },
        || async move {
            let mut rec = ctx.snapshot.lock().unwrap().take().unwrap_or_else(|| TrialRecord::new("cancelled", ""));
            ctx.event(&rec.trial_id, rec.attempts.len() as u32, Stage::Cancel, "stopping the arm, opening the gripper".into());
            let stopped = safe_stop(m).await;
            (rec.reason, rec.message) = (Reason::Cancelled, format!("cancelled by the client; {stopped}"));
            rec.sim_seconds = now(&ctx.clock) - *started.lock().unwrap();
            finish(ctx, rec)
        },
    )
    .await;
    n.log.info("grasp_exec: shutting down");
    Ok(())
}

/// The end of a trial: the done event, the record written to result_dir, and the action's result.
fn finish(ctx: &Ctx<'_>, mut rec: TrialRecord) -> TrialResult {
    rec.success = rec.reason == Reason::Grasped;
    ctx.event(
        &rec.trial_id,
        rec.attempts.len() as u32,
        Stage::Done,
        format!("{} after {} attempts ({})", rec.reason.name(), rec.attempts.len(), rec.message),
    );
    *ctx.feedback.lock().unwrap() = None;
    let path = ctx.cfg.get().result_dir.join(format!("{}.json", rec.trial_id));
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
        placed: rec.placed.unwrap_or(false),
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
