//! Cartesian moves as joint trajectories: a straight line of the tip (position linear, orientation slerp)
//! solved waypoint by waypoint with the IK, each seeded by the one before, timed by a tip speed and a joint
//! speed limit with smooth (cubic) start and stop. A move that any waypoint cannot reach, or that needs a
//! joint jump (a branch flip of the IK), is refused with the reason and nothing to send.
use crate::ik::{Chain, IkError, IkOptions};
use nalgebra::Isometry3;
use thiserror::Error;

#[derive(Debug, Clone)]
pub struct PlanOptions {
    /// metres between waypoints along the line
    pub waypoint_spacing: f64,
    /// tip speed limit, m/s
    pub max_tip_speed: f64,
    /// joint speed limit, rad/s (every joint)
    pub max_joint_speed: f64,
    /// largest joint change allowed between neighbouring waypoints, rad (more means the IK changed branch)
    pub max_joint_step: f64,
    /// shortest move duration, s
    pub min_duration: f64,
    pub ik: IkOptions,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            waypoint_spacing: 0.01,
            max_tip_speed: 0.15,
            max_joint_speed: 1.0,
            max_joint_step: 0.25,
            min_duration: 0.3,
            ik: IkOptions { position_tol: 5e-4, orientation_tol: 3e-3, ..IkOptions::default() },
        }
    }
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlanError {
    #[error("target unreachable: {0}")]
    Unreachable(IkError),
    #[error("waypoint {index} of {count} unreachable: {err}")]
    WaypointUnreachable { index: usize, count: usize, err: IkError },
    #[error("the line needs joint {joint} to jump {jump:.2} rad between waypoints {index} and {next} (IK branch change)")]
    JointJump { joint: String, jump: f64, index: usize, next: usize },
    #[error("invalid option: {0}")]
    BadOption(String),
}

/// Joint positions and their times from the start.
#[derive(Debug, Clone)]
pub struct Plan {
    pub joints: Vec<Vec<f64>>,
    pub times: Vec<f64>,
    pub length: f64,
}

impl Plan {
    pub fn duration(&self) -> f64 {
        self.times.last().copied().unwrap_or(0.0)
    }
    pub fn target(&self) -> &[f64] {
        self.joints.last().unwrap()
    }
}

/// Poses of a straight line from `a` to `b`, `n` segments (both ends included).
pub fn line(a: &Isometry3<f64>, b: &Isometry3<f64>, n: usize) -> Vec<Isometry3<f64>> {
    (0..=n)
        .map(|k| {
            let s = k as f64 / n as f64;
            let t = a.translation.vector.lerp(&b.translation.vector, s);
            let r = a.rotation.slerp(&b.rotation, s);
            Isometry3::from_parts(t.into(), r)
        })
        .collect()
}

/// Smooth time of arc fraction `s` for a move of `duration`: the inverse of the cubic 3u^2 - 2u^3 (zero speed at
/// both ends), by bisection.
fn smooth_time(s: f64, duration: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..50 {
        let m = 0.5 * (lo + hi);
        if 3.0 * m * m - 2.0 * m * m * m < s {
            lo = m
        } else {
            hi = m
        }
    }
    0.5 * (lo + hi) * duration
}

fn check(o: &PlanOptions) -> Result<(), PlanError> {
    for (name, v) in [
        ("waypoint_spacing", o.waypoint_spacing),
        ("max_tip_speed", o.max_tip_speed),
        ("max_joint_speed", o.max_joint_speed),
        ("max_joint_step", o.max_joint_step),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(PlanError::BadOption(format!("{name} must be > 0, got {v}")));
        }
    }
    Ok(())
}

/// A straight-line move of the chain's tip from where `q0` puts it to `target`.
pub fn plan_line(chain: &Chain, q0: &[f64], target: &Isometry3<f64>, o: &PlanOptions) -> Result<Plan, PlanError> {
    check(o)?;
    // the goal itself first: an unreachable target is refused with the IK's own reason
    chain.solve(target, q0, &o.ik).map_err(PlanError::Unreachable)?;
    let start = chain.fk(q0);
    let length = (target.translation.vector - start.translation.vector).norm();
    let angle = start.rotation.angle_to(&target.rotation);
    // rotation counts as 0.1 m per rad of tip travel for the spacing
    let n = (((length + 0.1 * angle) / o.waypoint_spacing).ceil() as usize).max(1);
    let poses = line(&start, target, n);
    let mut joints = vec![q0.to_vec()];
    for (k, p) in poses.iter().enumerate().skip(1) {
        let prev = joints.last().unwrap();
        let sol = chain.solve(p, prev, &o.ik).map_err(|err| PlanError::WaypointUnreachable { index: k, count: n, err })?;
        if let Some((j, d)) = sol.joints.iter().zip(prev).map(|(a, b)| (a - b).abs()).enumerate().max_by(|a, b| a.1.total_cmp(&b.1)) {
            if d > o.max_joint_step {
                return Err(PlanError::JointJump { joint: chain.joint_names[j].clone(), jump: d, index: k - 1, next: k });
            }
        }
        joints.push(sol.joints);
    }
    Ok(timed(joints, length, o))
}

