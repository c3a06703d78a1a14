//! Grasp planner for a top-down parallel-jaw gripper, without DDS.
//!
//! Input: the object's outline on a horizontal plane (metres, any planar frame: Pincer uses base x, y), the
//! outlines of anything else in view, the workspace (board) polygon, and prior grasp points (the grasp-point
//! classifier's pixel, the tool rule's region, a re-tracked patch). The outline is rasterised at
//! [`PlannerParams::resolution`]; candidate grasps (a centre and a closing direction) are sampled over the
//! object and at the priors, at evenly spaced angles plus the axes of the outline's minimum-area rectangle.
//!
//! A candidate is kept only when, with the jaws open and the gripper centred between its two contacts:
//! - no object material lies under either finger's footprint, grown by [`Gripper::margin`] outwards and to
//!   both sides (the object is not wider than the open jaws there, and no part of it beside the finger is
//!   within the grasp's position error), and the object's extent between the jaws leaves the margin on each
//!   side;
//! - the contacts are roughly antipodal: the mean outward edge normal of each contact patch lies within the
//!   friction cone ([`Gripper::friction_cone_deg`]) of the closing direction;
//! - both finger footprints lie inside the workspace and, grown by the margin, clear of every other outline.
//!
//! Kept candidates are scored by nearness to a prior, antipodal quality, nearness to the centre of area
//! (less torque in the lift) and the spare opening, and reduced to a ranked list of distinct grasps: no two
//! within [`PlannerParams::distinct_dist`] and [`PlannerParams::distinct_angle_deg`] of each other. The
//! result is deterministic for the same input.
use serde::Serialize;
use std::f64::consts::{FRAC_PI_2, PI};
use thiserror::Error;

/// A point on the plane, metres.
pub type P2 = [f64; 2];

/// The gripper's geometry on the plane. Defaults: Pincer's simulated Baxter gripper (urdf/generate_baxter.py).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Gripper {
    /// fingertip gap when fully open, m
    pub open_gap: f64,
    /// clearance the object must leave between it and each open finger, m (the grasp's position error)
    pub margin: f64,
    /// finger extent across the jaw line (the width of the contact face), m
    pub finger_width: f64,
    /// finger extent along the jaw line, m
    pub finger_thickness: f64,
    /// half-angle of the friction cone the contact normals must lie in, degrees
    pub friction_cone_deg: f64,
}

impl Default for Gripper {
    fn default() -> Self {
        Gripper { open_gap: 0.056, margin: 0.005, finger_width: 0.022, finger_thickness: 0.010, friction_cone_deg: 25.0 }
    }
}

/// Weights of the score's terms (each term is in [0, 1]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Weights {
    /// nearness to the nearest prior grasp point (Gaussian of width `prior_sigma`)
    pub prior: f64,
    /// 1 at contact normals along the jaw line, 0 at the friction cone's edge
    pub antipodal: f64,
    /// 1 / (1 + (d / r)^2): d from the centre of area, r the outline's radius of gyration
    pub centre: f64,
    /// spare opening: (usable gap - width) / usable gap
    pub fit: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Weights { prior: 2.0, antipodal: 1.0, centre: 1.0, fit: 0.5 }
    }
}

/// The planner's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlannerParams {
    /// raster cell side, m
    pub resolution: f64,
    /// candidate centres sampled over the object at most (the grid spacing grows to keep under this)
    pub max_centres: usize,
    /// closing directions sampled evenly over half a turn (the rectangle's two axes are added)
    pub angles: usize,
    /// width of the prior term's Gaussian, m
    pub prior_sigma: f64,
    pub weights: Weights,
    /// two grasps are the same when their centres are closer than this ...
    pub distinct_dist: f64,
    /// ... and their closing directions differ by less than this (degrees)
    pub distinct_angle_deg: f64,
    /// grasps returned at most
    pub max_grasps: usize,
    /// a contact patch is the object's edge within this of the outermost contact, m
    pub patch_depth: f64,
}

impl Default for PlannerParams {
    fn default() -> Self {
        PlannerParams {
            resolution: 0.001,
            max_centres: 400,
            angles: 12,
            prior_sigma: 0.008,
            weights: Weights::default(),
            distinct_dist: 0.010,
            distinct_angle_deg: 20.0,
            max_grasps: 10,
            patch_depth: 0.0015,
        }
    }
}

/// What the planner is given. Every polygon is a closed outline (first point not repeated), metres.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    pub object: Vec<P2>,
    /// other objects in view: the fingers must land clear of them
    pub obstacles: Vec<Vec<P2>>,
    /// where the fingers may land (the board); None = anywhere
    pub workspace: Option<Vec<P2>>,
    /// prior grasp points (classifier, tool rule, re-tracked patch)
    pub priors: Vec<P2>,
}

/// The score's terms of one grasp.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Terms {
    pub prior: f64,
    pub antipodal: f64,
    pub centre: f64,
    pub fit: f64,
    /// angle of each contact's mean normal from the jaw line, degrees (+ finger, - finger)
    pub normal_deg: [f64; 2],
    /// distance from the centre of area, m
    pub centre_dist: f64,
}

/// One planned grasp.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Grasp {
    /// the gripper's centre on the plane (midway between the contacts)
    pub center: P2,
    /// closing direction (the line the fingers move along), rad in (-pi/2, pi/2]
    pub angle: f64,
    /// the object's extent between the jaws, m
    pub width: f64,
    pub score: f64,
    pub terms: Terms,
    /// why it ranks where it does, in words
    pub reason: String,
}

