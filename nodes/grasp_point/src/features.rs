//! Shape-context features of image patches, as Bohg and Kragic (and the Baxter project) used them.
//!
//! * Edges: Canny inside the object's bounding box (plus a margin), on each colour channel, combined.
//! * Samples: `samples` (300) edge pixels, taken evenly along the raster-ordered edge list (deterministic).
//! * Patches: the object's bounding box cut into 10x10 px cells; a cell is a candidate when at least
//!   `min_object_fraction` of it is object. Its descriptor is centred on the centroid of its object pixels.
//! * Descriptor: for each of 3 scales, a 4 angle x 5 log-radius histogram of the samples around the centre,
//!   concatenated to 60 values. Radius bins are [0, R/16), [R/16, R/8), [R/8, R/4), [R/4, R/2), [R/2, R];
//!   samples beyond R are not counted. Counts are divided by the number of samples.
//!
//! Choices the description leaves open, made for invariance (documented in the README):
//! * R of each scale is a fraction (`scale_fractions`, default 0.15, 0.4, 1.0) of the object's length along its
//!   principal axis, so the descriptor does not change with camera height;
//! * angles are measured in the object's own frame: from its principal axis (second moments of the mask)
//!   toward its normal, both pointed from the patch toward the object's centre, so the descriptor does not
//!   change with yaw, and mirror-image patches of a symmetric object look alike.
//!
//! Descriptor variants measured and rejected (radial angles for compact objects, angle bins centred on the
//! axes, scales in metres) are in docs/history.md.
//!
//! [`is_compact`] tells which of the ground truth's two rules an object's footprint falls under; the classifier
//! keeps one model per rule (model.rs, `Classifier`).
use opencv::core::{self, Mat, Rect};
use opencv::imgproc;
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

pub const PATCH_PX: i32 = 10;
pub const ANGLE_BINS: usize = 4;
pub const RADIUS_BINS: usize = 5;
pub const SCALES: usize = 3;
pub const FEATURE_LEN: usize = ANGLE_BINS * RADIUS_BINS * SCALES;
/// Bumped whenever the descriptor changes: saved models record it and refuse a mismatch.
pub const FEATURE_VERSION: u32 = 1;

pub type Feature = [f32; FEATURE_LEN];

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FeatureParams {
    pub canny_low: f64,
    pub canny_high: f64,
    pub samples: usize,
    pub scale_fractions: [f64; SCALES],
    pub margin_px: i32,
    pub min_object_fraction: f64,
}

impl Default for FeatureParams {
    fn default() -> Self {
        FeatureParams { canny_low: 40.0, canny_high: 120.0, samples: 300, scale_fractions: [0.15, 0.4, 1.0], margin_px: 6, min_object_fraction: 0.25 }
    }
}

impl FeatureParams {
    /// R of each scale in pixels, for an object `length_px` long.
    pub fn radii(&self, length_px: f64) -> [f64; SCALES] {
        self.scale_fractions.map(|f| f * length_px)
    }

    pub fn validate(&self) -> Result<(), String> {
        if self.samples < 10 {
            return Err(format!("samples must be >= 10, got {}", self.samples));
        }
        if !(self.canny_low > 0.0 && self.canny_high > self.canny_low) {
            return Err("need 0 < canny_low < canny_high".into());
        }
        if self.scale_fractions.iter().any(|f| !(*f > 0.0 && f.is_finite())) {
            return Err("scale_fractions must be > 0".into());
        }
        if !(0.0..=1.0).contains(&self.min_object_fraction) {
            return Err("min_object_fraction must be in [0, 1]".into());
        }
        if self.margin_px < 0 {
            return Err("margin_px must be >= 0".into());
        }
        Ok(())
    }
}

/// The object's frame in the image: centre, unit principal axis and the unit normal (both signed by the
/// third moment), extents along the axis (length) and the normal (width).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectFrame {
    pub centre: (f64, f64),
    pub axis: (f64, f64),
    pub normal: (f64, f64),
    pub length: f64,
    pub width: f64,
}

/// The ground truth's own threshold between its two grasp-region rules (`grasp_region` in
/// urdf/generate_objects.py): a footprint whose long side is under this many times its short side is compact (a
/// disc about its centre), any other elongated (a band across its long axis).
pub const COMPACT_RATIO: f64 = 1.4;

