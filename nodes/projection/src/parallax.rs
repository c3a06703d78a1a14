//! Motion parallax: the height of what the camera sees from two views with known poses (the camera moved
//! between them), by triangulating a matched image point. The object's far edge is the matched point: see
//! [`far_edge_match`].
use nalgebra::{Isometry3, Vector3};
use pincer_common::image::Pinhole;
use pincer_common::stats::median;

/// The point nearest two rays (origin, direction) and the rays' distance there: the midpoint of their common
/// perpendicular. None when the rays are (nearly) parallel or meet behind an origin. Motion parallax with
/// the full camera poses: a rotation of the camera between the views (the arm is not perfect) is accounted
/// for, where a shift-only formula (Z = f T / d) would read a 0.1 degree turn as a large change of depth.
pub fn triangulate(o1: Vector3<f64>, d1: Vector3<f64>, o2: Vector3<f64>, d2: Vector3<f64>) -> Option<(Vector3<f64>, f64)> {
    let (d1, d2) = (d1.try_normalize(1e-12)?, d2.try_normalize(1e-12)?);
    let w = o1 - o2;
    let (b, d, e) = (d1.dot(&d2), d1.dot(&w), d2.dot(&w));
    let den = 1.0 - b * b;
    if den < 1e-9 {
        return None;
    }
    let (t, s) = ((b * e - d) / den, (e - b * d) / den);
    if t <= 0.0 || s <= 0.0 {
        return None;
    }
    let (p1, p2) = (o1 + d1 * t, o2 + d2 * s);
    Some(((p1 + p2) / 2.0, (p1 - p2).norm()))
}

/// The height above the board (`board_z`) of what the camera sees at pixel `a` from the optical frame's pose
/// `cam_a` and at pixel `b` from `cam_b` (intrinsics `k`), with the rays' miss distance. None as for
/// [`triangulate`].
pub fn parallax_height(
    k: &Pinhole,
    cam_a: &Isometry3<f64>,
    a: (f64, f64),
    cam_b: &Isometry3<f64>,
    b: (f64, f64),
    board_z: f64,
) -> Option<(f64, f64)> {
    let ray = |cam: &Isometry3<f64>, p: (f64, f64)| cam.rotation * Vector3::from(k.back_project(p.0, p.1, 1.0));
    triangulate(cam_a.translation.vector, ray(cam_a, a), cam_b.translation.vector, ray(cam_b, b)).map(|(p, miss)| (p.z - board_z, miss))
}

/// A closed outline (pixels) with its arc length, for crossings of image rows and smoothed edge normals.
struct Outline<'a> {
    pts: &'a [(f64, f64)],
    /// cumulative arc length at each vertex (the last entry closes the loop)
    arc: Vec<f64>,
    /// +1 when the vertices run counter-clockwise in (x, y) axes, -1 otherwise
    orientation: f64,
}

impl<'a> Outline<'a> {
    fn new(pts: &'a [(f64, f64)]) -> Self {
        let n = pts.len();
        let mut arc = vec![0.0];
        let mut area2 = 0.0;
        for i in 0..n {
            let (a, b) = (pts[i], pts[(i + 1) % n]);
            arc.push(arc[i] + (b.0 - a.0).hypot(b.1 - a.1));
            area2 += a.0 * b.1 - b.0 * a.1;
        }
        Outline { pts, arc, orientation: if area2 >= 0.0 { 1.0 } else { -1.0 } }
    }

    /// The point at arc length `s` (wrapped).
    fn at(&self, s: f64) -> (f64, f64) {
        let total = *self.arc.last().unwrap_or(&0.0);
        let s = s.rem_euclid(total.max(1e-12));
        let i = self.arc.partition_point(|x| *x <= s).saturating_sub(1).min(self.pts.len() - 1);
        let (a, b) = (self.pts[i], self.pts[(i + 1) % self.pts.len()]);
        let len = self.arc[i + 1] - self.arc[i];
        let t = if len > 1e-12 { (s - self.arc[i]) / len } else { 0.0 };
        (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t)
    }