/// One joint-space move to the IK solution of `target` (for long moves where the tip path does not matter).
pub fn plan_joint(chain: &Chain, q0: &[f64], target: &Isometry3<f64>, o: &PlanOptions) -> Result<Plan, PlanError> {
    check(o)?;
    let sol = chain.solve(target, q0, &o.ik).map_err(PlanError::Unreachable)?;
    let length = (target.translation.vector - chain.fk(q0).translation.vector).norm();
    Ok(timed(vec![q0.to_vec(), sol.joints], length, o))
}

/// Times the waypoints: the duration is the longest of the tip at its speed limit and every joint at its limit
/// (both with the cubic profile's 1.5x peak speed), spread over the arc by the smooth profile.
fn timed(joints: Vec<Vec<f64>>, length: f64, o: &PlanOptions) -> Plan {
    let mut arc = vec![0.0];
    let mut joint_travel: f64 = 0.0;
    for w in joints.windows(2) {
        let d = w[0].iter().zip(&w[1]).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        joint_travel = joint_travel.max(d);
        arc.push(arc.last().unwrap() + d.max(1e-9));
    }
    let total_joint: f64 = joints.first().unwrap().iter().zip(joints.last().unwrap()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let duration = (1.5 * length / o.max_tip_speed).max(1.5 * total_joint.max(joint_travel) / o.max_joint_speed).max(o.min_duration);
    let total = *arc.last().unwrap();
    let times = arc.iter().map(|a| smooth_time(a / total, duration)).collect();
    Plan { joints, times, length }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::look_down;
    use nalgebra::Vector3;
    use pincer_common::kinematics::Robot;
    use std::path::Path;

    fn chain() -> Chain {
        let robot = Robot::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../urdf/baxter_right_arm.urdf")).unwrap();
        Chain::new(&robot, "base", "right_gripper").unwrap()
    }
    const START: [f64; 7] = [0.5404, -1.2782, 0.2351, 1.6175, -0.0711, 1.2397, 0.0035];

    #[test]
    fn straight_descent_stays_on_the_line_and_is_smooth() {
        let c = chain();
        let o = PlanOptions::default();
        let top = look_down(Vector3::new(0.6, -0.3, -0.1), 0.3);
        let q0 = c.solve(&top, &START, &o.ik).unwrap().joints;
        let bottom = look_down(Vector3::new(0.6, -0.3, -0.185), 0.3);
        let p = plan_line(&c, &q0, &bottom, &o).unwrap();
        assert!(p.joints.len() >= 9, "{} waypoints", p.joints.len());
        // every waypoint on the vertical line through the target, within the IK tolerance
        for q in &p.joints {
            let t = c.fk(q).translation.vector;
            assert!((t.x - 0.6).abs() < 1e-3 && (t.y + 0.3).abs() < 1e-3, "{t:?}");
        }
        assert!((c.fk(p.target()).translation.vector - bottom.translation.vector).norm() < 1e-3);
        // times increase, slow at both ends (the cubic profile)
        assert!(p.times.windows(2).all(|w| w[1] > w[0]));
        let n = p.times.len();
        let first = p.times[1] - p.times[0];
        let mid = p.times[n / 2 + 1] - p.times[n / 2];
        assert!(first > 1.5 * mid, "first {first} mid {mid}");
        // 85 mm at 0.15 m/s with the 1.5x profile factor
        assert!(p.duration() >= 1.5 * 0.085 / 0.15 - 1e-9, "{}", p.duration());
    }

    #[test]
    fn unreachable_target_is_refused_with_a_reason() {
        let c = chain();
        let o = PlanOptions::default();
        let far = look_down(Vector3::new(1.4, -0.3, -0.18), 0.0);
        match plan_line(&c, &START, &far, &o) {
            Err(PlanError::Unreachable(IkError::Unreachable { position_mm, .. })) => assert!(position_mm > 10.0),
            other => panic!("expected unreachable, got {other:?}"),
        }
        let bad = PlanOptions { max_tip_speed: 0.0, ..PlanOptions::default() };
        assert!(matches!(plan_line(&c, &START, &far, &bad), Err(PlanError::BadOption(_))));
    }

    #[test]
    fn joint_move_reaches_the_target() {
        let c = chain();
        let o = PlanOptions::default();
        let t = look_down(Vector3::new(0.5, -0.2, -0.1), 1.0);
        let p = plan_joint(&c, &START, &t, &o).unwrap();
        assert_eq!(p.joints.len(), 2);
        assert!((c.fk(p.target()).translation.vector - t.translation.vector).norm() < 1e-3);
        assert!(p.duration() >= o.min_duration);
    }
}
