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

/// The x where a closed polygon crosses the row y: the largest (`side` > 0) or the smallest (`side` < 0).
fn row_extreme(poly: &[(f64, f64)], y: f64, side: f64) -> Option<f64> {
    let n = poly.len();
    (0..n).filter_map(|i| {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        ((a.1 - y) * (b.1 - y) < 0.0).then(|| a.0 + (b.0 - a.0) * (y - a.1) / (b.1 - a.1))
    }).fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| if side * (x - m) > 0.0 { x } else { m })))
}

/// The object's far edge matched between two views of a sideways camera move: a point on it in each view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeMatch {
    /// the edge point in the first view and the same point in the second (pixels)
    pub a: (f64, f64),
    pub b: (f64, f64),
    /// the rows that agreed, and the spread (1.4826 MAD) of their shifts, px
    pub rows: usize,
    pub spread: f64,
}

/// Matches the far edge of an outline between two views taken with the camera moved along its image x.
///
/// A silhouette's centroid mixes the object's top with its visible sides, so it moves between views less
/// than the top does and reads the object as lower than it is. The edge of the silhouette on the side away
/// from the principal point (`side` > 0: the side of larger x, whose points lie right of `cx`) is the top's
/// own outline for an object with upright sides: nothing below the top projects further out. The shift of
/// that edge row by row (rows in the middle half of the outline's height, on the far side of `cx` in both
/// views) is the top's disparity; its median over the rows is robust to the rows where a side shows.
/// None when fewer than 3 rows qualify.
pub fn far_edge_match(first: &[(f64, f64)], second: &[(f64, f64)], side: f64, cx: f64) -> Option<EdgeMatch> {
    if first.len() < 3 || second.len() < 3 || side == 0.0 { return None }
    let span = |p: &[(f64, f64)]| p.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| (lo.min(q.1), hi.max(q.1)));
    let ((a0, a1), (b0, b1)) = (span(first), span(second));
    let (lo, hi) = (a0.max(b0), a1.min(b1));
    if !(hi > lo) { return None }
    let (lo, hi) = (lo + (hi - lo) / 4.0, hi - (hi - lo) / 4.0);
    let side = side.signum();
    let mut rows: Vec<(f64, f64, f64)> = vec![]; // (y, x in the first view, shift)
    let mut y = lo.floor() + 0.5;
    while y <= hi {
        if y >= lo {
            if let (Some(xa), Some(xb)) = (row_extreme(first, y, side), row_extreme(second, y, side)) {
                if side * (xa - cx) > 0.0 && side * (xb - cx) > 0.0 { rows.push((y, xa, xb - xa)); }
            }
        }
        y += 1.0;
    }
    if rows.len() < 3 { return None }
    let med = |v: &mut Vec<f64>| { v.sort_by(f64::total_cmp); let n = v.len(); if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 } };
    let d = med(&mut rows.iter().map(|r| r.2).collect());
    let spread = 1.4826 * med(&mut rows.iter().map(|r| (r.2 - d).abs()).collect());
    let (y, xa, _) = rows[rows.len() / 2];
    Some(EdgeMatch { a: (xa, y), b: (xa + d, y), rows: rows.len(), spread })
}

/// The height above the board of the object's top from a far-edge match between two camera poses, with a
/// one-sigma uncertainty: the height's change for the shift's standard error (its spread over the square
/// root of the rows, at least `floor_px`, the outline's quantisation). None as for [`triangulate`].
pub fn edge_height(k: &Pinhole, cam_a: &Isometry3<f64>, cam_b: &Isometry3<f64>, m: &EdgeMatch, board_z: f64, floor_px: f64) -> Option<(f64, f64)> {
    let (h, _) = parallax_height(k, cam_a, m.a, cam_b, m.b, board_z)?;
    let se = (m.spread / (m.rows as f64).sqrt()).max(floor_px);
    let dir = (m.b.0 - m.a.0).signum();
    let h_more = parallax_height(k, cam_a, m.a, cam_b, (m.b.0 + dir * se, m.b.1), board_z).map(|r| r.0);
    let h_less = parallax_height(k, cam_a, m.a, cam_b, (m.b.0 - dir * se, m.b.1), board_z).map(|r| r.0);
    let sigma = match (h_more, h_less) {
        (Some(p), Some(q)) => (p - q).abs() / 2.0,
        (Some(p), None) | (None, Some(p)) => (p - h).abs(),
        (None, None) => f64::INFINITY,
    };
    Some((h, sigma))
}

/// The gripper's heights in a grasp, m above the board for the TCP (the point between the fingertip pads).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripHeights {
    /// the grasp, the pre-grasp above it, and the lift's end, for a flat object
    pub grasp: f64,
    pub pregrasp: f64,
    pub lift: f64,
    /// how far each finger reaches above the TCP (to the palm) and below it (to the fingertips)
    pub finger_above_tcp: f64,
    pub tip_below_tcp: f64,
    /// the room kept between the palm or the fingertips and the object's top
    pub clearance: f64,
}

impl GripHeights {
    /// The heights for an object `height` m tall (None: not measured, the flat object's): the grasp low on
    /// the object, raised only as far as the palm needs to clear the top; the pre-grasp with the fingertips
    /// above the top; the lift the same distance above the grasp as for a flat object.
    pub fn for_object(&self, height: Option<f64>) -> (f64, f64, f64) {
        let h = height.filter(|h| h.is_finite()).unwrap_or(0.0).max(0.0);
        let grasp = self.grasp.max(h - self.finger_above_tcp + self.clearance);
        let pregrasp = self.pregrasp.max(h + self.tip_below_tcp + self.clearance).max(grasp);
        (grasp, pregrasp, grasp + (self.lift - self.grasp))
    }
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

