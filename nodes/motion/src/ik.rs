//! Inverse kinematics by damped least squares (Levenberg-Marquardt style) on the chain from a base
//! link to a tip link of a [`Robot`]. Joint limits are enforced by clamping every step; a target is
//! reported unreachable (with the residual) when no restart gets within tolerance.
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3, Vector6};
use pincer_common::kinematics::{JointKind, Robot};
use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum IkError {
    #[error("unknown link '{0}'")]
    UnknownLink(String),
    #[error("'{tip}' is not below '{base}' in the URDF tree")]
    NotAChain { base: String, tip: String },
    #[error("seed has {got} joints, the chain has {want}")]
    SeedLength { got: usize, want: usize },
    #[error("target is not finite")]
    NotFinite,
    #[error("unreachable: best solution is {position_mm:.1} mm and {orientation_deg:.2} deg from the target ({reason})")]
    Unreachable { position_mm: f64, orientation_deg: f64, reason: String },
}

#[derive(Debug, Clone)]
pub struct IkOptions {
    /// position tolerance, metres
    pub position_tol: f64,
    /// orientation tolerance, radians
    pub orientation_tol: f64,
    pub max_iterations: usize,
    /// restarts from perturbed seeds when the first run does not converge
    pub restarts: usize,
    /// damping factor lambda of the least-squares step
    pub damping: f64,
    /// weight of the orientation error relative to position (metres per radian)
    pub orientation_weight: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions { position_tol: 1e-4, orientation_tol: 1e-3, max_iterations: 300, restarts: 8, damping: 0.02, orientation_weight: 0.2 }
    }
}

#[derive(Debug, Clone)]
pub struct IkSolution {
    pub joints: Vec<f64>,
    pub position_error: f64,
    pub orientation_error: f64,
    pub iterations: usize,
}

#[derive(Debug, Clone)]
struct Element {
    /// fixed transform from the previous element's frame (the joint origin)
    origin: Isometry3<f64>,
    /// Some(index into q, axis, prismatic) for a movable joint
    motion: Option<(usize, Unit<Vector3<f64>>, bool)>,
}

/// The serial chain from `base` to `tip`.
#[derive(Debug, Clone)]
pub struct Chain {
    elements: Vec<Element>,
    pub joint_names: Vec<String>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub base: String,
    pub tip: String,
}

impl Chain {
    pub fn new(robot: &Robot, base: &str, tip: &str) -> Result<Chain, IkError> {
        for l in [base, tip] {
            if !robot.has_link(l) {
                return Err(IkError::UnknownLink(l.to_string()));
            }
        }
        let mut path = vec![];
        let mut cur = tip.to_string();
        while cur != base {
            let j = robot.joints.iter().find(|j| j.child == cur).ok_or_else(|| IkError::NotAChain { base: base.into(), tip: tip.into() })?;
            path.push(j);
            cur = j.parent.clone();
        }
        path.reverse();
        let mut elements = vec![];
        let (mut names, mut lower, mut upper) = (vec![], vec![], vec![]);
        for j in path {
            let movable = j.kind != JointKind::Fixed && j.mimic.is_none();
            let motion = movable.then(|| {
                names.push(j.name.clone());
                let (lo, hi) = if j.kind == JointKind::Continuous { (-1e9, 1e9) } else { (j.lower, j.upper) };
                lower.push(lo);
                upper.push(hi);
                (names.len() - 1, j.axis, j.kind == JointKind::Prismatic)
            });
            elements.push(Element { origin: j.origin, motion });
        }
        Ok(Chain { elements, joint_names: names, lower, upper, base: base.into(), tip: tip.into() })
    }

    pub fn dof(&self) -> usize {
        self.joint_names.len()
    }

