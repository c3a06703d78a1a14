//! approach: on a goal (action /pincer/approach), steps the hand over the object with a learned policy
//! (LSPI or Q-learning, loaded from config/policies) until the camera centre is over the centroid, handing
//! off to a detected ArUco marker at once (then straight to `hover_height` above it). Every step is a
//! 1 cm Cartesian move of the camera, sent to the motion node as a MotionGoal (its IK on the URDF chain, joint
//! limits, the only publisher of joint commands); the next frame is taken once motion reports the arm there.
//! Publishes each step (topic and action feedback) and one result per goal; every wait is bounded on sim
//! time; a cancel stops the step in progress.
use anyhow::{anyhow, Result};
use approach::{ApproachConfig, Policy};
use clap::Parser;
use futures::StreamExt;
use motion::{look_down, Chain, MotionClient};
use nalgebra::{Isometry3, Point3, Vector3};
use pincer_common::action::FeedbackTx;
use pincer_common::config::Shared;
use pincer_common::kinematics::Robot;
use pincer_common::msg::pincer::{
    Approach, ApproachFeedback, ApproachGoal, ApproachResult, ApproachStep, MarkerDetections, MarkerPose, MotionGoal, MotionResult, ObjectObservation,
};
use pincer_common::msg::{CameraInfo, DiagnosticStatus};
use pincer_common::names;
use pincer_common::ros::{diag_status, qos, spawn_diagnostics, FutureStamps, JointCache};
use pincer_common::tf::{pose_to_iso, to_pose};
use pincer_common::{NodeArgs, PincerNode};
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

#[derive(Parser)]
#[command(about = "Steps the hand over the object with a learned policy (LSPI / Q-learning), marker hand-off and hover")]
struct Cli {
    #[command(flatten)]
    node: NodeArgs,
}

fn main() {
    pincer_common::ros::run_node("approach", run(Cli::parse()));
}

#[derive(Default)]
struct Latest {
    obs: Option<ObjectObservation>,
    dets: BTreeMap<i64, MarkerDetections>,
    /// principal point of the live camera_info: the image centre the state is measured from
    center: Option<(f64, f64)>,
}

struct Ctx {
    chain: Chain,
    joints: JointCache,
    latest: Arc<Mutex<Latest>>,
    clock: pincer_common::ros::SimClock,
    motion: MotionClient,
    steps: ros2_client::Publisher<ApproachStep>,
    board_z: f64,
    /// the settings in force (run-time parameters); an approach uses those at its start
    settings: Shared<Tuning>,
}

/// How long a step takes and waits.
#[derive(Clone, Copy)]
struct Timing {
    move_time: f64,
    settle: f64,
    wait_timeout: f64,
}

impl Timing {
    fn of(c: &ApproachConfig) -> Self {
        Timing { move_time: c.move_time_s, settle: c.settle_s, wait_timeout: c.wait_timeout_s }
    }
}

fn now_s(c: &pincer_common::ros::SimClock) -> f64 {
    c.now().to_sec()
}

impl Ctx {
    fn joints(&self) -> Option<Vec<f64>> {
        self.joints.get(&self.chain.joint_names)
    }

    fn timing(&self) -> Timing {
        self.settings.get().timing
    }

    /// Asks motion to put the camera at `target` (one joint-space move; `step_m` > 0: a step of that length, timed
    /// to take `move_time`) and waits for its answer. The joints once motion reports the arm there;
    /// Err((OUTCOME_UNREACHABLE | OUTCOME_TIMEOUT, why)) otherwise.
    async fn move_to(&self, target: &Isometry3<f64>, step_m: f64) -> Result<Vec<f64>, (&'static str, String)> {
        // motion's duration is 1.5 x length / speed (its smooth profile's peak)
        let t = self.timing();
        let max_speed = if step_m > 0.0 { 1.5 * step_m / t.move_time } else { 0.0 };
        let goal = MotionGoal {
            frame_id: "base".into(),
            tip: "right_hand_camera_optical".into(),
            pose: to_pose(target),
            straight_line: false,
            max_speed,
            check_only: false,
        };
        let r = self.motion.request(goal, t.wait_timeout).await;
        match r.outcome.as_str() {
            MotionResult::OUTCOME_REACHED => self.joints().ok_or((ApproachResult::OUTCOME_TIMEOUT, "no joint states".into())),
            MotionResult::OUTCOME_UNREACHABLE => Err((ApproachResult::OUTCOME_UNREACHABLE, r.message)),
            MotionResult::OUTCOME_LOST => Err((ApproachResult::OUTCOME_NODE_LOST, r.message)),
            _ => Err((ApproachResult::OUTCOME_TIMEOUT, r.message)),
        }
    }