    /// The crossings of the row y: (x, outward unit normal from the chord `smooth` px either side along the
    /// outline: a pixel staircase's steps do not count as edges of their own).
    fn crossings(&self, y: f64, smooth: f64) -> Vec<(f64, (f64, f64))> {
        let n = self.pts.len();
        (0..n)
            .filter_map(|i| {
                let (a, b) = (self.pts[i], self.pts[(i + 1) % n]);
                if (a.1 - y) * (b.1 - y) >= 0.0 {
                    return None;
                }
                let t = (y - a.1) / (b.1 - a.1);
                let s = self.arc[i] + t * (self.arc[i + 1] - self.arc[i]);
                let (p, q) = (self.at(s - smooth), self.at(s + smooth));
                let (dx, dy) = (q.0 - p.0, q.1 - p.1);
                let len = dx.hypot(dy).max(1e-12);
                Some((a.0 + (b.0 - a.0) * t, (self.orientation * dy / len, -self.orientation * dx / len)))
            })
            .collect()
    }
}

/// The object's top matched between two views of a sideways camera move: a point of its outline in each view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeMatch {
    /// the edge point in the first view and the same point in the second (pixels)
    pub a: (f64, f64),
    pub b: (f64, f64),
    /// the row crossings that agreed, and the spread (1.4826 MAD) of their shifts, px
    pub rows: usize,
    pub spread: f64,
}

/// Matches the top of an object's outline between two views taken with the camera moved along its image x.
///
/// A silhouette's centroid mixes the object's top with the side walls the camera sees, so it moves between
/// views less than the top does and reads the object as lower than it is. For an object with upright sides,
/// the top's image is the base's pushed away from the principal point `c` (radially), so where the outline
/// faces away from `c` (its outward normal within about 70 degrees of the direction from `c`) it is the top's
/// own edge; where it faces `c` it is the base or a wall. Every image row crossing the outline in both views
/// at such an edge, steep enough to fix its x (the normal within 60 degrees of the row), at the same end of
/// the row (leftmost or rightmost crossing), gives a shift; the median over them is the top's disparity.
/// None when fewer than 3 crossings qualify.
pub fn far_edge_match(first: &[(f64, f64)], second: &[(f64, f64)], c: (f64, f64)) -> Option<EdgeMatch> {
    if first.len() < 3 || second.len() < 3 {
        return None;
    }
    let (oa, ob) = (Outline::new(first), Outline::new(second));
    let span = |p: &[(f64, f64)]| p.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| (lo.min(q.1), hi.max(q.1)));
    let ((a0, a1), (b0, b1)) = (span(first), span(second));
    let (lo, hi) = (a0.max(b0), a1.min(b1));
    if !(hi > lo) {
        return None;
    }
    // the top's edge: facing away from the principal point, and steep in the row
    let top_edge = |x: f64, y: f64, n: (f64, f64)| {
        let (rx, ry) = (x - c.0, y - c.1);
        let r = rx.hypot(ry);
        n.0.abs() >= 0.5 && (r < 1.0 || (n.0 * rx + n.1 * ry) / r > 0.35)
    };
    let ends = |o: &Outline, y: f64| -> Option<[(f64, (f64, f64)); 2]> {
        let cr = o.crossings(y, 3.0);
        let l = cr.iter().min_by(|p, q| p.0.total_cmp(&q.0))?;
        let r = cr.iter().max_by(|p, q| p.0.total_cmp(&q.0))?;
        Some([*l, *r])
    };
    let mut rows: Vec<(f64, f64, f64)> = vec![]; // (y, x in the first view, shift)
    let mut y = lo.floor() + 0.5;
    while y <= hi {
        if let (Some(ea), Some(eb)) = (ends(&oa, y), ends(&ob, y)) {
            for k in 0..2 {
                let ((xa, na), (xb, nb)) = (ea[k], eb[k]);
                if top_edge(xa, y, na) && top_edge(xb, y, nb) {
                    rows.push((y, xa, xb - xa));
                }
            }
        }
        y += 1.0;
    }
    if rows.len() < 3 {
        return None;
    }
    let d = median(&rows.iter().map(|r| r.2).collect::<Vec<_>>());
    let spread = 1.4826 * median(&rows.iter().map(|r| (r.2 - d).abs()).collect::<Vec<_>>());
    // the reference point: the crossing whose shift is nearest the median
    let (y, xa, _) = *rows.iter().min_by(|p, q| (p.2 - d).abs().total_cmp(&(q.2 - d).abs()))?;
    Some(EdgeMatch { a: (xa, y), b: (xa + d, y), rows: rows.len(), spread })
}

/// The image axis a sideways camera move runs along: the camera's own x (image u) or y (image v).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    U,
    V,
}

