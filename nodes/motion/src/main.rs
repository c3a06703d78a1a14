//! motion: Cartesian goals (action /pincer/motion, pincer_msgs/action/Motion) to joint trajectories. Each goal is
//! planned on the URDF chain (IK with joint limits; a straight line of the tip or one joint-space move), sent
//! as one JointTrajectory, and answered with one MotionResult: reached, reachable (check_only), unreachable
//! (refused with the reason, nothing sent) or failed (the arm did not arrive within the plan's duration plus
//! `arrive_timeout_s` of sim time, or nothing subscribed to the joint command topic that long), or cancelled
//! (the arm holds where it is). One goal at a time: a goal while one runs is rejected.
use anyhow::{anyhow, Result};
use clap::Parser;
use motion::{plan_joint, plan_line, Chain, IkOptions, PlanOptions};
use pincer_common::action::FeedbackTx;
use pincer_common::config::Shared;
use pincer_common::kinematics::Robot;
use pincer_common::msg::pincer::{Motion, MotionFeedback, MotionGoal, MotionResult};
use pincer_common::msg::{DiagnosticStatus, Duration, JointTrajectory, JointTrajectoryPoint};
use pincer_common::names;
use pincer_common::ros::{diag_status, qos, spawn_diagnostics, JointCache, SimClock};
use pincer_common::tf::pose_to_iso;
use pincer_common::{NodeArgs, PincerNode};
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

#[derive(Parser)]
#[command(about = "Cartesian goals to joint trajectories: IK on the URDF chain, straight-line moves, reached / unreachable / failed feedback")]
struct Cli {
    #[command(flatten)]
    node: NodeArgs,
}

fn main() {
    pincer_common::ros::run_node("motion", run(Cli::parse()));
}

async fn run(cli: Cli) -> Result<()> {
    use motion::MotionConfig;
    let (mut n, cfg) = PincerNode::start_config::<MotionConfig>("motion", &cli.node, &MotionConfig::READ_ONLY)?;
    let robot = Robot::from_file(&PathBuf::from(&cfg.urdf))?;
    let base = cfg.base_frame.clone();
    let mut chains: HashMap<String, Chain> = HashMap::new();
    for tip in ["right_gripper", "right_hand_camera_optical"] {
        chains.insert(tip.into(), Chain::new(&robot, &base, tip).map_err(|e| anyhow!("{e}"))?);
    }
    if !chains.contains_key(&cfg.default_tip) {
        anyhow::bail!("default_tip must be right_gripper or right_hand_camera_optical, got '{}'", cfg.default_tip)
    }
    let joints = JointCache::subscribe(&mut n, names::JOINT_STATES)?;
    let traj_pub = n.publisher::<JointTrajectory>(names::JOINT_COMMAND, JointTrajectory::TYPE, &qos::reliable(10))?;
    let action = names::MOTION_ACTION;
    let server = n.action_server::<MotionGoal, MotionResult, MotionFeedback>(action, (Motion::PACKAGE, Motion::NAME))?;
    let counts = Arc::new(Mutex::new(Counts::default()));
    {
        let counts = counts.clone();
        spawn_diagnostics(&mut n, move || {
            let c = *counts.lock().unwrap();
            diag_status(
                DiagnosticStatus::OK,
                "motion",
                &format!("{} goals: {} refused, {} failed, {} cancelled", c.done, c.refused, c.failed, c.cancelled),
                &[
                    ("goals", c.done.to_string()),
                    ("refused", c.refused.to_string()),
                    ("failed", c.failed.to_string()),
                    ("cancelled", c.cancelled.to_string()),
                ],
            )
        })?;
    }
    n.log.info(format!("motion up: action {action}, tips {:?}", chains.keys().collect::<Vec<_>>()));
    let tuning = Shared::new(Tuning::of(&cfg));
    let traj_pub_topic = n.resolve(names::JOINT_COMMAND);
    let mover = Mover { chains, base, tuning, joints, traj_pub, traj_pub_topic, clock: n.clock.clone(), log: n.log.clone() };
    let (live, seen) = (n.live.clone(), Mutex::new(n.live.version()));
    let (m, c, live, seen, node) = (&mover, &counts, &live, &seen, &n.node);
    pincer_common::action::serve(
        &server,
        &n.log,
        |_| Ok(()),
        |goal, fb| async move {
            // parameters set since the last goal apply from this one
            live.apply_changed(&mut seen.lock().unwrap(), &m.log, "this goal", |cfg: MotionConfig| {
                m.tuning.set(Tuning::of(&cfg));
                Ok(())
            });
            let mut res = m.execute(&goal, &fb, node).await;
            pincer_common::action::fit_reply(&mut res, |r| vec![&mut r.message]);
            let mut k = c.lock().unwrap();
            k.done += 1;
            match res.outcome.as_str() {
                MotionResult::OUTCOME_UNREACHABLE => k.refused += 1,
                MotionResult::OUTCOME_FAILED => k.failed += 1,
                _ => {}
            }
            let ok = matches!(res.outcome.as_str(), MotionResult::OUTCOME_REACHED | MotionResult::OUTCOME_REACHABLE);
            if !ok {
                m.log.warn(format!("motion goal: {} ({})", res.outcome, res.message));
            }
            (ok, res)
        },
        || async move {
            c.lock().unwrap().cancelled += 1;
            m.hold().await
        },
    )
    .await;
    n.log.info("motion: shutting down");
    Ok(())
}

