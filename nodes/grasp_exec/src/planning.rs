//! The grasp planner in the trial: the object's height from a known sideways camera move (motion parallax),
//! and the memory of grasps that failed, so that a retry on an object that did not move takes the next
//! distinct grasp.
use grasp_planner::{Plan, PlannerParams, P2};
use nalgebra::{Isometry3, Vector3};
use pincer_common::image::Pinhole;

/// The point nearest two rays (origin, direction) and the rays' distance there: the midpoint of their common
/// perpendicular. None when the rays are (nearly) parallel or meet behind an origin. Motion parallax with
/// the full camera poses: a rotation of the camera between the views (the arm is not perfect) is accounted
/// for, where a shift-only formula (Z = f T / d) would read a 0.1 degree turn as a large change of depth.
pub fn triangulate(o1: Vector3<f64>, d1: Vector3<f64>, o2: Vector3<f64>, d2: Vector3<f64>) -> Option<(Vector3<f64>, f64)> {
    let (d1, d2) = (d1.try_normalize(1e-12)?, d2.try_normalize(1e-12)?);
    let w = o1 - o2;
    let (b, d, e) = (d1.dot(&d2), d1.dot(&w), d2.dot(&w));
    let den = 1.0 - b * b;
    if den < 1e-9 { return None }
    let (t, s) = ((b * e - d) / den, (e - b * d) / den);
    if t <= 0.0 || s <= 0.0 { return None }
    let (p1, p2) = (o1 + d1 * t, o2 + d2 * s);
    Some(((p1 + p2) / 2.0, (p1 - p2).norm()))
}

/// The height above the board (`board_z`) of what the camera sees at pixel `a` from the optical frame's pose
/// `cam_a` and at pixel `b` from `cam_b` (intrinsics `k`), with the rays' miss distance. None as for
/// [`triangulate`].
pub fn parallax_height(k: &Pinhole, cam_a: &Isometry3<f64>, a: (f64, f64), cam_b: &Isometry3<f64>, b: (f64, f64), board_z: f64) -> Option<(f64, f64)> {
    let ray = |cam: &Isometry3<f64>, p: (f64, f64)| cam.rotation * Vector3::from(k.back_project(p.0, p.1, 1.0));
    triangulate(cam_a.translation.vector, ray(cam_a, a), cam_b.translation.vector, ray(cam_b, b)).map(|(p, miss)| (p.z - board_z, miss))
}

/// Grasps that failed on the object where it lay then (centre, closing angle), forgotten once it moves.
#[derive(Debug, Default, Clone)]
pub struct FailedGrasps {
    at: Option<P2>,
    failed: Vec<(P2, f64)>,
}

impl FailedGrasps {
    /// The failed grasps that still apply to an object whose centre of area is now `centroid`: all of them
    /// while it stayed within `moved` m of where they failed, none after it moved.
    pub fn for_object(&mut self, centroid: P2, moved: f64) -> &[(P2, f64)] {
        if let Some(a) = self.at {
            if (a[0] - centroid[0]).hypot(a[1] - centroid[1]) > moved { self.failed.clear(); self.at = None; }
        }
        &self.failed
    }

    pub fn record(&mut self, centroid: P2, center: P2, angle: f64) {
        self.at = Some(centroid);
        self.failed.push((center, angle));
    }

    pub fn len(&self) -> usize { self.failed.len() }
    pub fn is_empty(&self) -> bool { self.failed.is_empty() }
}

/// What a plan offers the next attempt.
#[derive(Debug, PartialEq)]
pub enum Choice<'a> {
    /// the best grasp distinct from every failed one, and its rank in the plan (0 = best)
    Grasp(&'a grasp_planner::Grasp, usize),
    /// no grasp fits at all
    NoGrasp,
    /// grasps fit, but every distinct one already failed here
    Exhausted,
}