    /// The first observation taken at least `settle` s (sim time) after now, with that frame's marker detections;
    /// without them `DETECTIONS_WAIT_S` after the first such observation arrived (aruco_pose late or gone: newer
    /// observations keep replacing the one waited for, so the wait counts from the first).
    async fn fresh_frame(&self) -> Option<(ObjectObservation, Option<MarkerDetections>)> {
        const DETECTIONS_WAIT_S: f64 = 0.3;
        let t = self.timing();
        let after = now_s(&self.clock) + t.settle;
        let mut first_seen: Option<f64> = None;
        let poll = async {
            loop {
                self.clock.next_step().await;
                let l = self.latest.lock().unwrap();
                if let Some(o) = l.obs.as_ref().filter(|o| o.header.stamp.to_sec() >= after) {
                    let stamp = o.header.stamp.to_nanos();
                    if let Some(d) = l.dets.get(&stamp) {
                        return (o.clone(), Some(d.clone()));
                    }
                    let now = now_s(&self.clock);
                    if now - *first_seen.get_or_insert(now) > DETECTIONS_WAIT_S {
                        return (o.clone(), None);
                    }
                }
            }
        };
        self.clock.timeout(t.settle + t.wait_timeout, poll).await
    }
}

async fn run(cli: Cli) -> Result<()> {
    let (mut n, cfg) = PincerNode::start_config::<ApproachConfig>("approach", &cli.node, &ApproachConfig::READ_ONLY)?;
    let robot = Robot::from_file(&PathBuf::from(&cfg.urdf))?;
    let chain = Chain::new(&robot, "base", "right_hand_camera_optical").map_err(|e| anyhow!("{e}"))?;
    let policy_dir = PathBuf::from(&cfg.policy_dir);
    // load every policy up front: a missing file is a start-up error, not a surprise mid-trial
    let mut policies: HashMap<String, Policy> = HashMap::new();
    for name in ["lspi", "q"] {
        match Policy::load(&policy_dir.join(format!("{name}.json"))) {
            Ok(pol) => {
                policies.insert(name.into(), pol);
            }
            Err(e) if name == cfg.default_policy => return Err(e),
            Err(e) => n.log.warn(format!("policy '{name}' not available: {e:#}")),
        }
    }
    let latest = Arc::new(Mutex::new(Latest::default()));
    let joints = JointCache::subscribe(&mut n, names::JOINT_STATES)?;
    let obs_sub = n.subscribe::<ObjectObservation>(names::OBSERVATION, ObjectObservation::TYPE, &qos::reliable(10))?;
    let det_sub = n.subscribe::<MarkerDetections>(names::MARKER_DETECTIONS, MarkerDetections::TYPE, &qos::reliable(10))?;
    let ci_sub = n.subscribe::<CameraInfo>(names::CAMERA_INFO, CameraInfo::TYPE, &qos::sensor(5))?;
    let motion = MotionClient::new(&mut n, names::MOTION_ACTION)?;
    let steps = n.publisher::<ApproachStep>(names::APPROACH_STEP, ApproachStep::TYPE, &qos::reliable(50))?;
    let action = names::APPROACH_ACTION;
    let server = n.action_server::<ApproachGoal, ApproachResult, ApproachFeedback>(action, (Approach::PACKAGE, Approach::NAME))?;
    // forged future stamps would keep the detections store full of entries newer than every real frame
    let future = FutureStamps::new(&n.clock, &n.log);
    {
        let (l, future) = (latest.clone(), future.clone());
        let mut jumps = pincer_common::ros::ClockJumps::new(&n.clock, &n.log, "the marker detections");
        tokio::spawn(async move {
            let a = future.stream(names::OBSERVATION, obs_sub.async_stream());
            let b = future.stream(names::MARKER_DETECTIONS, det_sub.async_stream());
            futures::pin_mut!(a, b);
            loop {
                if jumps.ran_back() {
                    l.lock().unwrap().dets.clear();
                }
                tokio::select! {
                    Some((m, _)) = a.next() => l.lock().unwrap().obs = Some(m),
                    Some((m, _)) = b.next() => {
                        let mut g = l.lock().unwrap();
                        g.dets.insert(m.header.stamp.to_nanos(), m);
                        while g.dets.len() > 20 { g.dets.pop_first(); }
                    }
                    else => break,
                }
            }
        });
        let l = latest.clone();
        tokio::spawn(async move {
            let s = ci_sub.async_stream();
            futures::pin_mut!(s);
            while let Some(m) = s.next().await {
                if let Ok((m, _)) = m {
                    if m.k[0] > 0.0 {
                        l.lock().unwrap().center = Some((m.k[2], m.k[5]));
                    }
                }
            }
        });
    }
    let ctx = Ctx {
        chain,
        joints,
        latest: latest.clone(),
        clock: n.clock.clone(),
        motion,
        steps,
        board_z: cfg.board_plane_z,
        settings: Shared::new(Tuning::of(&cfg)),
    };
    n.log.info(format!("approach up: action {action}, policies {:?}, default {}", policies.keys().collect::<Vec<_>>(), cfg.default_policy));
    let counts = Arc::new(Mutex::new((0u64, 0u64)));
    {
        let (counts, future) = (counts.clone(), future.clone());
        spawn_diagnostics(&mut n, move || {
            let (done, succeeded) = *counts.lock().unwrap();
            diag_status(
                DiagnosticStatus::OK,
                "approach",
                &format!("{done} approaches, {succeeded} aligned or hovering"),
                &[("approaches", done.to_string()), ("succeeded", succeeded.to_string()), ("future_stamps_dropped", future.dropped().to_string())],
            )
        })?;
    }
    // the parameters a goal uses: those in force when it starts (`param set` applies from the next approach)
    let (live, seen) = (n.live.clone(), Mutex::new(n.live.version()));
    let (ctx, policies, counts, log, live, seen) = (&ctx, &policies, &counts, &n.log, &live, &seen);
    let known: Vec<String> = policies.keys().cloned().collect();
    pincer_common::action::serve(
        &server,
        &n.log,
        |_| Ok(()),
        |goal: ApproachGoal, fb| {
            let known = known.clone();
            async move {
                live.apply_changed(&mut seen.lock().unwrap(), log, "this approach", |c: ApproachConfig| {
                    ctx.settings.set(Tuning::of(&c));
                    Ok(())
                });
                let t = ctx.settings.get();
                let (cfg, max_default, default_policy) = (t.step, t.max_steps, t.default_policy.clone());
                let name = if goal.policy.is_empty() { default_policy } else { goal.policy.clone() };
                let max_steps = if goal.max_steps == 0 { max_default } else { goal.max_steps };
                let mut result = ApproachResult { policy: name.clone(), marker_id: -1, ..Default::default() };
                match policies.get(&name) {
                    None => {
                        result.outcome = ApproachResult::OUTCOME_REFUSED.into();
                        result.message = format!("no policy '{name}' (have {known:?})");
                    }
                    Some(_) if goal.object_height.is_infinite() || goal.object_height < 0.0 => {
                        result.outcome = ApproachResult::OUTCOME_REFUSED.into();
                        result.message = format!("object_height {} is not a height (metres >= 0, or NaN for unknown)", goal.object_height);
                    }
                    Some(pol) => {
                        log.info(format!("approach: policy {name}, up to {max_steps} steps, marker hand-off {}", goal.use_marker));
                        let height = if goal.object_height.is_finite() && goal.object_height > 0.0 { goal.object_height } else { 0.0 };
                        let (outcome, steps_used, err, marker, msg) = approach_once(ctx, pol, max_steps, goal.use_marker, &cfg, height, &fb).await;
                        result.outcome = outcome.into();
                        result.steps = steps_used;
                        result.final_error_px = err;
                        result.marker_id = marker;
                        result.message = msg;
                    }
                }
                if let Some(q) = ctx.joints() {
                    result.camera_pose = to_pose(&ctx.chain.fk(&q));
                }
                let ok = matches!(result.outcome.as_str(), ApproachResult::OUTCOME_ALIGNED | ApproachResult::OUTCOME_HOVER);
                {
                    let mut c = counts.lock().unwrap();
                    c.0 += 1;
                    c.1 += ok as u64;
                }
                log.info(format!("approach: {} after {} steps ({})", result.outcome, result.steps, result.message));
                pincer_common::action::fit_reply(&mut result, |r| vec![&mut r.message]);
                (ok, result)
            }
        },
        || async move {
            ctx.motion.cancel();
            let mut result = ApproachResult { outcome: ApproachResult::OUTCOME_CANCELLED.into(), marker_id: -1, ..Default::default() };
            result.message = "cancelled: the step in progress was stopped".into();
            if let Some(q) = ctx.joints() {
                result.camera_pose = to_pose(&ctx.chain.fk(&q));
            }
            result
        },
    )
    .await;
    n.log.info("approach: shutting down");
    Ok(())
}