#[derive(Default, Clone, Copy)]
struct Counts {
    done: u64,
    refused: u64,
    failed: u64,
    cancelled: u64,
}

/// The planning and arrival settings (the node's parameters; set between goals).
#[derive(Clone)]
struct Tuning {
    default_tip: String,
    opts: PlanOptions,
    arrive_tol: f64,
    arrive_timeout: f64,
}

impl Tuning {
    fn of(cfg: &motion::MotionConfig) -> Self {
        let opts = PlanOptions {
            waypoint_spacing: cfg.waypoint_spacing_m,
            max_tip_speed: cfg.max_tip_speed,
            max_joint_speed: cfg.max_joint_speed,
            max_joint_step: cfg.max_joint_step,
            min_duration: cfg.min_duration_s,
            ik: IkOptions { position_tol: cfg.position_tol_m, orientation_tol: cfg.orientation_tol_rad, ..IkOptions::default() },
        };
        Tuning { default_tip: cfg.default_tip.clone(), opts, arrive_tol: cfg.arrive_tol_rad, arrive_timeout: cfg.arrive_timeout_s }
    }
}

struct Mover {
    chains: HashMap<String, Chain>,
    base: String,
    /// the settings in force; a goal uses those at its start
    tuning: Shared<Tuning>,
    joints: JointCache,
    traj_pub: ros2_client::Publisher<JointTrajectory>,
    /// the trajectory topic after remapping, for messages
    traj_pub_topic: String,
    clock: SimClock,
    log: pincer_common::ros::Logger,
}