/// Whether an object's mask is a compact footprint: its extents along its principal axes within
/// [`COMPACT_RATIO`]. The compact-footprint classifier scores such objects (model.rs, `Classifier`).
pub fn is_compact(f: &ObjectFrame) -> bool {
    f.length < COMPACT_RATIO * f.width
}

/// Frame of the pixels of `mask` (non-zero) inside `roi`.
pub fn object_frame(mask: &Mat, roi: Rect) -> opencv::Result<Option<ObjectFrame>> {
    let mut pts = Vec::new();
    for y in roi.y..roi.y + roi.height {
        let row = mask.at_row::<u8>(y)?;
        for x in roi.x..roi.x + roi.width {
            if row[x as usize] != 0 {
                pts.push((x as f64, y as f64));
            }
        }
    }
    Ok(frame_of_points(&pts))
}

pub fn frame_of_points(pts: &[(f64, f64)]) -> Option<ObjectFrame> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (mx, my) = (mx / n, my / n);
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p.0 - mx, p.1 - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    let th = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let mut axis = (th.cos(), th.sin());
    let mut normal = (-axis.1, axis.0);
    let (mut s3a, mut s3n, mut lo, mut hi, mut nlo, mut nhi) = (0.0, 0.0, f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in pts {
        let (dx, dy) = (p.0 - mx, p.1 - my);
        let a = dx * axis.0 + dy * axis.1;
        let b = dx * normal.0 + dy * normal.1;
        s3a += a * a * a;
        s3n += b * b * b;
        lo = lo.min(a);
        hi = hi.max(a);
        nlo = nlo.min(b);
        nhi = nhi.max(b);
    }
    if s3a < 0.0 {
        axis = (-axis.0, -axis.1);
    }
    if s3n < 0.0 {
        normal = (-normal.0, -normal.1);
    }
    Some(ObjectFrame { centre: (mx, my), axis, normal, length: (hi - lo + 1.0).max(1.0), width: (nhi - nlo + 1.0).max(1.0) })
}

/// The axes a patch at `at` measures angles in: the object's principal axis and its normal, each pointed from
/// the patch toward the object's centre (kept as they are within 1 px of it), so that mirror-image patches
/// (about either of the object's axes) get the same descriptor.
pub fn patch_frame(f: &ObjectFrame, at: (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let (dx, dy) = (f.centre.0 - at.0, f.centre.1 - at.1);
    let flip = |a: (f64, f64)| {
        let d = dx * a.0 + dy * a.1;
        if d < -1.0 {
            (-a.0, -a.1)
        } else {
            a
        }
    };
    (flip(f.axis), flip(f.normal))
}

/// Edge pixels of `img` inside `roi`, in raster order, image coordinates: Canny on each channel, combined
/// (an object as bright as the board in grey, such as the dark-grey stapler on the blue board, still has edges).
pub fn edge_points(img: &Mat, roi: Rect, p: &FeatureParams) -> opencv::Result<Vec<(f32, f32)>> {
    let sub = Mat::roi(img, roi)?;
    let mut edges = Mat::default();
    if sub.channels() == 1 {
        imgproc::canny(&sub, &mut edges, p.canny_low, p.canny_high, 3, true)?;
    } else {
        let mut planes = core::Vector::<Mat>::new();
        core::split(&sub, &mut planes)?;
        for (i, plane) in planes.iter().enumerate() {
            let mut e = Mat::default();
            imgproc::canny(&plane, &mut e, p.canny_low, p.canny_high, 3, true)?;
            if i == 0 {
                edges = e
            } else {
                let mut o = Mat::default();
                core::bitwise_or(&edges, &e, &mut o, &core::no_array())?;
                edges = o
            }
        }
    }
    let mut out = Vec::new();
    for y in 0..edges.rows() {
        let row = edges.at_row::<u8>(y)?;
        for (x, &e) in row.iter().enumerate() {
            if e != 0 {
                out.push(((roi.x + x as i32) as f32, (roi.y + y) as f32));
            }
        }
    }
    Ok(out)
}

/// `n` points taken evenly along `points` (all of them if there are fewer).
pub fn sample_evenly(points: &[(f32, f32)], n: usize) -> Vec<(f32, f32)> {
    if points.len() <= n {
        return points.to_vec();
    }
    (0..n).map(|i| points[i * points.len() / n]).collect()
}

/// The 60-value descriptor of `samples` around `centre`, angles from `axis` toward `normal`, outer radii `radii`;
/// the angle bins are bounded by the axes (bin 0 is 0..90 degrees).
pub fn shape_context(samples: &[(f32, f32)], centre: (f64, f64), axis: (f64, f64), normal: (f64, f64), radii: [f64; SCALES]) -> Feature {
    let mut h = [0f32; FEATURE_LEN];
    if samples.is_empty() {
        return h;
    }
    let w = 1.0 / samples.len() as f32;
    let sector = std::f64::consts::FRAC_PI_2;
    for &(x, y) in samples {
        let (dx, dy) = (x as f64 - centre.0, y as f64 - centre.1);
        let a = dx * axis.0 + dy * axis.1;
        let b = dx * normal.0 + dy * normal.1;
        let r = a.hypot(b);
        let th = b.atan2(a).rem_euclid(std::f64::consts::TAU);
        let ab = ((th / sector) as usize).min(ANGLE_BINS - 1);
        for (s, &rmax) in radii.iter().enumerate() {
            if r > rmax {
                continue;
            }
            let rb = if r <= 0.0 { 0 } else { ((r / rmax).log2().floor() as i64 + RADIUS_BINS as i64).clamp(0, RADIUS_BINS as i64 - 1) as usize };
            h[s * ANGLE_BINS * RADIUS_BINS + rb * ANGLE_BINS + ab] += w;
        }
    }
    h
}

/// A candidate patch: its cell (top-left, 10x10), the centroid of its object pixels and how many there are.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Patch {
    pub x: i32,
    pub y: i32,
    pub u: f64,
    pub v: f64,
    pub object_px: u32,
}