impl Axis {
    /// The axis to move along for an outline whose minimum-area rectangle has sides `long` and `short` (px),
    /// the long one at `angle` (rad) to the image's u axis: along u (the image's wider side, where the object
    /// is least likely to leave the view), unless the outline is at least twice as long as it is wide and lies
    /// along u; then along v, across its long edges, which carry most of the outline (an outline's shift is
    /// read where its edges cross the move's direction).
    pub fn across(angle: f64, long: f64, short: f64) -> Axis {
        if long >= 2.0 * short && angle.cos().abs() >= angle.sin().abs() {
            Axis::V
        } else {
            Axis::U
        }
    }
}

/// The ways to shift an object's image in the parallax move along one image axis, in the order to try them:
/// -1.0 or +1.0 (towards lower or higher coordinates). The top's edge is read where the outline faces away from
/// the principal point `c` ([`far_edge_match`]): the outline's end away from `c` in both views. First towards
/// `c` (the approach that follows then starts over the object). A shift of up to `max_shift` px can carry that
/// end across `c`, where it faces `c` in the second view and nothing matches: then also away from `c`, when
/// the outline (extent `lo`..`hi`, centroid `centre` along the axis) stays `margin` px inside the image
/// (0..`size`).
pub fn parallax_directions(centre: f64, lo: f64, hi: f64, c: f64, size: f64, max_shift: f64, margin: f64) -> Vec<f64> {
    let towards = if centre >= c { -1.0 } else { 1.0 };
    let far = if centre >= c { hi } else { lo };
    let stays_on_its_side = (far + towards * max_shift - c) * (far - c) > 0.0;
    let away_in_view = lo - towards * max_shift >= margin && hi - towards * max_shift <= size - margin;
    if stays_on_its_side || !away_in_view {
        vec![towards]
    } else {
        vec![towards, -towards]
    }
}

/// [`far_edge_match`] for a move along `axis`: along v, the outlines are read with u and v swapped (columns for
/// rows), and the match is returned in image coordinates.
pub fn far_edge_match_along(first: &[(f64, f64)], second: &[(f64, f64)], c: (f64, f64), axis: Axis) -> Option<EdgeMatch> {
    match axis {
        Axis::U => far_edge_match(first, second, c),
        Axis::V => {
            let t = |p: &[(f64, f64)]| p.iter().map(|q| (q.1, q.0)).collect::<Vec<_>>();
            let m = far_edge_match(&t(first), &t(second), (c.1, c.0))?;
            Some(EdgeMatch { a: (m.a.1, m.a.0), b: (m.b.1, m.b.0), ..m })
        }
    }
}

/// A pixel outline's quantisation: the floor of a shift's standard error in [`edge_height`].
pub const OUTLINE_QUANTISATION_PX: f64 = 0.3;

/// The object's height above the board from its outlines in two views (camera poses `cam_a`, `cam_b`, moved
/// along `axis`): the top edges matched ([`far_edge_match_along`]) and triangulated ([`edge_height`]), the
/// estimate kept only within [-1 cm, `max_height`]. Returns the match (for logs) and (height, sigma).
pub fn outline_height(
    k: &Pinhole,
    cam_a: &Isometry3<f64>,
    first: &[(f64, f64)],
    cam_b: &Isometry3<f64>,
    second: &[(f64, f64)],
    axis: Axis,
    board_z: f64,
    max_height: f64,
) -> (Option<EdgeMatch>, Option<(f64, f64)>) {
    let m = far_edge_match_along(first, second, (k.cx, k.cy), axis);
    let est = m.as_ref().and_then(|m| edge_height(k, cam_a, cam_b, m, board_z, OUTLINE_QUANTISATION_PX));
    (m, est.filter(|(h, _)| *h >= -0.01 && *h <= max_height))
}