pub fn choose<'a>(plan: &'a Plan, failed: &[(P2, f64)], p: &PlannerParams) -> Choice<'a> {
    if plan.grasps.is_empty() { return Choice::NoGrasp }
    match plan.next_distinct(failed, p) {
        Some((rank, g)) => Choice::Grasp(g, rank),
        None => Choice::Exhausted,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_planner::{plan, shapes, Gripper, Scene};

    #[test]
    fn parallax_gives_the_height_of_what_moved_even_when_the_camera_turned() {
        use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};
        let k = Pinhole { fx: 428.9, fy: 428.9, cx: 319.5, cy: 199.5, width: 640, height: 400 };
        // looking straight down from 0.35 m above a board at z = -0.2; a point 80 mm above the board
        let down = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[Vector3::y(), Vector3::x(), -Vector3::z()])));
        let cam_a = Isometry3::from_parts(Translation3::new(0.6, -0.3, 0.15), down);
        let turn = UnitQuaternion::from_euler_angles(0.002, -0.0015, 0.01); // the arm's small orientation error
        let cam_b = Isometry3::from_parts(Translation3::new(0.6, -0.26, 0.151), turn * down);
        let p = Vector3::new(0.61, -0.28, -0.12);
        let px = |cam: &Isometry3<f64>| { let c = cam.inverse() * nalgebra::Point3::from(p); k.project([c.x, c.y, c.z]).unwrap() };
        let (h, miss) = parallax_height(&k, &cam_a, px(&cam_a), &cam_b, px(&cam_b), -0.2).unwrap();
        assert!((h - 0.08).abs() < 1e-6 && miss < 1e-6, "{h} {miss}");
        // a 0.3 px error in one view moves it by a few mm at this 4 cm baseline
        let (b0, b1) = px(&cam_b);
        let (h2, _) = parallax_height(&k, &cam_a, px(&cam_a), &cam_b, (b0 + 0.3, b1), -0.2).unwrap();
        assert!((h2 - 0.08).abs() < 0.004, "{h2}");
        // no baseline: no answer
        assert_eq!(parallax_height(&k, &cam_a, px(&cam_a), &cam_a, px(&cam_a), -0.2), None);
    }

    #[test]
    fn a_retry_on_an_unmoved_object_takes_the_next_distinct_grasp_and_a_moved_one_starts_over() {
        let pp = PlannerParams::default();
        let pl = plan(&Scene { object: shapes::rect([0.0, 0.0], 0.15, 0.02, 0.0), ..Default::default() }, &Gripper::default(), &pp).unwrap();
        let mut failed = FailedGrasps::default();
        let Choice::Grasp(g1, 0) = choose(&pl, failed.for_object(pl.centroid, 0.005), &pp) else { panic!() };
        failed.record(pl.centroid, g1.center, g1.angle);
        let Choice::Grasp(g2, r2) = choose(&pl, failed.for_object(pl.centroid, 0.005), &pp) else { panic!() };
        assert!(r2 > 0);
        let d = (g2.center[0] - g1.center[0]).hypot(g2.center[1] - g1.center[1]);
        assert!(d >= 0.01 || grasp_planner::half_turn_error(g1.angle, g2.angle).to_degrees() >= 20.0);
        // every grasp failed: exhausted; then the object moves 2 cm: the best grasp again
        for g in &pl.grasps { failed.record(pl.centroid, g.center, g.angle); }
        assert_eq!(choose(&pl, failed.for_object(pl.centroid, 0.005), &pp), Choice::Exhausted);
        assert!(matches!(choose(&pl, failed.for_object([0.02, 0.0], 0.005), &pp), Choice::Grasp(_, 0)));
        assert!(failed.is_empty());
        let none = plan(&Scene { object: shapes::disc([0.0, 0.0], 0.05, 32), ..Default::default() }, &Gripper::default(), &pp).unwrap();
        assert_eq!(choose(&none, &[], &pp), Choice::NoGrasp);
    }
}