    /// The outline a camera at `cam` sees of an upright box (`size` x, y, height `h`) standing on the board at
    /// `board_z`: the convex hull of its corners' images, each vertex rounded to the pixel and jittered by up
    /// to `noise` px (a seeded sequence).
    fn box_outline(k: &Pinhole, cam: &Isometry3<f64>, at: (f64, f64), size: (f64, f64), h: f64, board_z: f64, noise: f64, seed: &mut u64) -> Vec<(f64, f64)> {
        let mut pts = vec![];
        for (dx, dy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            for z in [board_z, board_z + h] {
                let c = cam.inverse() * nalgebra::Point3::new(at.0 + dx * size.0 / 2.0, at.1 + dy * size.1 / 2.0, z);
                pts.push(k.project([c.x, c.y, c.z]).unwrap());
            }
        }
        pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0);
        let mut hull: Vec<(f64, f64)> = vec![];
        for pass in 0..2 {
            let start = hull.len();
            let it: Vec<(f64, f64)> = if pass == 0 { pts.clone() } else { pts.iter().rev().cloned().collect() };
            for p in it {
                while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 { hull.pop(); }
                hull.push(p);
            }
            hull.pop();
        }
        let mut jitter = || { *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); ((*seed >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 2.0 * noise };
        hull.iter().map(|p| (p.0.round() + jitter(), p.1.round() + jitter())).collect()
    }

    #[test]
    fn the_far_edge_gives_the_height_of_the_top_where_the_centroid_reads_low() {
        use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};
        let k = Pinhole { fx: 428.9, fy: 428.9, cx: 319.5, cy: 199.5, width: 640, height: 400 };
        let down = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[Vector3::y(), Vector3::x(), -Vector3::z()])));
        let board_z = -0.2;
        let cam_a = Isometry3::from_parts(Translation3::new(0.6, -0.3, board_z + 0.35), down);
        let mut seed = 7u64;
        let mut worst: f64 = 0.0;
        for (h, at, size) in [(0.001, (0.62, -0.26), (0.07, 0.026)), (0.02, (0.58, -0.34), (0.04, 0.03)), (0.08, (0.63, -0.25), (0.038, 0.038)),
                              (0.12, (0.57, -0.33), (0.044, 0.03)), (0.15, (0.61, -0.27), (0.03, 0.03))] {
            let ua = box_outline(&k, &cam_a, at, size, h, board_z, 0.0, &mut seed);
            let cu = ua.iter().map(|p| p.0).sum::<f64>() / ua.len() as f64;
            // move outward: the object's image moves further from the principal point (camera x is world y)
            let side = (cu - k.cx).signum();
            let cam_b = Isometry3::from_parts(Translation3::new(0.6, -0.3 - side * 0.06, board_z + 0.35), down);
            let a = box_outline(&k, &cam_a, at, size, h, board_z, 0.5, &mut seed);
            let b = box_outline(&k, &cam_b, at, size, h, board_z, 0.5, &mut seed);
            let m = far_edge_match(&a, &b, side, k.cx).unwrap();
            let (est, sigma) = edge_height(&k, &cam_a, &cam_b, &m, board_z, 0.3).unwrap();
            worst = worst.max((est - h).abs());
            assert!((est - h).abs() < 0.005, "height {h}: {est} +- {sigma} ({m:?})");
            assert!(sigma > 0.0 && sigma < 0.01, "{sigma}");
            // the centroid of the same outlines reads a tall object far too low
            if h >= 0.08 {
                let c = |p: &[(f64, f64)]| (p.iter().map(|q| q.0).sum::<f64>() / p.len() as f64, p.iter().map(|q| q.1).sum::<f64>() / p.len() as f64);
                let (hc, _) = parallax_height(&k, &cam_a, c(&a), &cam_b, c(&b), board_z).unwrap();
                assert!(hc < h - 0.01, "centroid {hc} for {h}");
            }
        }
        assert!(worst > 0.0);
        // no overlap of rows on the far side: no answer
        assert_eq!(far_edge_match(&[(1.0, 1.0), (2.0, 1.0), (2.0, 2.0)], &[(1.0, 50.0), (2.0, 50.0), (2.0, 52.0)], 1.0, 0.0), None);
    }

    #[test]
    fn a_tall_object_is_gripped_below_its_top_with_the_palm_clear_and_approached_from_above_it() {
        let g = GripHeights { grasp: 0.011, pregrasp: 0.10, lift: 0.10, finger_above_tcp: 0.08, tip_below_tcp: 0.01, clearance: 0.015 };
        assert_eq!(g.for_object(None), (0.011, 0.10, 0.10));
        assert_eq!(g.for_object(Some(0.03)), (0.011, 0.10, 0.10));
        let (grasp, pre, lift) = g.for_object(Some(0.15));
        assert!((grasp - 0.085).abs() < 1e-9 && grasp < 0.15, "{grasp}");
        assert!(grasp + g.finger_above_tcp >= 0.15 + g.clearance - 1e-9, "the palm clears the top");
        assert!(pre - g.tip_below_tcp >= 0.15 + g.clearance - 1e-9, "the fingertips pass over the top");
        assert!((lift - grasp - 0.089).abs() < 1e-9);
        assert_eq!(g.for_object(Some(f64::NAN)), g.for_object(None));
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