/// How an approach steps (the node's parameters).
#[derive(Clone, Copy)]
struct StepConfig {
    step_m: f64,
    approach_h: f64,
    hover_h: f64,
    lost_frames: u32,
    marker_min: f64,
    hover_corrections: u32,
    hover_tol: f64,
}

/// An approach's parameters: how it steps and waits, its default budget and policy (set between approaches).
#[derive(Clone)]
struct Tuning {
    timing: Timing,
    step: StepConfig,
    max_steps: u32,
    default_policy: String,
}

impl Tuning {
    fn of(c: &ApproachConfig) -> Self {
        Tuning {
            timing: Timing::of(c),
            step: StepConfig {
                step_m: c.step_m,
                approach_h: c.approach_height,
                hover_h: c.hover_height,
                lost_frames: c.lost_frames,
                marker_min: c.marker_min_side_px,
                hover_corrections: c.hover_corrections,
                hover_tol: c.hover_tolerance_m,
            },
            max_steps: c.max_steps,
            default_policy: c.default_policy.clone(),
        }
    }
}

/// Where a detected marker's centre is in the base frame, seen by the camera at `cam`.
fn marker_in_base(cam: &Isometry3<f64>, m: &MarkerPose) -> Point3<f64> {
    cam * Point3::from(pose_to_iso(&m.pose).translation.vector)
}