/// Cells of the bounding box `bbox` holding enough object pixels of `mask`.
pub fn patches(mask: &Mat, bbox: Rect, p: &FeatureParams) -> opencv::Result<Vec<Patch>> {
    let min_px = (p.min_object_fraction * (PATCH_PX * PATCH_PX) as f64).ceil().max(1.0) as u32;
    let mut out = Vec::new();
    let mut y0 = bbox.y;
    while y0 < bbox.y + bbox.height {
        let mut x0 = bbox.x;
        while x0 < bbox.x + bbox.width {
            let (mut n, mut su, mut sv) = (0u32, 0.0, 0.0);
            for y in y0..(y0 + PATCH_PX).min(mask.rows()) {
                let row = mask.at_row::<u8>(y)?;
                for x in x0..(x0 + PATCH_PX).min(mask.cols()) {
                    if row[x as usize] != 0 {
                        n += 1;
                        su += x as f64;
                        sv += y as f64;
                    }
                }
            }
            if n >= min_px {
                out.push(Patch { x: x0, y: y0, u: su / n as f64, v: sv / n as f64, object_px: n });
            }
            x0 += PATCH_PX;
        }
        y0 += PATCH_PX;
    }
    Ok(out)
}

/// Candidate patches of the object in `mask` (CV_8UC1, non-zero = object) and their descriptors, from the
/// BGR (or grey) image `img`. Empty when the mask holds no object.
pub fn describe(img: &Mat, mask: &Mat, p: &FeatureParams) -> opencv::Result<(Vec<Patch>, Vec<Feature>, Option<ObjectFrame>)> {
    let bbox = imgproc::bounding_rect(mask)?;
    if bbox.width == 0 || bbox.height == 0 {
        return Ok((vec![], vec![], None));
    }
    let Some(frame) = object_frame(mask, bbox)? else { return Ok((vec![], vec![], None)) };
    let m = p.margin_px;
    let roi = Rect::new((bbox.x - m).max(0), (bbox.y - m).max(0), 0, 0);
    let roi = Rect::new(
        roi.x,
        roi.y,
        ((bbox.x + bbox.width + m).min(img.cols()) - roi.x).max(1),
        ((bbox.y + bbox.height + m).min(img.rows()) - roi.y).max(1),
    );
    let samples = sample_evenly(&edge_points(img, roi, p)?, p.samples);
    let radii = p.radii(frame.length);
    let cells = patches(mask, bbox, p)?;
    let feats = cells
        .iter()
        .map(|c| {
            let (axis, normal) = patch_frame(&frame, (c.u, c.v));
            shape_context(&samples, (c.u, c.v), axis, normal, radii)
        })
        .collect();
    Ok((cells, feats, Some(frame)))
}