/// The height above the board of the object's top from a far-edge match between two camera poses, with a
/// one-sigma uncertainty: the height's change for the shift's standard error (its spread over the square
/// root of the rows, at least `floor_px`, the outline's quantisation). None as for [`triangulate`].
pub fn edge_height(k: &Pinhole, cam_a: &Isometry3<f64>, cam_b: &Isometry3<f64>, m: &EdgeMatch, board_z: f64, floor_px: f64) -> Option<(f64, f64)> {
    let (h, _) = parallax_height(k, cam_a, m.a, cam_b, m.b, board_z)?;
    let se = (m.spread / (m.rows as f64).sqrt()).max(floor_px);
    let (dx, dy) = (m.b.0 - m.a.0, m.b.1 - m.a.1);
    let len = dx.hypot(dy).max(1e-12);
    let (ux, uy) = (dx / len * se, dy / len * se);
    let h_more = parallax_height(k, cam_a, m.a, cam_b, (m.b.0 + ux, m.b.1 + uy), board_z).map(|r| r.0);
    let h_less = parallax_height(k, cam_a, m.a, cam_b, (m.b.0 - ux, m.b.1 - uy), board_z).map(|r| r.0);
    let sigma = match (h_more, h_less) {
        (Some(p), Some(q)) => (p - q).abs() / 2.0,
        (Some(p), None) | (None, Some(p)) => (p - h).abs(),
        (None, None) => f64::INFINITY,
    };
    Some((h, sigma))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_parallax_move_that_may_carry_the_far_edge_across_the_principal_point_has_a_second_way() {
        // 640 px wide, principal point 320, a shift of up to 70 px
        let dirs = |centre, lo, hi| parallax_directions(centre, lo, hi, 320.0, 640.0, 70.0, 10.0);
        assert_eq!(dirs(150.0, 130.0, 170.0), vec![1.0], "far left: towards the centre, the left end stays left of it");
        assert_eq!(dirs(500.0, 480.0, 520.0), vec![-1.0], "far right: towards the centre");
        // 38 px left of the centre, 28 px wide (the 152 mm post seen from 0.55 m): a 70 px shift towards the
        // centre can put its left end at 338, right of 320; away keeps it at 198
        assert_eq!(dirs(282.0, 268.0, 296.0), vec![1.0, -1.0], "near the centre: towards, then away");
        assert_eq!(dirs(350.0, 336.0, 364.0), vec![-1.0, 1.0], "near the centre on the right: towards, then away");
        // an outline too wide to move away without leaving the view has no second way
        assert_eq!(dirs(300.0, 40.0, 560.0), vec![1.0]);
    }

    /// The simulated hand camera (640x400, 50 degree vertical field) and the rotation of an optical frame
    /// looking straight down, its x along world y.
    fn camera_looking_down() -> (Pinhole, nalgebra::UnitQuaternion<f64>) {
        use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
        let k = Pinhole { fx: 428.9, fy: 428.9, cx: 319.5, cy: 199.5, width: 640, height: 400 };
        let down = Matrix3::from_columns(&[Vector3::y(), Vector3::x(), -Vector3::z()]);
        (k, UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(down)))
    }

    #[test]
    fn parallax_gives_the_height_of_what_moved_even_when_the_camera_turned() {
        use nalgebra::{Translation3, UnitQuaternion};
        // looking straight down from 0.35 m above a board at z = -0.2; a point 80 mm above the board
        let (k, down) = camera_looking_down();
        let cam_a = Isometry3::from_parts(Translation3::new(0.6, -0.3, 0.15), down);
        let turn = UnitQuaternion::from_euler_angles(0.002, -0.0015, 0.01); // the arm's small orientation error
        let cam_b = Isometry3::from_parts(Translation3::new(0.6, -0.26, 0.151), turn * down);
        let p = Vector3::new(0.61, -0.28, -0.12);
        let px = |cam: &Isometry3<f64>| {
            let c = cam.inverse() * nalgebra::Point3::from(p);
            k.project([c.x, c.y, c.z]).unwrap()
        };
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
    /// `board_z`: the convex hull of its corners' images as a pixel contour (each edge sampled at 1 px,
    /// rounded to the pixel, jittered by up to `noise` px: a seeded sequence).
    fn box_outline(
        k: &Pinhole,
        cam: &Isometry3<f64>,
        at: (f64, f64),
        size: (f64, f64),
        yaw: f64,
        h: f64,
        board_z: f64,
        noise: f64,
        seed: &mut u64,
    ) -> Vec<(f64, f64)> {
        let mut pts = vec![];
        for (dx, dy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            for z in [board_z, board_z + h] {
                let (ox, oy) = (dx * size.0 / 2.0, dy * size.1 / 2.0);
                let (ox, oy) = (ox * yaw.cos() - oy * yaw.sin(), ox * yaw.sin() + oy * yaw.cos());
                let c = cam.inverse() * nalgebra::Point3::new(at.0 + ox, at.1 + oy, z);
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
                while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                    hull.pop();
                }
                hull.push(p);
            }
            hull.pop();
        }
        let mut jitter = || {
            *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((*seed >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 2.0 * noise
        };
        // as a pixel contour: every edge sampled at 1 px, each point on the pixel grid, jittered
        let mut out = vec![];
        for i in 0..hull.len() {
            let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
            let n = (b.0 - a.0).hypot(b.1 - a.1).ceil().max(1.0) as usize;
            for j in 0..n {
                let t = j as f64 / n as f64;
                out.push(((a.0 + (b.0 - a.0) * t).round() + jitter(), (a.1 + (b.1 - a.1) * t).round() + jitter()));
            }
        }
        out
    }

    #[test]
    fn a_long_thin_object_is_read_across_its_long_side() {
        use nalgebra::Translation3;
        let (k, down) = camera_looking_down();
        let board_z = -0.2;
        let mut seed = 3u64;
        // a 120 x 12 mm bar, 15 mm tall, lying along world y: image u (camera x is world y, camera y world x)
        let (at, size, h) = ((0.63, -0.31), (0.012, 0.12), 0.015);
        let cam_a = Isometry3::from_parts(Translation3::new(0.6, -0.3, board_z + 0.35), down);
        assert_eq!(Axis::across(0.05, 280.0, 28.0), Axis::V);
        assert_eq!(Axis::across(1.5, 280.0, 28.0), Axis::U);
        assert_eq!(Axis::across(0.05, 60.0, 40.0), Axis::U);
        // the object is below the principal point (larger v): move the camera along its y towards -y (world -x)
        let cam_b = Isometry3::from_parts(Translation3::new(0.6 - 0.06, -0.3, board_z + 0.35), down);
        let a = box_outline(&k, &cam_a, at, size, 0.0, h, board_z, 0.5, &mut seed);
        let b = box_outline(&k, &cam_b, at, size, 0.0, h, board_z, 0.5, &mut seed);
        let m = far_edge_match_along(&a, &b, (k.cx, k.cy), Axis::V).unwrap();
        assert!(m.rows >= 20, "{m:?}");
        let (est, _) = edge_height(&k, &cam_a, &cam_b, &m, board_z, 0.3).unwrap();
        // an edge along the pixel grid is quantised as a whole (up to 0.5 px in each view): about 2 mm per 0.5 px here
        assert!((est - h).abs() < 0.005, "{est} ({m:?})");
    }

    #[test]
    fn the_far_edge_gives_the_height_of_the_top_where_the_centroid_reads_low() {
        use nalgebra::Translation3;
        let (k, down) = camera_looking_down();
        let board_z = -0.2;
        let mut seed = 7u64;
        let mut worst: f64 = 0.0;
        // (height, position, footprint, yaw, camera height): near the view's centre from 0.35 m, and far off it,
        // turned, from the 0.55 m start view, where the top is pushed across the rows as much as along them
        for (h, at, size, yaw, cam_h) in [
            (0.001, (0.62, -0.26), (0.07, 0.026), 0.0, 0.35),
            (0.02, (0.58, -0.34), (0.04, 0.03), 0.3, 0.35),
            (0.08, (0.63, -0.25), (0.038, 0.038), 0.0, 0.35),
            (0.12, (0.57, -0.33), (0.044, 0.03), -0.5, 0.35),
            (0.15, (0.61, -0.27), (0.03, 0.03), 0.0, 0.35),
            (0.09, (0.50, -0.36), (0.044, 0.032), 0.63, 0.55),
            (0.05, (0.72, -0.21), (0.03, 0.03), 0.2, 0.55),
            (0.15, (0.49, -0.22), (0.024, 0.024), 0.8, 0.55),
            (0.013, (0.70, -0.38), (0.09, 0.018), 1.1, 0.55),
        ] {
            let cam_a = Isometry3::from_parts(Translation3::new(0.6, -0.3, board_z + cam_h), down);
            let ua = box_outline(&k, &cam_a, at, size, yaw, h, board_z, 0.0, &mut seed);
            let cu = ua.iter().map(|p| p.0).sum::<f64>() / ua.len() as f64;
            // move outward: the object's image moves further from the principal point (camera x is world y)
            let side = (cu - k.cx).signum();
            let cam_b = Isometry3::from_parts(Translation3::new(0.6, -0.3 - side * 0.06, board_z + cam_h), down);
            let a = box_outline(&k, &cam_a, at, size, yaw, h, board_z, 0.5, &mut seed);
            let b = box_outline(&k, &cam_b, at, size, yaw, h, board_z, 0.5, &mut seed);
            let m = far_edge_match(&a, &b, (k.cx, k.cy)).unwrap();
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
        assert_eq!(far_edge_match(&[(1.0, 1.0), (2.0, 1.0), (2.0, 2.0)], &[(1.0, 50.0), (2.0, 50.0), (2.0, 52.0)], (0.0, 0.0)), None);
    }
}