impl Grasp {
    /// The gripper x axis's yaw (Pincer's grasp yaw: x along the jaws' faces, the fingers closing along y).
    pub fn gripper_yaw(&self) -> f64 {
        fold_half_turn(self.angle + FRAC_PI_2)
    }

    /// Is `other` (centre, closing angle) within `dist` and `angle_deg` of this grasp?
    pub fn same_as(&self, center: P2, angle: f64, dist: f64, angle_deg: f64) -> bool {
        norm(sub(self.center, center)) < dist && half_turn_error(self.angle, angle).to_degrees() < angle_deg
    }

    /// The two finger footprints with the jaws open (4 corners each), for drawing.
    pub fn finger_footprints(&self, g: &Gripper) -> [[P2; 4]; 2] {
        let (d, e) = axes(self.angle);
        let foot = |sign: f64| {
            let (s0, s1) = (sign * g.open_gap / 2.0, sign * (g.open_gap / 2.0 + g.finger_thickness));
            let hw = g.finger_width / 2.0;
            [
                add(self.center, add(scale(d, s0), scale(e, -hw))),
                add(self.center, add(scale(d, s1), scale(e, -hw))),
                add(self.center, add(scale(d, s1), scale(e, hw))),
                add(self.center, add(scale(d, s0), scale(e, hw))),
            ]
        };
        [foot(1.0), foot(-1.0)]
    }
}

/// Why candidates were turned down (the first reason that applied to each).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Rejections {
    /// no object between the jaws
    pub empty: usize,
    /// object material under a finger: wider than the open jaws there
    pub wider_than_jaws: usize,
    /// fits, but with less than the margin on a side
    pub no_margin: usize,
    /// a contact normal outside the friction cone
    pub not_antipodal: usize,
    /// a finger footprint off the workspace
    pub off_workspace: usize,
    /// a finger footprint on another object
    pub on_obstacle: usize,
}

/// The planner's answer: the ranked distinct grasps (best first), and what was looked at.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    pub grasps: Vec<Grasp>,
    pub candidates: usize,
    pub rejected: Rejections,
    /// centre of area of the outline and its area (m, m^2)
    pub centroid: P2,
    pub area: f64,
    /// the outline's minimum-area rectangle: long and short side, m
    pub extent: (f64, f64),
}

impl Plan {
    /// One line saying why no grasp fits (or how many do).
    pub fn summary(&self) -> String {
        let r = &self.rejected;
        let what = format!("{} candidates: {} wider than the open jaws, {} without the margin, {} not antipodal, {} off the workspace, {} on another object, {} empty",
                           self.candidates, r.wider_than_jaws, r.no_margin, r.not_antipodal, r.off_workspace, r.on_obstacle, r.empty);
        if self.grasps.is_empty() {
            format!("no grasp fits the {:.0} x {:.0} mm outline ({what})", self.extent.0 * 1e3, self.extent.1 * 1e3)
        } else {
            format!("{} distinct grasps of the {:.0} x {:.0} mm outline ({what})", self.grasps.len(), self.extent.0 * 1e3, self.extent.1 * 1e3)
        }
    }

    /// The best grasp that differs from every failed one (centre, closing angle) by at least the distinct
    /// distance or angle, with its rank (0 = best).
    pub fn next_distinct(&self, failed: &[(P2, f64)], p: &PlannerParams) -> Option<(usize, &Grasp)> {
        self.grasps.iter().enumerate().find(|(_, g)| !failed.iter().any(|&(c, a)| g.same_as(c, a, p.distinct_dist, p.distinct_angle_deg)))
    }
}

#[derive(Debug, Error, PartialEq)]
pub enum PlanError {
    #[error("the object outline has {0} points; at least 3 are needed")]
    TooFewPoints(usize),
    #[error("the object outline has a non-finite point")]
    NotFinite,
    #[error("the object outline encloses no area on the {0:.4} m raster")]
    NoArea(f64),
    #[error("invalid planner setting: {0}")]
    Param(String),
}

// ---- small vector helpers
fn sub(a: P2, b: P2) -> P2 {
    [a[0] - b[0], a[1] - b[1]]
}
fn add(a: P2, b: P2) -> P2 {
    [a[0] + b[0], a[1] + b[1]]
}
fn scale(a: P2, k: f64) -> P2 {
    [a[0] * k, a[1] * k]
}
fn dot(a: P2, b: P2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}
fn norm(a: P2) -> f64 {
    a[0].hypot(a[1])
}
/// closing direction d and the jaw faces' direction e
fn axes(angle: f64) -> (P2, P2) {
    ([angle.cos(), angle.sin()], [-angle.sin(), angle.cos()])
}

/// Angle folded into (-pi/2, pi/2] (a direction without a sign).
pub fn fold_half_turn(a: f64) -> f64 {
    let mut a = a.rem_euclid(PI);
    if a > FRAC_PI_2 {
        a -= PI;
    }
    a
}

/// Difference between two undirected angles, radians in [0, pi/2].
pub fn half_turn_error(a: f64, b: f64) -> f64 {
    fold_half_turn(a - b).abs()
}

/// Even-odd point-in-polygon.
pub fn inside(poly: &[P2], p: P2) -> bool {
    let mut c = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + n - 1) % n]);
        if (a[1] > p[1]) != (b[1] > p[1]) && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0] {
            c = !c;
        }
    }
    c
}