fn finite_pose(p: &pincer_common::msg::Pose) -> bool {
    let (t, q) = (&p.position, &p.orientation);
    let all = [t.x, t.y, t.z, q.x, q.y, q.z, q.w];
    all.iter().all(|v| v.is_finite()) && (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt() > 0.5
}

impl Mover {
    fn header(&self) -> pincer_common::msg::Header {
        pincer_common::msg::Header { stamp: self.clock.now(), frame_id: self.base.clone() }
    }

    /// Plans and (unless check_only) runs one goal; feedback while the arm moves. `node` is the node that made
    /// the trajectory publisher (for its matched subscribers).
    async fn execute(&self, goal: &MotionGoal, fb: &FeedbackTx<MotionFeedback>, node: &ros2_client::Node) -> MotionResult {
        let mut res = MotionResult::default();
        let tuning = self.tuning.get();
        let tip = if goal.tip.is_empty() { tuning.default_tip.clone() } else { goal.tip.clone() };
        let q0: Option<Vec<f64>> = self.chains.get(&tip).and_then(|c| self.joints.get(&c.joint_names));
        let outcome: Result<motion::Plan, String> = match (self.chains.get(&tip), q0) {
            (None, _) => Err(format!("unknown tip '{tip}' (right_gripper or right_hand_camera_optical)")),
            (_, None) => Err("no joint states yet".into()),
            _ if !goal.frame_id.is_empty() && goal.frame_id != self.base => Err(format!("goal frame '{}' is not '{}'", goal.frame_id, self.base)),
            _ if !finite_pose(&goal.pose) => Err("the pose has a NaN or infinite value, or a zero quaternion".into()),
            _ if !(goal.max_speed.is_finite() && goal.max_speed >= 0.0) => Err(format!("max_speed {} is not a finite value >= 0", goal.max_speed)),
            (Some(c), Some(q0)) => {
                let target = pose_to_iso(&goal.pose);
                let mut o = tuning.opts.clone();
                if goal.max_speed > 0.0 {
                    o.max_tip_speed = goal.max_speed.min(tuning.opts.max_tip_speed * 4.0);
                }
                let r = if goal.straight_line { plan_line(c, &q0, &target, &o) } else { plan_joint(c, &q0, &target, &o) };
                r.map_err(|e| e.to_string())
            }
        };
        let plan = match outcome {
            Err(msg) => {
                res.outcome = MotionResult::OUTCOME_UNREACHABLE.into();
                res.message = msg;
                return res;
            }
            Ok(plan) => plan,
        };
        res.waypoints = plan.joints.len() as u32;
        res.duration = plan.duration();
        if goal.check_only {
            res.outcome = MotionResult::OUTCOME_REACHABLE.into();
            return res;
        }
        let chain = &self.chains[&tip];
        let points = plan
            .joints
            .iter()
            .zip(&plan.times)
            .skip(1)
            .map(|(q, t)| JointTrajectoryPoint { positions: q.clone(), time_from_start: Duration::from_sec(*t), ..Default::default() })
            .collect();
        // a trajectory published before the arm's driver subscribes is lost, and the arm would "not arrive":
        // wait for a subscriber (sim time, as long as an arrival may take), else say what is missing
        let driver = "the arm's driver (sim_bridge)";
        let subscribed =
            pincer_common::ros::subscriber_within(&self.traj_pub, node, &self.clock, tuning.arrive_timeout, &self.traj_pub_topic, driver);
        if let Err(e) = subscribed.await {
            res.outcome = MotionResult::OUTCOME_FAILED.into();
            res.message = e;
            return res;
        }
        let msg = JointTrajectory { header: self.header(), joint_names: chain.joint_names.clone(), points };
        if self.traj_pub.async_publish(msg).await.is_err() {
            res.outcome = MotionResult::OUTCOME_FAILED.into();
            res.message = "could not publish the trajectory".into();
            return res;
        }
        let goal_q = plan.target().to_vec();
        let t0 = self.clock.now().to_sec();
        let deadline = t0 + plan.duration() + tuning.arrive_timeout;
        let mut last_fb = t0;
        loop {
            let stalled = self.clock.timeout(0.01, std::future::pending::<()>());
            let before = std::time::Instant::now();
            stalled.await;
            let q = self.joints.get(&chain.joint_names);
            let t = self.clock.now().to_sec();
            if t - last_fb >= 0.1 {
                last_fb = t;
                let _ = fb.send(MotionFeedback { elapsed: t - t0, progress: ((t - t0) / plan.duration().max(1e-6)).min(1.0) });
            }
            if let Some(q) = q {
                if t - t0 >= plan.duration() && q.iter().zip(&goal_q).all(|(a, b)| (a - b).abs() < tuning.arrive_tol) {
                    res.outcome = MotionResult::OUTCOME_REACHED.into();
                    res.position_error = (chain.fk(&q).translation.vector - pose_to_iso(&goal.pose).translation.vector).norm();
                    res.message = format!("{} waypoints in {:.2} s", plan.joints.len(), t - t0);
                    return res;
                }
            }
            if t > deadline || before.elapsed().as_secs_f64() >= pincer_common::ros::CLOCK_STALL_S {
                res.outcome = MotionResult::OUTCOME_FAILED.into();
                res.message = format!("the arm did not arrive within {:.1} s of sim time", plan.duration() + tuning.arrive_timeout);
                return res;
            }
        }
    }

    /// Stops the arm where it is (a one-point trajectory at the measured joints) after a cancel.
    async fn hold(&self) -> MotionResult {
        let chain = &self.chains[&self.tuning.get().default_tip];
        let mut res = MotionResult { outcome: MotionResult::OUTCOME_CANCELLED.into(), ..Default::default() };
        match self.joints.get(&chain.joint_names) {
            Some(q) => {
                let point = JointTrajectoryPoint { positions: q, time_from_start: Duration::from_sec(0.05), ..Default::default() };
                let msg = JointTrajectory { header: self.header(), joint_names: chain.joint_names.clone(), points: vec![point] };
                res.message = match self.traj_pub.async_publish(msg).await {
                    Ok(()) => "cancelled: the arm holds where it was".into(),
                    Err(e) => format!("cancelled, but the hold trajectory could not be sent: {e:?}"),
                };
            }
            None => res.message = "cancelled, but no joint states to hold".into(),
        }
        res
    }
}