/// A filled object mask from a contour (the contour node's polygon).
pub fn mask_from_contour(width: i32, height: i32, contour: &[(i32, i32)]) -> opencv::Result<Mat> {
    let mut mask = Mat::new_rows_cols_with_default(height, width, core::CV_8UC1, core::Scalar::all(0.0))?;
    if contour.len() >= 3 {
        let pts: core::Vector<core::Point> = contour.iter().map(|&(x, y)| core::Point::new(x, y)).collect();
        let polys: core::Vector<core::Vector<core::Point>> = std::iter::once(pts).collect();
        imgproc::fill_poly(&mut mask, &polys, core::Scalar::all(255.0), imgproc::LINE_8, 0, core::Point::new(0, 0))?;
    }
    Ok(mask)
}

#[cfg(test)]
mod tests {
    use super::*;

    const AX: (f64, f64) = (1.0, 0.0);
    const NO: (f64, f64) = (0.0, 1.0);

    fn idx(scale: usize, rb: usize, ab: usize) -> usize {
        scale * 20 + rb * 4 + ab
    }

    #[test]
    fn one_point_lands_in_its_angle_and_radius_bin_at_every_scale_that_reaches_it() {
        // a point 10 px right of the centre and slightly below (+v): angle ~0 -> bin 0
        let h = shape_context(&[(110.0, 100.5)], (100.0, 100.0), AX, NO, [8.0, 20.0, 160.0]);
        // scale 0 (R = 8): beyond R, not counted
        assert!(h[0..20].iter().all(|&x| x == 0.0));
        // scale 1 (R = 20): r/R = 0.5 -> bin 4 ([R/2, R])
        assert_eq!(h[idx(1, 4, 0)], 1.0);
        // scale 2 (R = 160): r/R = 1/16 -> bin 1 ([R/16, R/8))
        assert_eq!(h[idx(2, 1, 0)], 1.0);
        assert_eq!(h.iter().sum::<f32>(), 2.0);
    }

    #[test]
    fn four_points_on_a_cross_fill_the_four_angle_bins() {
        // image axes: +u (0), +v (pi/2, bin 1), -u (bin 2), -v (bin 3); nudged into each sector's interior
        let c = (50.0, 50.0);
        let pts = [(60.0, 50.5), (49.5, 60.0), (40.0, 49.5), (50.5, 40.0)];
        let h = shape_context(&pts, c, AX, NO, [100.0; 3]);
        for ab in 0..4 {
            assert_eq!(h[idx(0, 1, ab)], 0.25, "angle bin {ab}: {:?}", &h[0..20]);
        } // r/R = 0.1: [R/16, R/8)
    }

    #[test]
    fn radius_bins_are_log_spaced_octaves() {
        let r = 160.0;
        for (dist, bin) in [(5.0, 0), (9.9, 0), (10.0, 1), (19.9, 1), (20.0, 2), (40.0, 3), (80.0, 4), (159.0, 4)] {
            let h = shape_context(&[(dist as f32, 0.25)], (0.0, 0.0), AX, NO, [r; 3]);
            assert_eq!(h[idx(0, bin, 0)], 1.0, "distance {dist} -> bin {bin}: {:?}", &h[0..20]);
        }
        let h = shape_context(&[(160.5, 0.0)], (0.0, 0.0), AX, NO, [r; 3]);
        assert_eq!(h.iter().sum::<f32>(), 0.0, "beyond R is not counted");
    }

    #[test]
    fn the_object_frame_makes_the_descriptor_rotation_invariant() {
        // an L-shaped point set and the same set turned by 70 degrees about an arbitrary point
        let mut pts = vec![];
        for i in 0..60 {
            pts.push((i as f64, 0.0));
        }
        for j in 1..20 {
            pts.push((0.0, j as f64));
            pts.push((1.0, j as f64));
        }
        let (c, s) = (70f64.to_radians().cos(), 70f64.to_radians().sin());
        let turned: Vec<(f64, f64)> = pts.iter().map(|&(x, y)| (300.0 + c * x - s * y, 200.0 + s * x + c * y)).collect();
        let (f0, f1) = (frame_of_points(&pts).unwrap(), frame_of_points(&turned).unwrap());
        assert!((f0.length - f1.length).abs() < 1e-6);
        let as32 = |v: &[(f64, f64)]| v.iter().map(|&(x, y)| (x as f32, y as f32)).collect::<Vec<_>>();
        let probe =
            |f: &ObjectFrame, p: (f64, f64)| shape_context(&as32(if p.0 > 250.0 { &turned } else { &pts }), p, f.axis, f.normal, [10.0, 30.0, 80.0]);
        let p0 = (10.0, 3.0);
        let p1 = (300.0 + c * p0.0 - s * p0.1, 200.0 + s * p0.0 + c * p0.1);
        let (h0, h1) = (probe(&f0, p0), probe(&f1, p1));
        let diff: f32 = h0.iter().zip(&h1).map(|(a, b)| (a - b).abs()).sum();
        assert!(diff < 0.05, "descriptors differ by {diff}");
    }