/// Distance from `p` to the polygon `poly`: 0 inside it, else to its nearest edge (infinite for no points).
pub fn distance_to(poly: &[P2], p: P2) -> f64 {
    if inside(poly, p) {
        return 0.0;
    }
    let n = poly.len();
    (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            let ab = sub(b, a);
            let len2 = dot(ab, ab);
            let t = if len2 > 0.0 { (dot(sub(p, a), ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
            norm(sub(p, add(a, scale(ab, t))))
        })
        .fold(f64::INFINITY, f64::min)
}

fn signed_area(poly: &[P2]) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

/// Cell centres of a raster of side `res` over [lo, hi] that lie inside `poly`.
fn raster(poly: &[P2], lo: P2, hi: P2, res: f64) -> Vec<P2> {
    let mut out = vec![];
    let (nx, ny) = (((hi[0] - lo[0]) / res).ceil() as usize, ((hi[1] - lo[1]) / res).ceil() as usize);
    for j in 0..ny {
        for i in 0..nx {
            let p = [lo[0] + (i as f64 + 0.5) * res, lo[1] + (j as f64 + 0.5) * res];
            if inside(poly, p) {
                out.push(p);
            }
        }
    }
    out
}

fn bbox(poly: &[P2]) -> (P2, P2) {
    poly.iter()
        .fold(([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]))
}

/// Minimum-area rectangle of a point set by rotating calipers over its convex hull: (long, short, long-side angle).
fn min_area_rect(pts: &[P2]) -> (f64, f64, f64) {
    let hull = convex_hull(pts);
    let mut best = (f64::INFINITY, 0.0, 0.0, 0.0);
    for i in 0..hull.len() {
        let e = sub(hull[(i + 1) % hull.len()], hull[i]);
        if norm(e) < 1e-12 {
            continue;
        }
        let a = e[1].atan2(e[0]);
        let (d, n) = axes(a);
        let (mut s0, mut s1, mut t0, mut t1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for p in &hull {
            let (s, t) = (dot(*p, d), dot(*p, n));
            s0 = s0.min(s);
            s1 = s1.max(s);
            t0 = t0.min(t);
            t1 = t1.max(t);
        }
        let area = (s1 - s0) * (t1 - t0);
        if area < best.0 {
            best = (area, s1 - s0, t1 - t0, a);
        }
    }
    let (_, w, h, a) = best;
    if w >= h {
        (w, h, fold_half_turn(a))
    } else {
        (h, w, fold_half_turn(a + FRAC_PI_2))
    }
}

/// Andrew's monotone chain.
fn convex_hull(pts: &[P2]) -> Vec<P2> {
    let mut p: Vec<P2> = pts.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: P2, a: P2, b: P2| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut h: Vec<P2> = vec![];
    for pass in 0..2 {
        let start = h.len();
        let iter: Box<dyn Iterator<Item = &P2>> = if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in iter {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(q);
        }
        h.pop();
    }
    h
}

/// A candidate evaluated at one centre: the object's extent between the open jaws and what lies under the fingers.
struct Strip {
    s_min: f64,
    s_max: f64,
    n: usize,
    under_finger: bool,
}

fn strip(pts: &[P2], c: P2, d: P2, e: P2, g: &Gripper) -> Strip {
    let (half, hw) = (g.open_gap / 2.0, g.finger_width / 2.0);
    let mut st = Strip { s_min: f64::INFINITY, s_max: f64::NEG_INFINITY, n: 0, under_finger: false };
    for p in pts {
        let r = sub(*p, c);
        let (s, t) = (dot(r, d), dot(r, e));
        if s.abs() < half {
            if t.abs() <= hw {
                st.s_min = st.s_min.min(s);
                st.s_max = st.s_max.max(s);
                st.n += 1;
            }
        } else if where_a_finger_lands(s, t, g) {
            st.under_finger = true;
        }
    }
    st
}

/// The object's raster points sorted by their coordinate across the jaw line (along `e`): a strip then reads only
/// the points within the fingers' reach across the line, not the whole object.
struct Across {
    e: P2,
    t: Vec<f64>,
    pts: Vec<P2>,
}

impl Across {
    fn new(pts: &[P2], e: P2) -> Self {
        let mut v: Vec<(f64, P2)> = pts.iter().map(|q| (dot(*q, e), *q)).collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        Across { e, t: v.iter().map(|x| x.0).collect(), pts: v.into_iter().map(|x| x.1).collect() }
    }

    /// Every point whose distance across the jaw line from `c` is at most `reach`, and a few a rounding error
    /// beyond: [`strip`] itself decides on each.
    fn near(&self, c: P2, reach: f64) -> &[P2] {
        let (tc, slack) = (dot(c, self.e), 1e-9);
        let lo = self.t.partition_point(|&t| t < tc - reach - slack);
        let hi = self.t.partition_point(|&t| t <= tc + reach + slack);
        &self.pts[lo..hi.max(lo)]
    }
}

/// How far across the jaw line a point can matter to [`strip`]: under a finger, its footprint grown by the margin.
fn strip_reach(g: &Gripper) -> f64 {
    g.finger_width / 2.0 + g.margin.max(0.0)
}

/// Whether the point (s along the closing direction, t across it, from the gripper's centre) lies where an open
/// finger may land: its footprint grown by [`Gripper::margin`] (the grasp's position error) outwards and to
/// both sides. Inwards the chord's own margin keeps the object clear of the finger.
fn where_a_finger_lands(s: f64, t: f64, g: &Gripper) -> bool {
    let half = g.open_gap / 2.0;
    (half..=half + g.finger_thickness + g.margin).contains(&s.abs()) && t.abs() <= g.finger_width / 2.0 + g.margin
}

/// The outline's edges with their outward normals and lengths, sampled every `step` m: (point, normal, weight).
fn edge_samples(poly: &[P2], step: f64) -> Vec<(P2, P2, f64)> {
    let ccw = signed_area(poly) > 0.0;
    let mut out = vec![];
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let e = sub(b, a);
        let len = norm(e);
        if len < 1e-12 {
            continue;
        }
        let n = if ccw { [e[1] / len, -e[0] / len] } else { [-e[1] / len, e[0] / len] };
        let k = (len / step).ceil().max(1.0) as usize;
        for j in 0..k {
            out.push((add(a, scale(e, (j as f64 + 0.5) / k as f64)), n, len / k as f64));
        }
    }
    out
}

/// Edges whose outward normal is this close to square with the jaw line (cosine; 85 degrees) run along it: a
/// finger closing along the line slides past them, they take no load.
const SIDEWAYS_COS: f64 = 0.087;

/// How one jaw touches the object: the mean angle (degrees) between `dir` and the outward normals of the edge
/// within `depth` of the contact at `s_contact` (along `dir`, inside the finger's width), weighted by each
/// edge's length projected on the finger's face (edges along the jaw line left out; 90 when no edge is left),
/// and whether the patch is a convex corner whose normals lie on both
/// sides of `dir`, more than `corner_spread` degrees apart. A flat face or the tip of a smooth curve gives a
/// small angle; a corner, the angle of its two sides.
fn contact_normal(
    edges: &[(P2, P2, f64)],
    c: P2,
    (dir, e): (P2, P2),
    s_contact: f64,
    depth: f64,
    hw: f64,
    res: f64,
    corner_spread: f64,
) -> (f64, bool) {
    let (mut sum, mut wsum) = (0.0, 0.0);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (p, n, w) in edges {
        let r = sub(*p, c);
        let (s, t) = (dot(r, dir), dot(r, e));
        if t.abs() <= hw && s >= s_contact - depth && s <= s_contact + res {
            let facing = dot(*n, dir).clamp(-1.0, 1.0);
            if facing <= SIDEWAYS_COS {
                continue;
            }
            sum += w * facing * facing.acos().to_degrees();
            wsum += w * facing;
            let signed = (dir[0] * n[1] - dir[1] * n[0]).atan2(facing).to_degrees();
            lo = lo.min(signed);
            hi = hi.max(signed);
        }
    }
    if wsum < 1e-12 {
        return (90.0, false);
    }
    (sum / wsum, lo < 0.0 && hi > 0.0 && hi - lo > corner_spread && hi - lo < 180.0)
}

fn polygon_ok(poly: &[P2]) -> Result<(), PlanError> {
    if poly.len() < 3 {
        return Err(PlanError::TooFewPoints(poly.len()));
    }
    if poly.iter().any(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(PlanError::NotFinite);
    }
    Ok(())
}

/// Plans grasps of `scene.object` for gripper `g`.
pub fn plan(scene: &Scene, g: &Gripper, p: &PlannerParams) -> Result<Plan, PlanError> {
    polygon_ok(&scene.object)?;
    for o in &scene.obstacles {
        if o.len() >= 3 {
            polygon_ok(o)?;
        }
    }
    let bad = |m: &str| Err(PlanError::Param(m.into()));
    if !(p.resolution > 0.0 && p.resolution.is_finite()) {
        return bad("resolution must be > 0");
    }
    if !(g.open_gap > 2.0 * g.margin && g.margin >= 0.0) {
        return bad("open_gap must exceed twice the margin");
    }
    if !(g.finger_width > 0.0 && g.finger_thickness > 0.0) {
        return bad("finger sizes must be > 0");
    }
    if !(g.friction_cone_deg > 0.0 && g.friction_cone_deg < 90.0) {
        return bad("friction_cone_deg must be in (0, 90)");
    }
    if p.angles == 0 || p.max_centres == 0 {
        return bad("angles and max_centres must be > 0");
    }
    let res = p.resolution;
    let (lo, hi) = bbox(&scene.object);
    let pts = raster(&scene.object, lo, hi, res);
    if pts.is_empty() {
        return Err(PlanError::NoArea(res));
    }
    let area = pts.len() as f64 * res * res;
    let centroid = scale(pts.iter().fold([0.0, 0.0], |a, q| add(a, *q)), 1.0 / pts.len() as f64);
    let gyration = (pts.iter().map(|q| dot(sub(*q, centroid), sub(*q, centroid))).sum::<f64>() / pts.len() as f64).sqrt().max(res);
    let (long, short, rect_angle) = min_area_rect(&scene.object);
    let reach = g.open_gap / 2.0 + g.finger_thickness + g.finger_width;
    let near = |q: &P2| q[0] >= lo[0] - reach && q[0] <= hi[0] + reach && q[1] >= lo[1] - reach && q[1] <= hi[1] + reach;
    let obstacle_pts: Vec<P2> = scene
        .obstacles
        .iter()
        .filter(|o| o.len() >= 3)
        .flat_map(|o| {
            let (a, b) = bbox(o);
            raster(o, [a[0].max(lo[0] - reach), a[1].max(lo[1] - reach)], [b[0].min(hi[0] + reach), b[1].min(hi[1] + reach)], res)
        })
        .filter(near)
        .collect();
    let edges = edge_samples(&scene.object, res / 2.0);

    // candidate centres: a grid over the object (spacing grown to stay under max_centres), the priors, the centroid
    let spacing = (area / p.max_centres as f64).sqrt().max(0.003);
    let mut centres: Vec<P2> = vec![centroid];
    centres.extend(scene.priors.iter().filter(|q| q[0].is_finite() && q[1].is_finite()));
    let (nx, ny) = (((hi[0] - lo[0]) / spacing).ceil() as usize, ((hi[1] - lo[1]) / spacing).ceil() as usize);
    for j in 0..ny {
        for i in 0..nx {
            let q = [lo[0] + (i as f64 + 0.5) * spacing, lo[1] + (j as f64 + 0.5) * spacing];
            if inside(&scene.object, q) {
                centres.push(q);
            }
        }
    }
    let mut angles: Vec<f64> = (0..p.angles).map(|k| fold_half_turn(k as f64 * PI / p.angles as f64)).collect();
    for a in [rect_angle, rect_angle + FRAC_PI_2] {
        let a = fold_half_turn(a);
        if angles.iter().all(|b| half_turn_error(a, *b) > 1e-6) {
            angles.push(a);
        }
    }

    let usable = g.open_gap - 2.0 * g.margin;
    let hw = g.finger_width / 2.0;
    let mut rej = Rejections::default();
    let mut kept: Vec<Grasp> = vec![];
    let mut n_cand = 0;
    let across: Vec<Across> = angles.iter().map(|&a| Across::new(&pts, axes(a).1)).collect();
    let reach_t = strip_reach(g);
    for &c0 in &centres {
        for (&a, across) in angles.iter().zip(&across) {
            n_cand += 1;
            let (d, e) = axes(a);
            // centre the gripper between the contacts found from c0, then judge it there
            let s0 = strip(across.near(c0, reach_t), c0, d, e, g);
            if s0.n == 0 {
                rej.empty += 1;
                continue;
            }
            let c = add(c0, scale(d, (s0.s_min + s0.s_max) / 2.0));
            let st = strip(across.near(c, reach_t), c, d, e, g);
            if st.n == 0 {
                rej.empty += 1;
                continue;
            }
            if st.under_finger {
                rej.wider_than_jaws += 1;
                continue;
            }
            let width = st.s_max - st.s_min + res; // cell centres: the material reaches half a cell further
            if width > usable || st.s_max.max(-st.s_min) + res / 2.0 > usable / 2.0 {
                rej.no_margin += 1;
                continue;
            }
            // each jaw on a face (normals within the friction cone), or one of them on a corner whose normals
            // straddle the jaw line, pressed by the flat pad along the line, while the other holds a face: a
            // corner against a corner pivots and is refused. A corner counts as half the cone in the score.
            let cone = g.friction_cone_deg;
            let (np, cp) = contact_normal(&edges, c, (d, e), st.s_max, p.patch_depth, hw, res, cone);
            let (nm, cm) = contact_normal(&edges, c, (scale(d, -1.0), e), -st.s_min, p.patch_depth, hw, res, cone);
            let (fp, fm) = (np <= cone, nm <= cone);
            if !((fp && fm) || (fp && cm) || (cp && fm)) {
                rej.not_antipodal += 1;
                continue;
            }
            let (np, nm) = (if fp { np } else { cone / 2.0 }, if fm { nm } else { cone / 2.0 });
            let grasp = Grasp { center: c, angle: a, width, score: 0.0, terms: Terms::default(), reason: String::new() };
            let feet = grasp.finger_footprints(g);
            if let Some(ws) = &scene.workspace {
                if ws.len() >= 3 && !feet.iter().flatten().all(|q| inside(ws, *q)) {
                    rej.off_workspace += 1;
                    continue;
                }
            }
            let on_obstacle = obstacle_pts.iter().any(|q| {
                let r = sub(*q, c);
                where_a_finger_lands(dot(r, d), dot(r, e), g)
            });
            if on_obstacle {
                rej.on_obstacle += 1;
                continue;
            }
            let prior = scene.priors.iter().map(|q| (-dot(sub(*q, c), sub(*q, c)) / (2.0 * p.prior_sigma * p.prior_sigma)).exp()).fold(0.0, f64::max);
            let antipodal = 1.0 - np.max(nm) / g.friction_cone_deg;
            let centre_dist = norm(sub(c, centroid));
            let centre = 1.0 / (1.0 + (centre_dist / gyration).powi(2));
            let fit = ((usable - width) / usable).clamp(0.0, 1.0);
            let w = &p.weights;
            let terms = Terms { prior, antipodal, centre, fit, normal_deg: [np, nm], centre_dist };
            let score = w.prior * prior + w.antipodal * antipodal + w.centre * centre + w.fit * fit;
            kept.push(Grasp { score, terms, ..grasp });
        }
    }
    // best first; ties broken by position then angle so that the order never depends on anything else
    kept.sort_by(|a, b| {
        b.score
            .total_cmp(&a.score)
            .then(a.center[0].total_cmp(&b.center[0]))
            .then(a.center[1].total_cmp(&b.center[1]))
            .then(a.angle.total_cmp(&b.angle))
    });
    let mut grasps: Vec<Grasp> = vec![];
    for k in kept {
        if grasps.len() >= p.max_grasps {
            break;
        }
        if grasps.iter().any(|h| h.same_as(k.center, k.angle, p.distinct_dist, p.distinct_angle_deg)) {
            continue;
        }
        grasps.push(k);
    }
    for (i, gr) in grasps.iter_mut().enumerate() {
        let t = &gr.terms;
        gr.reason = format!("rank {}: score {:.2} = prior {:.2} x{} + antipodal {:.2} (normals {:.0}/{:.0} deg) x{} + centre {:.2} ({:.0} mm off) x{} + fit {:.2} ({:.1} of {:.1} mm) x{}",
            i + 1, gr.score, t.prior, p.weights.prior, t.antipodal, t.normal_deg[0], t.normal_deg[1], p.weights.antipodal, t.centre, t.centre_dist * 1e3,
            p.weights.centre, t.fit, gr.width * 1e3, usable * 1e3, p.weights.fit);
    }
    Ok(Plan { grasps, candidates: n_cand, rejected: rej, centroid, area, extent: (long, short) })
}

/// Outline helpers for tests and tools: shapes as polygons, metres.
pub mod shapes {
    use super::P2;

    /// Axis-aligned rectangle centred at `c`, `w` along x, `h` along y, turned by `yaw` about `c`.
    pub fn rect(c: P2, w: f64, h: f64, yaw: f64) -> Vec<P2> {
        let (co, si) = (yaw.cos(), yaw.sin());
        [[-w / 2.0, -h / 2.0], [w / 2.0, -h / 2.0], [w / 2.0, h / 2.0], [-w / 2.0, h / 2.0]]
            .iter()
            .map(|q| [c[0] + co * q[0] - si * q[1], c[1] + si * q[0] + co * q[1]])
            .collect()
    }

    /// Disc of radius `r` as an `n`-gon.
    pub fn disc(c: P2, r: f64, n: usize) -> Vec<P2> {
        (0..n)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / n as f64;
                [c[0] + r * a.cos(), c[1] + r * a.sin()]
            })
            .collect()
    }

    /// Union outline of cells on a grid: `cells` are (i, j) unit squares of side `s`, the outline traced as one
    /// polygon when the union is simply connected and 4-connected (T, L, U, cross shapes).
    pub fn cells(cells: &[(i32, i32)], s: f64, origin: P2) -> Vec<P2> {
        use std::collections::BTreeSet;
        let set: BTreeSet<(i32, i32)> = cells.iter().copied().collect();
        // directed boundary edges, counter-clockwise around each cell, interior ones cancel
        let mut edges: Vec<((i32, i32), (i32, i32))> = vec![];
        for &(i, j) in &set {
            if !set.contains(&(i, j - 1)) {
                edges.push(((i, j), (i + 1, j)));
            }
            if !set.contains(&(i + 1, j)) {
                edges.push(((i + 1, j), (i + 1, j + 1)));
            }
            if !set.contains(&(i, j + 1)) {
                edges.push(((i + 1, j + 1), (i, j + 1)));
            }
            if !set.contains(&(i - 1, j)) {
                edges.push(((i, j + 1), (i, j)));
            }
        }
        let start = edges[0].0;
        let mut out = vec![start];
        let mut at = edges[0].1;
        while at != start {
            out.push(at);
            at = edges.iter().find(|e| e.0 == at).map(|e| e.1).expect("closed outline");
        }
        out.iter().map(|&(i, j)| [origin[0] + i as f64 * s, origin[1] + j as f64 * s]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::shapes::*;
    use super::*;

    fn run(object: Vec<P2>) -> Plan {
        plan(&Scene { object, ..Default::default() }, &Gripper::default(), &PlannerParams::default()).unwrap()
    }

    /// A T: a 90 x 20 mm bar on top of a 20 x 70 mm stem (5 mm cells): the bar's 90 mm cannot be spanned, each part can.
    fn tee() -> Vec<P2> {
        let mut c: Vec<(i32, i32)> = vec![];
        for i in 0..18 {
            for j in 14..18 {
                c.push((i, j))
            }
        }
        for i in 7..11 {
            for j in 0..14 {
                c.push((i, j))
            }
        }
        cells(&c, 0.005, [-0.045, -0.045])
    }

    /// An L: a 96 x 18 mm arm and an 18 x 72 mm arm (6 mm cells).
    fn ell() -> Vec<P2> {
        let mut c: Vec<(i32, i32)> = vec![];
        for i in 0..16 {
            for j in 0..3 {
                c.push((i, j))
            }
        }
        for i in 0..3 {
            for j in 3..15 {
                c.push((i, j))
            }
        }
        cells(&c, 0.006, [0.0, 0.0])
    }

    #[test]
    fn distance_to_a_polygon_is_zero_inside_and_to_the_nearest_edge_outside() {
        let sq = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert_eq!(distance_to(&sq, [0.5, 0.5]), 0.0);
        assert!((distance_to(&sq, [0.5, -0.25]) - 0.25).abs() < 1e-12, "below an edge");
        assert!((distance_to(&sq, [2.0, 2.0]) - 2f64.sqrt()).abs() < 1e-12, "off a corner");
        assert!((distance_to(&tee(), [0.02, 0.0]) - 0.01).abs() < 1e-9, "beside the T's stem, under its bar");
        assert_eq!(distance_to(&[], [0.0, 0.0]), f64::INFINITY);
    }

    #[test]
    fn no_finger_lands_within_the_margin_of_the_object_beside_it() {
        // a cross of two 90 x 18 mm bars (the hard set's cross): a grasp on one arm near the crossing would put
        // a finger a few mm beside the other arm, where the grasp's position error sets it on that arm
        let mut c: Vec<(i32, i32)> = vec![];
        for i in 0..30 {
            for j in 12..18 {
                c.push((i, j));
                c.push((j, i));
            }
        }
        c.sort();
        c.dedup();
        let cross = cells(&c, 0.003, [-0.045, -0.045]);
        let g = Gripper::default();
        let pl = run(cross.clone());
        assert!(!pl.grasps.is_empty(), "{}", pl.summary());
        let (lo, hi) = bbox(&cross);
        let material = raster(&cross, lo, hi, 0.0005);
        for gr in &pl.grasps {
            let (d, e) = axes(gr.angle);
            let near: Vec<&P2> = material
                .iter()
                .filter(|q| {
                    let r = sub(**q, gr.center);
                    where_a_finger_lands(dot(r, d), dot(r, e), &g)
                })
                .collect();
            assert!(near.is_empty(), "{}: {} points of the cross within a finger's landing area", gr.reason, near.len());
            // on an arm, at least the finger's half-width and the margin past the other arm's side (9 mm)
            assert!(norm(gr.center) >= 0.009 + g.finger_width / 2.0 + g.margin - 0.002, "{} at {:?}", gr.reason, gr.center);
        }
    }

    #[test]
    fn tee_gets_a_grasp_on_one_arm_under_the_opening() {
        let pl = run(tee());
        assert!(!pl.grasps.is_empty(), "{}", pl.summary());
        let g = &pl.grasps[0];
        assert!(g.width < 0.046, "width {}", g.width);
        // on an arm: across a 20 mm part
        assert!((g.width - 0.020).abs() < 0.003, "width {} ({})", g.width, g.reason);
        for g in &pl.grasps {
            assert!(g.width <= 0.046 + 1e-9, "{}", g.reason)
        }
    }

    #[test]
    fn ell_gets_a_grasp_on_one_arm() {
        let pl = run(ell());
        let g = &pl.grasps[0];
        assert!((g.width - 0.018).abs() < 0.003, "width {} ({})", g.width, g.reason);
    }

    #[test]
    fn a_box_narrower_than_a_finger_is_gripped_face_to_face() {
        // 12 mm: the finger (22 mm) overhangs the faces; the sides beside them run along the jaw line and take no
        // load, so the faces read square to it (with the sides counted they read about 20 degrees off, and a
        // wobbly outline pushed every grasp of a 12 mm cube out of the 25-degree cone)
        for (i, yaw) in [0.0f64, 0.3, 0.7].into_iter().enumerate() {
            // corners moved by up to 0.4 mm, as a camera's outline of it is
            let wobble = [[0.0004, -0.0002], [-0.0003, 0.0004], [0.0002, 0.0003], [-0.0004, -0.0001]];
            let sq: Vec<P2> = shapes::rect([0.0, 0.0], 0.012, 0.012, yaw).iter().zip(wobble).map(|(p, w)| add(*p, w)).collect();
            let pl = run(sq);
            let g = pl.grasps.first().unwrap_or_else(|| panic!("yaw {yaw}: {}", pl.summary()));
            assert!(g.terms.normal_deg.iter().all(|d| *d < 8.0), "case {i}: normals {:?} ({})", g.terms.normal_deg, g.reason);
            assert!((g.width - 0.012).abs() < 0.003, "case {i}: width {}", g.width);
        }
    }

    #[test]
    fn a_disc_wider_than_the_jaws_gets_none() {
        let pl = run(disc([0.0, 0.0], 0.035, 64));
        assert!(pl.grasps.is_empty(), "{:?}", pl.grasps.first());
        assert!(pl.rejected.wider_than_jaws > 0 && pl.summary().starts_with("no grasp fits"), "{}", pl.summary());
        // a disc that fits is gripped across its diameter about its centre
        let pl = run(disc([0.1, 0.2], 0.017, 64));
        let g = &pl.grasps[0];
        assert!((g.width - 0.034).abs() < 0.002 && norm(sub(g.center, [0.1, 0.2])) < 0.002, "{}", g.reason);
    }

    #[test]
    fn small_and_pixel_stepped_round_outlines_are_antipodal() {
        // a 12 mm rod standing: the tip of a smooth curve is a good contact
        assert!(!run(disc([0.0, 0.0], 0.006, 48)).grasps.is_empty());
        // a 34 mm disc as a camera sees it: the outline of 0.8 mm pixels, a staircase
        let px = 0.0008;
        let cells_in: Vec<(i32, i32)> = (-25..25)
            .flat_map(|i| (-25..25).map(move |j| (i, j)))
            .filter(|&(i, j)| ((i as f64 + 0.5) * px).hypot((j as f64 + 0.5) * px) < 0.017)
            .collect();
        let pl = run(cells(&cells_in, px, [0.0, 0.0]));
        let g = pl.grasps.first().unwrap_or_else(|| panic!("{}", pl.summary()));
        assert!((g.width - 0.034).abs() < 0.002, "{}", g.reason);
    }

    #[test]
    fn a_lying_cylinder_is_gripped_across_its_diameter() {
        // seen from above: a 120 x 24 mm rectangle turned 35 degrees
        let yaw = 35f64.to_radians();
        let pl = run(rect([0.3, -0.1], 0.120, 0.024, yaw));
        let g = &pl.grasps[0];
        assert!((g.width - 0.024).abs() < 0.002, "{}", g.reason);
        assert!(half_turn_error(g.angle, yaw + FRAC_PI_2).to_degrees() < 5.0, "closing at {:.1} deg", g.angle.to_degrees());
        assert!(g.terms.centre_dist < 0.01, "{}", g.reason);
    }

    #[test]
    fn too_wide_in_every_direction_and_too_wide_one_way() {
        assert!(run(rect([0.0, 0.0], 0.080, 0.075, 0.3)).grasps.is_empty());
        // 80 x 40 mm: only across the 40 mm side
        let pl = run(rect([0.0, 0.0], 0.080, 0.040, 0.0));
        assert!(!pl.grasps.is_empty());
        for g in &pl.grasps {
            assert!(half_turn_error(g.angle, FRAC_PI_2).to_degrees() < 16.0 && g.width < 0.046, "{}", g.reason)
        }
    }

    #[test]
    fn a_strip_of_the_points_near_the_jaw_line_is_the_strip_of_all_of_them() {
        let g = Gripper::default();
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let mut u = move || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        for shape in [tee(), rect([0.6, -0.3], 0.141, 0.035, 0.7), disc([0.5, -0.2], 0.03, 40)] {
            let (lo, hi) = bbox(&shape);
            let pts = raster(&shape, lo, hi, 0.001);
            for _ in 0..200 {
                let (d, e) = axes(u() * PI);
                let c = [lo[0] + u() * (hi[0] - lo[0]), lo[1] + u() * (hi[1] - lo[1])];
                let (all, near) = (strip(&pts, c, d, e, &g), strip(Across::new(&pts, e).near(c, strip_reach(&g)), c, d, e, &g));
                assert_eq!((all.s_min, all.s_max, all.n, all.under_finger), (near.s_min, near.s_max, near.n, near.under_finger));
            }
        }
    }

    #[test]
    fn ranked_list_is_deterministic_and_distinct() {
        let p = PlannerParams::default();
        let a = run(tee());
        let b = run(tee());
        assert_eq!(a, b);
        assert!(a.grasps.len() >= 3, "{}", a.summary());
        for (i, g) in a.grasps.iter().enumerate() {
            for h in &a.grasps[..i] {
                assert!(!h.same_as(g.center, g.angle, p.distinct_dist, p.distinct_angle_deg), "{} ~ {}", g.reason, h.reason);
                assert!(h.score >= g.score);
            }
        }
        // the next distinct grasp after a failure differs by >= 1 cm or 20 degrees
        let first = &a.grasps[0];
        let (rank, next) = a.next_distinct(&[(first.center, first.angle)], &p).unwrap();
        assert!(rank > 0);
        assert!(norm(sub(next.center, first.center)) >= 0.01 || half_turn_error(next.angle, first.angle).to_degrees() >= 20.0);
    }

    #[test]
    fn a_prior_pulls_the_grasp_and_obstacles_and_the_workspace_push_it() {
        let bar = rect([0.0, 0.0], 0.150, 0.020, 0.0);
        let prior = [0.05, 0.0];
        let pl =
            plan(&Scene { object: bar.clone(), priors: vec![prior], ..Default::default() }, &Gripper::default(), &PlannerParams::default()).unwrap();
        assert!(norm(sub(pl.grasps[0].center, prior)) < 0.004, "{}", pl.grasps[0].reason);
        // a block right beside the prior's grasp, where a finger would land
        let block = rect([0.05, 0.036], 0.03, 0.012, 0.0);
        let pl = plan(
            &Scene { object: bar.clone(), priors: vec![prior], obstacles: vec![block], ..Default::default() },
            &Gripper::default(),
            &PlannerParams::default(),
        )
        .unwrap();
        assert!(pl.rejected.on_obstacle > 0);
        let g = &pl.grasps[0];
        assert!((g.center[0] - 0.05).abs() > 0.02, "{}", g.reason);
        // a workspace that ends 20 mm beside the bar: a finger at 28-38 mm would be off it
        let ws = rect([0.0, 0.0], 0.3, 0.04, 0.0);
        let pl = plan(&Scene { object: bar, workspace: Some(ws), ..Default::default() }, &Gripper::default(), &PlannerParams::default()).unwrap();
        assert!(pl.grasps.is_empty() && pl.rejected.off_workspace > 0, "{}", pl.summary());
    }

    #[test]
    fn a_square_corner_on_is_not_antipodal_but_a_face_on_grasp_is() {
        // a 30 mm square: diagonal closing (45 deg) touches corners, along the sides is antipodal
        let pl = run(rect([0.0, 0.0], 0.03, 0.03, 0.0));
        assert!(pl.rejected.not_antipodal > 0);
        for g in &pl.grasps {
            let off = half_turn_error(g.angle, 0.0).min(half_turn_error(g.angle, FRAC_PI_2)).to_degrees();
            assert!(off <= 20.0, "{}", g.reason);
        }
    }

    #[test]
    fn a_triangle_is_held_face_against_corner() {
        // an equilateral triangle of 42 mm sides: no two faces are parallel, so every grasp puts one jaw on a
        // face and the other on the opposite corner, across the triangle's 36 mm height
        let pl = run(shapes::disc([0.0, 0.0], 0.024, 3));
        assert!(!pl.grasps.is_empty(), "{}", pl.summary());
        let g = &pl.grasps[0];
        assert!((g.width - 0.036).abs() < 0.003, "{}", g.reason);
        // the jaw line is along one of the three altitudes (normals of the sides: 0, 120, 240 deg + 90 deg offset)
        let side_normal = |k: f64| std::f64::consts::PI / 3.0 + k * 2.0 * std::f64::consts::PI / 3.0;
        let off = (0..3).map(|k| half_turn_error(g.angle, side_normal(k as f64))).fold(f64::INFINITY, f64::min).to_degrees();
        assert!(off <= 16.0, "{off} deg: {}", g.reason);
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let g = Gripper::default();
        let p = PlannerParams::default();
        assert_eq!(plan(&Scene { object: vec![[0.0, 0.0], [1.0, 0.0]], ..Default::default() }, &g, &p).unwrap_err(), PlanError::TooFewPoints(2));
        assert_eq!(
            plan(&Scene { object: vec![[0.0, 0.0], [f64::NAN, 0.0], [0.0, 1.0]], ..Default::default() }, &g, &p).unwrap_err(),
            PlanError::NotFinite
        );
        assert!(matches!(
            plan(&Scene { object: vec![[0.0, 0.0], [1e-5, 0.0], [0.0, 1e-5]], ..Default::default() }, &g, &p),
            Err(PlanError::NoArea(_))
        ));
        assert!(plan(&Scene { object: rect([0.0, 0.0], 0.05, 0.02, 0.0), ..Default::default() }, &Gripper { margin: 0.03, ..g }, &p).is_err());
    }
}