    /// Tip pose in the base frame, and each movable joint's (origin, axis) in the base frame.
    fn fk_full(&self, q: &[f64]) -> (Isometry3<f64>, Vec<(Vector3<f64>, Vector3<f64>, bool)>) {
        let mut t = Isometry3::identity();
        let mut axes = Vec::with_capacity(self.dof());
        for e in &self.elements {
            t *= e.origin;
            if let Some((i, axis, prismatic)) = e.motion {
                axes.push((t.translation.vector, t.rotation * axis.into_inner(), prismatic));
                let m = if prismatic {
                    Isometry3::from_parts(Translation3::from(axis.into_inner() * q[i]), UnitQuaternion::identity())
                } else {
                    Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&axis, q[i]))
                };
                t *= m;
            }
        }
        (t, axes)
    }

    /// Tip pose in the base frame.
    pub fn fk(&self, q: &[f64]) -> Isometry3<f64> {
        self.fk_full(q).0
    }

    fn clamp(&self, q: &mut [f64]) {
        for (i, v) in q.iter_mut().enumerate() {
            *v = v.clamp(self.lower[i], self.upper[i]);
        }
    }

    fn error(&self, cur: &Isometry3<f64>, target: &Isometry3<f64>) -> Vector6<f64> {
        let dp = target.translation.vector - cur.translation.vector;
        let dr = (target.rotation * cur.rotation.inverse()).scaled_axis();
        Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
    }

    fn run(&self, target: &Isometry3<f64>, seed: &[f64], o: &IkOptions) -> (Vec<f64>, f64, f64, usize) {
        let n = self.dof();
        let mut q = seed.to_vec();
        self.clamp(&mut q);
        let w = o.orientation_weight;
        let mut it = 0;
        loop {
            let (tip, axes) = self.fk_full(&q);
            let e = self.error(&tip, target);
            let (pe, oe) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
            if (pe <= o.position_tol && oe <= o.orientation_tol) || it >= o.max_iterations {
                return (q, pe, oe, it);
            }
            let mut j = DMatrix::<f64>::zeros(6, n);
            for (k, (p, a, prismatic)) in axes.iter().enumerate() {
                let (lin, ang) = if *prismatic { (*a, Vector3::zeros()) } else { (a.cross(&(tip.translation.vector - p)), *a) };
                for r in 0..3 {
                    j[(r, k)] = lin[r];
                    j[(r + 3, k)] = ang[r] * w;
                }
            }
            let ew = DVector::from_iterator(6, (0..6).map(|r| if r < 3 { e[r] } else { e[r] * w }));
            // dq = J^T (J J^T + lambda^2 I)^-1 e
            let jjt = &j * j.transpose() + DMatrix::<f64>::identity(6, 6) * (o.damping * o.damping);
            let Some(inv) = jjt.try_inverse() else { return (q, pe, oe, it) };
            let dq = j.transpose() * inv * ew;
            // limit the step so the linearisation holds
            let scale = (0.3 / dq.amax().max(1e-12)).min(1.0);
            for k in 0..n {
                q[k] += dq[k] * scale;
            }
            self.clamp(&mut q);
            it += 1;
        }
    }

    /// Joint positions that put the tip at `target` (base frame), starting from `seed`; deterministic.
    pub fn solve(&self, target: &Isometry3<f64>, seed: &[f64], o: &IkOptions) -> Result<IkSolution, IkError> {
        if seed.len() != self.dof() {
            return Err(IkError::SeedLength { got: seed.len(), want: self.dof() });
        }
        let t = target.translation.vector;
        if !(t.iter().all(|v| v.is_finite()) && target.rotation.coords.iter().all(|v| v.is_finite())) {
            return Err(IkError::NotFinite);
        }
        let mut best: Option<(Vec<f64>, f64, f64, usize)> = None;
        let mut total = 0;
        for r in 0..=o.restarts {
            // deterministic restarts: the seed pushed toward a Halton-like spread inside the limits
            let start: Vec<f64> = if r == 0 {
                seed.to_vec()
            } else {
                seed.iter()
                    .enumerate()
                    .map(|(i, &s)| {
                        let f = ((r * (2 * i + 3)) as f64 * 0.618_033_988_75).fract();
                        let (lo, hi) = (self.lower[i].max(-3.2), self.upper[i].min(3.2));
                        0.5 * s + 0.5 * (lo + f * (hi - lo))
                    })
                    .collect()
            };
            let sol = self.run(target, &start, o);
            total += sol.3;
            let score = sol.1 + sol.2 * o.orientation_weight;
            if best.as_ref().is_none_or(|b| score < b.1 + b.2 * o.orientation_weight) {
                best = Some(sol);
            }
            let b = best.as_ref().unwrap();
            if b.1 <= o.position_tol && b.2 <= o.orientation_tol {
                return Ok(IkSolution { joints: b.0.clone(), position_error: b.1, orientation_error: b.2, iterations: total });
            }
        }
        let (q, pe, oe, _) = best.unwrap();
        let at_limit = q
            .iter()
            .enumerate()
            .filter(|(i, v)| (**v - self.lower[*i]).abs() < 1e-6 || (**v - self.upper[*i]).abs() < 1e-6)
            .map(|(i, _)| self.joint_names[i].clone())
            .collect::<Vec<_>>();
        let reason =
            if at_limit.is_empty() { "no solution within tolerance".to_string() } else { format!("joint limits reached: {}", at_limit.join(", ")) };
        Err(IkError::Unreachable { position_mm: pe * 1e3, orientation_deg: oe.to_degrees(), reason })
    }
}