    #[test]
    fn mirror_image_patches_get_the_same_descriptor() {
        let mut img = Mat::new_rows_cols_with_default(200, 300, core::CV_8UC1, core::Scalar::all(40.0)).unwrap();
        let mut mask = Mat::new_rows_cols_with_default(200, 300, core::CV_8UC1, core::Scalar::all(0.0)).unwrap();
        for m in [&mut img, &mut mask] {
            imgproc::rectangle(m, Rect::new(50, 90, 200, 20), core::Scalar::all(255.0), -1, imgproc::LINE_8, 0).unwrap();
        }
        let (cells, feats, _) = describe(&img, &mask, &FeatureParams::default()).unwrap();
        // cell 0 (left end, top row) and cell 19 (right end, top row) mirror each other about the bar's middle
        assert_eq!((cells[0].y, cells[19].y), (90, 90));
        let diff: f32 = feats[0].iter().zip(&feats[19]).map(|(a, b)| (a - b).abs()).sum();
        assert!(diff < 0.1, "left and right ends differ by {diff}"); // edge pixels are not exactly mirror-placed
                                                                     // and an end differs from the middle
        let mid: f32 = feats[0].iter().zip(&feats[9]).map(|(a, b)| (a - b).abs()).sum();
        assert!(mid > 0.5, "end and middle differ by only {mid}");
    }

    #[test]
    fn sampling_is_even_and_deterministic() {
        let pts: Vec<(f32, f32)> = (0..1000).map(|i| (i as f32, 0.0)).collect();
        let s = sample_evenly(&pts, 300);
        assert_eq!(s.len(), 300);
        assert_eq!(s[0], (0.0, 0.0));
        assert_eq!(s[150], (500.0, 0.0));
        assert_eq!(sample_evenly(&pts[..50], 300).len(), 50);
    }

    #[test]
    fn a_footprint_is_compact_under_the_ground_truths_ratio() {
        let rect = |w: i32, h: i32| -> ObjectFrame {
            let pts: Vec<(f64, f64)> = (0..w).flat_map(|x| (0..h).map(move |y| (x as f64, y as f64))).collect();
            frame_of_points(&pts).unwrap()
        };
        assert!(is_compact(&rect(40, 40)));
        assert!(is_compact(&rect(55, 40)), "1.375");
        assert!(!is_compact(&rect(57, 40)), "1.425");
        assert!(!is_compact(&rect(200, 20)));
        assert!(is_compact(&rect(40, 55)), "either way round");
    }

    #[test]
    fn a_drawn_bar_gives_patches_edges_and_full_histograms() {
        let mut img = Mat::new_rows_cols_with_default(200, 300, core::CV_8UC1, core::Scalar::all(40.0)).unwrap();
        imgproc::rectangle(&mut img, Rect::new(50, 90, 200, 20), core::Scalar::all(220.0), -1, imgproc::LINE_8, 0).unwrap();
        let mut mask = Mat::new_rows_cols_with_default(200, 300, core::CV_8UC1, core::Scalar::all(0.0)).unwrap();
        imgproc::rectangle(&mut mask, Rect::new(50, 90, 200, 20), core::Scalar::all(255.0), -1, imgproc::LINE_8, 0).unwrap();
        let p = FeatureParams::default();
        let (cells, feats, frame) = describe(&img, &mask, &p).unwrap();
        assert_eq!(cells.len(), 20 * 2, "a 200x20 bar is 20x2 full cells");
        let f = frame.unwrap();
        assert!((f.length - 200.0).abs() < 1.0 && f.axis.0.abs() > 0.999);
        // at the largest scale (R = the bar's length) every sample is within reach of every patch
        for h in &feats {
            assert!((h[40..60].iter().sum::<f32>() - 1.0).abs() < 1e-4);
        }
        // mirror cells about the bar's middle see mirrored histograms: same totals per radius
        let (a, b) = (&feats[0], &feats[19]);
        let tot = |h: &Feature, s: usize| h[s * 20..s * 20 + 20].iter().sum::<f32>();
        assert!((tot(a, 1) - tot(b, 1)).abs() < 0.02);
    }
}
