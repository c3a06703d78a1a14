//! motion: Cartesian goals (/pincer/motion/goal, pincer_msgs/MotionGoal) to joint trajectories. Each goal is
//! planned on the URDF chain (IK with joint limits; a straight line of the tip or one joint-space move), sent
//! as one JointTrajectory, and answered with one MotionResult: reached, reachable (check_only), unreachable
//! (refused with the reason, nothing sent) or failed (the arm did not arrive within the plan's duration plus
//! `arrive_timeout_s` of sim time). Goals run one at a time in arrival order.
use anyhow::{anyhow, Result};
use clap::Parser;
use futures::StreamExt;
use motion::{plan_joint, plan_line, Chain, IkOptions, PlanOptions};
use pincer_common::kinematics::Robot;
use pincer_common::msg::pincer::{MotionGoal, MotionResult};
use pincer_common::msg::{DiagnosticArray, DiagnosticStatus, Duration, JointTrajectory, JointTrajectoryPoint};
use pincer_common::ros::{diag_status, diagnostics_publisher, qos, JointCache};
use pincer_common::tf::pose_to_iso;
use pincer_common::{NodeArgs, PincerNode};
use ros2_client::ParameterValue as P;
use std::collections::{HashMap, VecDeque};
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

#[derive(Default)]
struct Shared {
    goals: VecDeque<MotionGoal>,
}