/// A camera optical frame at `position` looking straight down (optical z = -Z of the base), its
/// x axis (image right) at angle `yaw` from the base x axis. Pincer's start pose has yaw = +90 deg
/// (image right toward base +y, image top toward the robot).
pub fn look_down(position: Vector3<f64>, yaw: f64) -> Isometry3<f64> {
    let z = Vector3::new(0.0, 0.0, -1.0);
    let x = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let y = z.cross(&x);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(Translation3::from(position), UnitQuaternion::from_rotation_matrix(&r))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::path::Path;

    fn chain(tip: &str) -> Chain {
        let r = Robot::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../urdf/baxter_right_arm.urdf")).unwrap();
        Chain::new(&r, "base", tip).unwrap()
    }

    const START: [f64; 7] = [0.5404, -1.2782, 0.2351, 1.6175, -0.0711, 1.2397, 0.0035];

    #[test]
    fn chain_is_the_seven_arm_joints_and_fk_matches_robot() {
        let r = Robot::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../urdf/baxter_right_arm.urdf")).unwrap();
        let c = Chain::new(&r, "base", "right_hand_camera_optical").unwrap();
        assert_eq!(c.joint_names, ["right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2"]);
        let q: std::collections::HashMap<String, f64> = c.joint_names.iter().cloned().zip(START).collect();
        let a = r.link_pose("right_hand_camera_optical", &q).unwrap();
        let b = c.fk(&START);
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-12 && a.rotation.angle_to(&b.rotation) < 1e-12);
        assert!(matches!(Chain::new(&r, "base", "nope"), Err(IkError::UnknownLink(_))));
        assert!(matches!(Chain::new(&r, "right_hand", "base"), Err(IkError::NotAChain { .. })));
    }

    /// Poses reached by random joint configurations are solved again from the start pose, within
    /// tolerance and inside the joint limits.
    #[test]
    fn solves_reachable_poses_within_limits() {
        let c = chain("right_gripper");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let o = IkOptions::default();
        for _ in 0..30 {
            let q: Vec<f64> = START.iter().enumerate().map(|(i, s)| (s + rng.gen_range(-0.5..0.5)).clamp(c.lower[i], c.upper[i])).collect();
            let target = c.fk(&q);
            let s = c.solve(&target, &START, &o).unwrap();
            let got = c.fk(&s.joints);
            assert!((got.translation.vector - target.translation.vector).norm() <= 1e-4 + 1e-9);
            assert!(got.rotation.angle_to(&target.rotation) <= 1e-3 + 1e-9);
            for (i, v) in s.joints.iter().enumerate() {
                assert!(*v >= c.lower[i] && *v <= c.upper[i]);
            }
        }
    }

    #[test]
    fn look_down_viewpoints_over_the_board_are_reachable() {
        let c = chain("right_hand_camera_optical");
        let o = IkOptions::default();
        for (x, y) in [(0.41, -0.47), (0.58, -0.30), (0.75, -0.13), (0.41, -0.13), (0.75, -0.47)] {
            for h in [0.20, 0.35] {
                let t = look_down(Vector3::new(x, y, -0.19 + h), std::f64::consts::FRAC_PI_2);
                let s = c.solve(&t, &START, &o).unwrap_or_else(|e| panic!("({x},{y},{h}): {e}"));
                let z = c.fk(&s.joints).rotation * Vector3::z();
                assert!((z - Vector3::new(0.0, 0.0, -1.0)).norm() < 2e-3);
            }
        }
    }

    #[test]
    fn unreachable_and_bad_input_are_errors_with_reasons() {
        let c = chain("right_gripper");
        let far = look_down(Vector3::new(3.0, 0.0, 0.0), 0.0);
        match c.solve(&far, &START, &IkOptions::default()) {
            Err(IkError::Unreachable { position_mm, .. }) => assert!(position_mm > 1000.0),
            other => panic!("expected unreachable, got {other:?}"),
        }
        assert!(matches!(c.solve(&far, &START[..3], &IkOptions::default()), Err(IkError::SeedLength { .. })));
        let nan = look_down(Vector3::new(f64::NAN, 0.0, 0.0), 0.0);
        assert!(matches!(c.solve(&nan, &START, &IkOptions::default()), Err(IkError::NotFinite)));
    }
}