/// The hand-off: the camera to `hover_h` above the marker `id` seen at `mp` (base frame), then up to
/// `hover_corrections` times the marker measured again from there (nearer and centred, its pose is better than
/// from the view that found it) and the camera moved onto the new target when it is more than `hover_tol` away.
/// The marker's last position and the corrections made; Err as `move_to`. A frame without the marker ends the
/// corrections (the hover stands where it is).
async fn hover(ctx: &Ctx, cfg: &StepConfig, id: i32, mut mp: Point3<f64>, yaw: f64) -> Result<(Point3<f64>, u32), (&'static str, String)> {
    let target = |p: &Point3<f64>| look_down(Vector3::new(p.x, p.y, p.z + cfg.hover_h), yaw);
    let mut q = ctx.move_to(&target(&mp), 0.0).await?;
    let mut made = 0;
    while made < cfg.hover_corrections {
        let Some((_, Some(d))) = ctx.fresh_frame().await else { break };
        let Some(m) = d.markers.iter().find(|m| m.id == id) else { break };
        let cam = ctx.chain.fk(&q);
        let seen = marker_in_base(&cam, m);
        let t = target(&seen);
        mp = seen;
        if (t.translation.vector - cam.translation.vector).norm() <= cfg.hover_tol {
            break;
        }
        q = ctx.move_to(&t, 0.0).await?;
        made += 1;
    }
    Ok((mp, made))
}