async fn run(cli: Cli) -> Result<()> {
    let defaults = [
        ("urdf", P::String("urdf/baxter_right_arm.urdf".into())),
        ("base_frame", P::String("base".into())),
        ("default_tip", P::String("right_gripper".into())),
        ("waypoint_spacing_m", P::Double(0.01)),
        ("max_tip_speed", P::Double(0.25)),
        ("max_joint_speed", P::Double(1.5)),
        ("max_joint_step", P::Double(0.25)),
        ("min_duration_s", P::Double(0.15)),
        ("position_tol_m", P::Double(5e-4)),
        ("orientation_tol_rad", P::Double(3e-3)),
        ("arrive_tol_rad", P::Double(3e-3)),
        ("arrive_timeout_s", P::Double(3.0)),
        ("goal_topic", P::String("/pincer/motion/goal".into())),
        ("result_topic", P::String("/pincer/motion/result".into())),
        ("joint_states_topic", P::String("/robot/joint_states".into())),
        ("joint_command_topic", P::String("/robot/limb/right/joint_command".into())),
    ];
    let mut n = PincerNode::start("motion", &defaults, &cli.node)?;
    let p = n.params.clone();
    let robot = Robot::from_file(&PathBuf::from(p.string("urdf")))?;
    let base = p.string("base_frame");
    let mut chains: HashMap<String, Chain> = HashMap::new();
    for tip in ["right_gripper", "right_hand_camera_optical"] {
        chains.insert(tip.into(), Chain::new(&robot, &base, tip).map_err(|e| anyhow!("{e}"))?);
    }
    let default_tip = p.string("default_tip");
    if !chains.contains_key(&default_tip) {
        anyhow::bail!("default_tip must be right_gripper or right_hand_camera_optical, got '{default_tip}'")
    }
    let opts = PlanOptions {
        waypoint_spacing: p.f64("waypoint_spacing_m"),
        max_tip_speed: p.f64("max_tip_speed"),
        max_joint_speed: p.f64("max_joint_speed"),
        max_joint_step: p.f64("max_joint_step"),
        min_duration: p.f64("min_duration_s"),
        ik: IkOptions { position_tol: p.f64("position_tol_m"), orientation_tol: p.f64("orientation_tol_rad"), ..IkOptions::default() },
    };
    let (arrive_tol, arrive_timeout) = (p.f64("arrive_tol_rad"), p.f64("arrive_timeout_s"));
    let shared = Arc::new(Mutex::new(Shared::default()));
    let joints = JointCache::subscribe(&mut n, &p.string("joint_states_topic"))?;
    let goal_sub = n.subscribe::<MotionGoal>(&p.string("goal_topic"), MotionGoal::TYPE, &qos::reliable(20))?;
    let traj_pub = n.publisher::<JointTrajectory>(&p.string("joint_command_topic"), JointTrajectory::TYPE, &qos::reliable(10))?;
    let result_pub = n.publisher::<MotionResult>(&p.string("result_topic"), MotionResult::TYPE, &qos::reliable(20))?;
    let diag = diagnostics_publisher(&mut n)?;
    {
        let s = shared.clone();
        tokio::spawn(async move {
            let st = goal_sub.async_stream();
            futures::pin_mut!(st);
            while let Some(m) = st.next().await {
                if let Ok((m, _)) = m {
                    s.lock().unwrap().goals.push_back(m);
                }
            }
        });
    }
    n.log.info(format!("motion up: goals on {}, tips {:?}", p.string("goal_topic"), chains.keys().collect::<Vec<_>>()));
    let (mut done, mut refused, mut failed) = (0u64, 0u64, 0u64);
    let mut tick = tokio::time::interval(std::time::Duration::from_secs(1));
    let now = |c: &pincer_common::ros::SimClock| c.now().to_sec();
    loop {
        let goal = tokio::select! {
            _ = pincer_common::ros::shutdown_signal() => break,
            _ = tick.tick() => {
                let st = diag_status(DiagnosticStatus::OK, "motion", &format!("{done} goals: {refused} refused, {failed} failed"),
                                     &[("goals", done.to_string()), ("refused", refused.to_string()), ("failed", failed.to_string())]);
                let _ = diag.async_publish(DiagnosticArray { header: n.header(""), status: vec![st] }).await;
                continue
            }
            _ = tokio::time::sleep(std::time::Duration::from_millis(5)) => {
                let g = shared.lock().unwrap().goals.pop_front();
                match g { Some(g) => g, None => continue }
            }
        };
        done += 1;
        let mut res = MotionResult { id: goal.id, ..Default::default() };
        let tip = if goal.tip.is_empty() { default_tip.clone() } else { goal.tip.clone() };
        let q0: Option<Vec<f64>> = chains.get(&tip).and_then(|c| joints.get(&c.joint_names));
        let outcome: Result<motion::Plan, String> = match (chains.get(&tip), q0) {
            (None, _) => Err(format!("unknown tip '{tip}' (right_gripper or right_hand_camera_optical)")),
            (_, None) => Err("no joint states yet".into()),
            (_, _) if !goal.header.frame_id.is_empty() && goal.header.frame_id != base => {
                Err(format!("goal frame '{}' is not '{base}'", goal.header.frame_id))
            }
            (Some(c), Some(q0)) => {
                let target = pose_to_iso(&goal.pose);
                let mut o = opts.clone();
                if goal.max_speed > 0.0 {
                    o.max_tip_speed = goal.max_speed.min(opts.max_tip_speed * 4.0);
                }
                let r = if goal.straight_line { plan_line(c, &q0, &target, &o) } else { plan_joint(c, &q0, &target, &o) };
                r.map_err(|e| e.to_string())
            }
        };
        match outcome {
            Err(msg) => {
                refused += 1;
                res.outcome = "unreachable".into();
                res.message = msg;
            }
            Ok(plan) if goal.check_only => {
                res.outcome = "reachable".into();
                res.waypoints = plan.joints.len() as u32;
                res.duration = plan.duration();
            }
            Ok(plan) => {
                let chain = &chains[&tip];
                let points = plan
                    .joints
                    .iter()
                    .zip(&plan.times)
                    .skip(1)
                    .map(|(q, t)| JointTrajectoryPoint { positions: q.clone(), time_from_start: Duration::from_sec(*t), ..Default::default() })
                    .collect();
                let msg = JointTrajectory { header: n.header(&base), joint_names: chain.joint_names.clone(), points };
                res.waypoints = plan.joints.len() as u32;
                res.duration = plan.duration();
                if traj_pub.async_publish(msg).await.is_err() {
                    res.outcome = "failed".into();
                    res.message = "could not publish the trajectory".into();
                } else {
                    let goal_q = plan.target().to_vec();
                    let t0 = now(&n.clock);
                    let deadline = t0 + plan.duration() + arrive_timeout;
                    loop {
                        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
                        let q = joints.get(&chain.joint_names);
                        let t = now(&n.clock);
                        if let Some(q) = q {
                            if t - t0 >= plan.duration() && q.iter().zip(&goal_q).all(|(a, b)| (a - b).abs() < arrive_tol) {
                                res.outcome = "reached".into();
                                res.position_error = (chain.fk(&q).translation.vector - pose_to_iso(&goal.pose).translation.vector).norm();
                                res.message = format!("{} waypoints in {:.2} s", plan.joints.len(), t - t0);
                                break;
                            }
                        }
                        if t > deadline {
                            failed += 1;
                            res.outcome = "failed".into();
                            res.message = format!("the arm did not arrive within {:.1} s of sim time", plan.duration() + arrive_timeout);
                            break;
                        }
                    }
                }
            }
        }
        if res.outcome != "reached" && res.outcome != "reachable" {
            n.log.warn(format!("motion goal {}: {} ({})", res.id, res.outcome, res.message));
        }
        res.header = n.header(&base);
        let _ = result_pub.async_publish(res).await;
    }
    n.log.info("motion: shutting down");
    Ok(())
}