/// One approach; returns (outcome, steps, final error px, marker id, message).
async fn approach_once(
    ctx: &Ctx,
    pol: &Policy,
    max_steps: u32,
    use_marker: bool,
    cfg: &StepConfig,
    object_height: f64,
    fb: &FeedbackTx<ApproachFeedback>,
) -> (&'static str, u32, f64, i32, String) {
    let StepConfig { step_m, approach_h, lost_frames, marker_min, .. } = *cfg;
    use ApproachResult as R;
    let Some(mut q) = ctx.joints() else { return (R::OUTCOME_TIMEOUT, 0, 0.0, -1, "no joint states".into()) };
    // look straight down from approach_height above the board, where the policy's step model holds
    let cam = ctx.chain.fk(&q);
    let yaw = {
        let x = cam.rotation * Vector3::x();
        x.y.atan2(x.x)
    };
    let target = look_down(Vector3::new(cam.translation.x, cam.translation.y, ctx.board_z + approach_h), yaw);
    q = match ctx.move_to(&target, 0.0).await {
        Ok(q) => q,
        Err((outcome, e)) => return (outcome, 0, 0.0, -1, format!("approach height: {e}")),
    };
    let mdp = pol.mdp;
    let model_step_px = mdp.model.step_px() * (step_m / mdp.model.step_m);
    let (mut lost, mut steps, mut last_touch_border) = (0u32, 0u32, false);
    // pixels one step moves the centroid: first from the depth of the object's top (the goal's height; the
    // board's when unknown), then measured after every step (a tall object is nearer the camera than the
    // board, so its image moves more per step)
    let mut px_per_step: Option<f64> = None;
    let mut last: Option<((f64, f64), approach::Action)> = None;
    loop {
        let Some((obs, dets)) = ctx.fresh_frame().await else {
            return (R::OUTCOME_NODE_LOST, steps, 0.0, -1, "no perception frames in time (camera_ingest, contour, aruco_pose)".into());
        };
        let cam = ctx.chain.fk(&q);
        // marker hand-off: the moment a usable marker is seen, straight to hover_height above it
        if use_marker {
            if let Some(m) = dets.as_ref().and_then(|d| {
                d.markers.iter().find(|m| {
                    let c = &m.corners;
                    let side = ((c[0] - c[2]).hypot(c[1] - c[3]) + (c[2] - c[4]).hypot(c[3] - c[5])) as f64 / 2.0;
                    side >= marker_min
                })
            }) {
                let mp = marker_in_base(&cam, m);
                return match hover(ctx, cfg, m.id, mp, yaw).await {
                    Ok((mp, made)) => (
                        R::OUTCOME_HOVER,
                        steps,
                        0.0,
                        m.id,
                        format!("marker {} at base ({:.3}, {:.3}, {:.3}), {made} hover corrections", m.id, mp.x, mp.y, mp.z),
                    ),
                    Err((outcome, e)) => (outcome, steps, 0.0, m.id, format!("hover above marker {}: {e}", m.id)),
                };
            }
        }
        let has_object = obs.sees_object() && obs.area_px > 0.0;
        if !has_object {
            lost += 1;
            if lost >= lost_frames {
                return if last_touch_border {
                    (R::OUTCOME_LEFT_VIEW, steps, 0.0, -1, "the object left the image".into())
                } else {
                    (R::OUTCOME_LOST, steps, 0.0, -1, format!("no object for {lost} frames: {}", obs.status_text))
                };
            }
            continue;
        }
        lost = 0;
        last_touch_border = obs.status == ObjectObservation::STATUS_TOUCHES_EDGE;
        // the state, and the same state scaled so that one step is the policy's model step
        let Some((cu, cv)) = ctx.latest.lock().unwrap().center else {
            return (R::OUTCOME_TIMEOUT, steps, 0.0, -1, "no calibrated camera_info".into());
        };
        let s = (cu - obs.centroid_u, cv - obs.centroid_v);
        let z_now = cam.translation.z - ctx.board_z;
        let from_board = mdp.model.fx * step_m / (z_now - object_height).max(0.05);
        if let Some((prev, a)) = last {
            let d = mdp.model.delta(a);
            // the shift along the step's direction in the image (the model's direction, the image's magnitude)
            let moved = ((s.0 - prev.0) * d.0 + (s.1 - prev.1) * d.1) / d.0.hypot(d.1).max(1e-9);
            let est = px_per_step.unwrap_or(from_board);
            if moved > 0.5 * est && moved < 2.0 * est {
                px_per_step = Some(match px_per_step {
                    None => moved,
                    Some(e) => 0.5 * e + 0.5 * moved,
                });
            }
        }
        let scale = model_step_px / px_per_step.unwrap_or(from_board);
        let ss = (s.0 * scale, s.1 * scale);
        let err = s.0.hypot(s.1);
        if mdp.is_goal(ss) {
            return (R::OUTCOME_ALIGNED, steps, err, -1, format!("centroid {err:.1} px from the image centre"));
        }
        if steps >= max_steps {
            return (R::OUTCOME_BUDGET, steps, err, -1, format!("{max_steps} steps used, {err:.1} px left"));
        }
        let a = pol.act(ss);
        last = Some((s, a));
        let (dx, dy) = a.base_dir();
        // q has not changed since `cam` was computed for this frame
        let target = Isometry3::from_parts(
            nalgebra::Translation3::new(cam.translation.x + dx * step_m, cam.translation.y + dy * step_m, cam.translation.z),
            cam.rotation,
        );
        let msg = ApproachStep {
            header: obs.header.clone(),
            step: steps + 1,
            state_u: s.0,
            state_v: s.1,
            scaled_u: ss.0,
            scaled_v: ss.1,
            action: a.name().into(),
            camera_height: z_now,
            px_per_step: px_per_step.unwrap_or(from_board),
        };
        let _ = ctx.steps.async_publish(msg).await;
        let _ = fb.send(ApproachFeedback { steps: steps + 1, action: a.name().into(), error_px: err });
        q = match ctx.move_to(&target, step_m).await {
            Ok(q) => q,
            Err((outcome, e)) => return (outcome, steps, err, -1, format!("step {}: {e}", steps + 1)),
        };
        steps += 1;
    }
}
