//! Hand-tool recognition (issue 6), after the paper on grasping-region extraction for hand tools.
//!
//! * [`preprocess`]: the object's mask cleaned by an area opening (components under `min_area_px` removed),
//!   the grey image cropped to the object, turned so its principal axis is horizontal (pointed toward the
//!   third moment, mirrored likewise: Pincer's addition, so the test angles look like the training ones),
//!   background zeroed, resized into 500x200 with one scale (centred; Pincer's change: stretching a thin
//!   tool to the full height amplified rasterisation noise).
//! * [`Model`]: PCA to 200 components (exact, of the training images in their four flips: [`pca`]), scaled,
//!   and a backprop MLP 200-100-7 with symmetric sigmoid units ([`mlp`]: mini-batches with momentum), trained
//!   an epoch at a time until converged so the iteration count is known. Size class: the nearest (in log area) of the recognised type's three trained
//!   mean pixel areas at the fixed camera height.
//! * [`grasp_region`]: the paper's rules: grasp point at the centre for the brush, on the ring for the washer
//!   (the filled ring, so the grasp lands on metal and not in the hole), at the centroid otherwise; the region
//!   is a rectangle +-30 px along the tool's long axis around it, across the whole tool.
pub mod mlp;
pub mod model;
pub mod pca;

pincer_common::node_config! {
    /// The tool_id node's parameters (`config/tool_id.yaml`).
    pub struct ToolIdConfig {
        /// model.json, mlp.json, pca.bin (launch_scripts/setup trains them)
        model_dir: String = "out/tool_id/model".into(),
        /// pixels inside the outline this close to the board colour are holes (contour's diff_threshold)
        board_distance: f64 = 45.0,
        /// classify at most this often, by frame stamps (0 = every frame: about 40 ms of CPU each)
        max_rate_hz: f64 = 0.0,
        /// period of the /diagnostics status, wall s
        diagnostics_period_s: f64 = 1.0,
        /// the camera's frame rate in sim time, Hz (config/scene.yaml): frames missed are counted against it
        camera_hz: f64 = pincer_common::scene::Scene::defaults().camera_hz,
    }
}

impl ToolIdConfig {
    /// Parameters fixed at start-up: the model (loaded at start-up) and the node's rates. `board_distance` and
    /// `max_rate_hz` may be set while the node runs and apply from the next frame.
    pub const READ_ONLY: [&'static str; 3] = ["model_dir", "diagnostics_period_s", "camera_hz"];
}

impl pincer_common::config::Validate for ToolIdConfig {
    fn validate(&self) -> Result<(), String> {
        pincer_common::config::non_negative(&[("max_rate_hz", self.max_rate_hz)])?;
        pincer_common::config::positive(&[
            ("board_distance", self.board_distance),
            ("diagnostics_period_s", self.diagnostics_period_s),
            ("camera_hz", self.camera_hz),
        ])
    }
}

use grasp_point::features::{frame_of_points, ObjectFrame};
use opencv::core::{self, Mat, Rect, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;

pub const TOOLS: [&str; 7] = ["brush", "hex_key", "open_end_wrench", "combination_wrench", "nail", "washer", "screwdriver"];
pub const SIZES: [&str; 3] = ["small", "medium", "large"];
pub const OUT_W: i32 = 500;
pub const OUT_H: i32 = 200;

/// The contour node's filled outline minus the pixels that look like the board (within `threshold` of its
/// B,G,R model): a washer's hole shows the board, and must not count as metal.
pub fn refine_mask(bgr: &Mat, filled: &Mat, board_bgr: [f64; 3], threshold: f64) -> opencv::Result<Mat> {
    let mut out = filled.try_clone()?;
    let t2 = threshold * threshold;
    for y in 0..bgr.rows() {
        let px = bgr.at_row::<core::Vec3b>(y)?.to_vec();
        let o = out.at_row_mut::<u8>(y)?;
        for x in 0..o.len() {
            if o[x] == 0 {
                continue;
            }
            let d: f64 = (0..3).map(|c| (px[x][c] as f64 - board_bgr[c]).powi(2)).sum();
            if d < t2 {
                o[x] = 0;
            }
        }
    }
    Ok(out)
}

/// The cleaned mask (area opening) and the object's frame, or None when nothing is left.
pub fn clean_mask(mask: &Mat, min_area_px: i32) -> opencv::Result<Option<(Mat, ObjectFrame, f64)>> {
    let mut labels = Mat::default();
    let mut stats = Mat::default();
    let mut cents = Mat::default();
    let n = imgproc::connected_components_with_stats(mask, &mut labels, &mut stats, &mut cents, 8, core::CV_32S)?;
    let mut keep = vec![false; n as usize];
    for i in 1..n {
        keep[i as usize] = *stats.at_2d::<i32>(i, imgproc::CC_STAT_AREA)? >= min_area_px;
    }
    let mut out = Mat::new_rows_cols_with_default(mask.rows(), mask.cols(), core::CV_8UC1, Scalar::all(0.0))?;
    let mut pts = Vec::new();
    for y in 0..mask.rows() {
        let l = labels.at_row::<i32>(y)?.to_vec();
        let o = out.at_row_mut::<u8>(y)?;
        for x in 0..mask.cols() as usize {
            if l[x] > 0 && keep[l[x] as usize] {
                o[x] = 255;
                pts.push((x as f64, y as f64));
            }
        }
    }
    Ok(frame_of_points(&pts).map(|f| (out, f, pts.len() as f64)))
}

/// The 500x200 grey tool image (CV_8UC1) the classifier sees; also the cleaned mask, frame and area.
pub fn preprocess(bgr: &Mat, mask: &Mat, min_area_px: i32) -> opencv::Result<Option<(Mat, Mat, ObjectFrame, f64)>> {
    let Some((clean, f, area)) = clean_mask(mask, min_area_px)? else { return Ok(None) };
    let mut grey = Mat::default();
    if bgr.channels() == 1 {
        grey = bgr.try_clone()?;
    } else {
        imgproc::cvt_color(bgr, &mut grey, imgproc::COLOR_BGR2GRAY, 0)?;
    }
    let mut masked = Mat::new_rows_cols_with_default(grey.rows(), grey.cols(), core::CV_8UC1, Scalar::all(0.0))?;
    grey.copy_to_masked(&mut masked, &clean)?;
    // rotate about the centre so the axis points along +u and the normal along +v (a reflection when needed)
    let (a, nrm) = (f.axis, f.normal);
    let side = ((grey.cols().pow(2) + grey.rows().pow(2)) as f64).sqrt().ceil() as i32;
    let c = (side as f64 / 2.0, side as f64 / 2.0);
    // x' = R (x - centre) + c, R rows: axis, normal (det -1 is a mirror)
    let m = Mat::from_slice_2d(&[
        [a.0, a.1, c.0 - (a.0 * f.centre.0 + a.1 * f.centre.1)],
        [nrm.0, nrm.1, c.1 - (nrm.0 * f.centre.0 + nrm.1 * f.centre.1)],
    ])?;
    let mut turned = Mat::default();
    imgproc::warp_affine(&masked, &mut turned, &m, Size::new(side, side), imgproc::INTER_LINEAR, core::BORDER_CONSTANT, Scalar::all(0.0))?;
    let mut tmask = Mat::default();
    imgproc::warp_affine(&clean, &mut tmask, &m, Size::new(side, side), imgproc::INTER_NEAREST, core::BORDER_CONSTANT, Scalar::all(0.0))?;
    let bb = imgproc::bounding_rect(&tmask)?;
    if bb.width < 2 || bb.height < 2 {
        return Ok(None);
    }
    // fit into 500x200 with one scale (centred, black margins): stretching a 5 px thin nail to 200 px would
    // turn single-pixel rasterisation differences into stripes tens of pixels wide
    let crop = Mat::roi(&turned, bb)?;
    let k = (OUT_W as f64 / bb.width as f64).min(OUT_H as f64 / bb.height as f64);
    let (w, h) = (((bb.width as f64 * k).round() as i32).clamp(1, OUT_W), ((bb.height as f64 * k).round() as i32).clamp(1, OUT_H));
    let mut fit = Mat::default();
    imgproc::resize(&crop, &mut fit, Size::new(w, h), 0.0, 0.0, if k < 1.0 { imgproc::INTER_AREA } else { imgproc::INTER_LINEAR })?;
    let mut out = Mat::new_rows_cols_with_default(OUT_H, OUT_W, core::CV_8UC1, Scalar::all(0.0))?;
    fit.copy_to(&mut Mat::roi_mut(&mut out, Rect::new((OUT_W - w) / 2, (OUT_H - h) / 2, w, h))?)?;
    Ok(Some((out, clean, f, area)))
}

/// Grasp point and region (4 corners, image pixels) for a recognised tool.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspRegion {
    pub point: (f64, f64),
    pub corners: [(f64, f64); 4],
    pub angle: f64,
    pub rule: &'static str,
}

/// The paper's rules, on the cleaned mask and its frame.
pub fn grasp_region(tool: &str, mask: &Mat, f: &ObjectFrame, half_band_px: f64) -> opencv::Result<GraspRegion> {
    let mut nz = core::Vector::<core::Point>::new();
    core::find_non_zero(mask, &mut nz)?;
    let rect = imgproc::min_area_rect(&nz)?;
    let (point, rule) = match tool {
        "brush" => ((rect.center.x as f64, rect.center.y as f64), "centre"),
        "washer" => (ring_point(mask, (rect.center.x as f64, rect.center.y as f64), f.axis)?, "ring"),
        _ => (f.centre, "centroid"),
    };
    // extent across the axis, at most the whole tool
    let mut lo = f64::MAX;
    let mut hi = f64::MIN;
    for p in nz.iter() {
        let (dx, dy) = (p.x as f64 - point.0, p.y as f64 - point.1);
        let along = dx * f.axis.0 + dy * f.axis.1;
        if along.abs() > half_band_px {
            continue;
        }
        let across = dx * f.normal.0 + dy * f.normal.1;
        lo = lo.min(across);
        hi = hi.max(across);
    }
    if lo > hi {
        lo = -5.0;
        hi = 5.0;
    }
    let (lo, hi) = (lo - 3.0, hi + 3.0);
    let at = |s: f64, t: f64| (point.0 + s * f.axis.0 + t * f.normal.0, point.1 + s * f.axis.1 + t * f.normal.1);
    let corners = [at(-half_band_px, lo), at(half_band_px, lo), at(half_band_px, hi), at(-half_band_px, hi)];
    Ok(GraspRegion { point, corners, angle: f.axis.1.atan2(f.axis.0), rule })
}

/// On a ring: from the centre outward along `dir`, the middle of the first run of object pixels (metal).
fn ring_point(mask: &Mat, centre: (f64, f64), dir: (f64, f64)) -> opencv::Result<(f64, f64)> {
    let (mut first, mut last) = (None, None);
    for k in 0..400 {
        let (x, y) = ((centre.0 + k as f64 * dir.0).round() as i32, (centre.1 + k as f64 * dir.1).round() as i32);
        if x < 0 || y < 0 || x >= mask.cols() || y >= mask.rows() {
            break;
        }
        let on = *mask.at_2d::<u8>(y, x)? != 0;
        if on && first.is_none() {
            first = Some(k);
        }
        if on {
            last = Some(k);
        }
        if !on && first.is_some() {
            break;
        }
    }
    let k = match (first, last) {
        (Some(a), Some(b)) => (a + b) as f64 / 2.0,
        _ => 0.0,
    };
    Ok((centre.0 + k * dir.0, centre.1 + k * dir.1))
}

/// Does the polygon contain the point (even-odd rule)?
pub fn in_polygon(c: &[(f64, f64); 4], p: (f64, f64)) -> bool {
    let mut inside = false;
    let mut j = 3;
    for i in 0..4 {
        let (xi, yi) = c[i];
        let (xj, yj) = c[j];
        if ((yi > p.1) != (yj > p.1)) && (p.0 < (xj - xi) * (p.1 - yi) / (yj - yi) + xi) {
            inside = !inside;
        }
        j = i;
    }
    inside
}

pub fn draw_region(img: &mut Mat, r: &GraspRegion) -> opencv::Result<()> {
    let pts: core::Vector<core::Point> = r.corners.iter().map(|&(x, y)| core::Point::new(x.round() as i32, y.round() as i32)).collect();
    let polys: core::Vector<core::Vector<core::Point>> = std::iter::once(pts).collect();
    imgproc::polylines(img, &polys, true, Scalar::new(0.0, 0.0, 255.0, 0.0), 2, imgproc::LINE_AA, 0)?;
    imgproc::draw_marker(
        img,
        core::Point::new(r.point.0.round() as i32, r.point.1.round() as i32),
        Scalar::new(0.0, 0.0, 255.0, 0.0),
        imgproc::MARKER_CROSS,
        10,
        1,
        imgproc::LINE_8,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bar(len: i32, wid: i32, angle_deg: f32) -> Mat {
        let mut m = Mat::new_rows_cols_with_default(400, 640, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        contour::fill_rot_rect(&mut m, (320.0, 200.0), (len as f32, wid as f32), angle_deg, (255, 255, 255)).unwrap();
        let mut g = Mat::default();
        if m.channels() == 3 {
            imgproc::cvt_color(&m, &mut g, imgproc::COLOR_BGR2GRAY, 0).unwrap();
        } else {
            g = m;
        }
        g
    }

    #[test]
    fn area_opening_removes_specks_and_keeps_the_tool() {
        let mut m = bar(200, 20, 30.0);
        imgproc::circle(&mut m, core::Point::new(50, 50), 2, Scalar::all(255.0), -1, imgproc::LINE_8, 0).unwrap();
        let (clean, f, area) = clean_mask(&m, 50).unwrap().unwrap();
        assert!((area - 4000.0).abs() < 500.0, "{area}"); // boundary pixels of the rotated bar count too
        assert_eq!(*clean.at_2d::<u8>(50, 50).unwrap(), 0);
        assert!((f.centre.0 - 320.0).abs() < 1.0 && (f.centre.1 - 200.0).abs() < 1.0);
    }

    #[test]
    fn a_turned_tool_preprocesses_to_the_same_image() {
        // an asymmetric "hammer": bar plus a head at one end, at 0 and at 45 degrees
        let draw = |deg: f64| {
            let mut m = Mat::new_rows_cols_with_default(400, 640, core::CV_8UC1, Scalar::all(0.0)).unwrap();
            let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
            let pts = |x0: f64, x1: f64, y0: f64, y1: f64| -> core::Vector<core::Point> {
                [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
                    .iter()
                    .map(|&(x, y)| core::Point::new((320.0 + c * x - s * y).round() as i32, (200.0 + s * x + c * y).round() as i32))
                    .collect()
            };
            let polys: core::Vector<core::Vector<core::Point>> =
                vec![pts(-100.0, 100.0, -8.0, 8.0), pts(70.0, 100.0, -25.0, 25.0)].into_iter().collect();
            imgproc::fill_poly(&mut m, &polys, Scalar::all(200.0), imgproc::LINE_8, 0, core::Point::new(0, 0)).unwrap();
            m
        };
        let (a, b) = (draw(0.0), draw(45.0));
        let mut mask_a = Mat::default();
        let mut mask_b = Mat::default();
        imgproc::threshold(&a, &mut mask_a, 0.0, 255.0, imgproc::THRESH_BINARY).unwrap();
        imgproc::threshold(&b, &mut mask_b, 0.0, 255.0, imgproc::THRESH_BINARY).unwrap();
        let pa = preprocess(&a, &mask_a, 50).unwrap().unwrap().0;
        let pb = preprocess(&b, &mask_b, 50).unwrap().unwrap().0;
        assert_eq!((pa.cols(), pa.rows()), (500, 200));
        let mut d = Mat::default();
        core::absdiff(&pa, &pb, &mut d).unwrap();
        let mean = core::mean(&d, &core::no_array()).unwrap()[0];
        assert!(mean < 12.0, "mean difference {mean} grey levels");
    }

    #[test]
    fn grasp_rules_centre_centroid_and_ring() {
        // a washer: ring radius 20..40 px
        let mut m = Mat::new_rows_cols_with_default(400, 640, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        imgproc::circle(&mut m, core::Point::new(300, 200), 40, Scalar::all(255.0), -1, imgproc::LINE_8, 0).unwrap();
        imgproc::circle(&mut m, core::Point::new(300, 200), 20, Scalar::all(0.0), -1, imgproc::LINE_8, 0).unwrap();
        let (clean, f, _) = clean_mask(&m, 10).unwrap().unwrap();
        let r = grasp_region("washer", &clean, &f, 30.0).unwrap();
        let d = (r.point.0 - 300.0).hypot(r.point.1 - 200.0);
        assert!((d - 30.0).abs() < 2.0, "ring point {d} px from the centre");
        assert!(*clean.at_2d::<u8>(r.point.1.round() as i32, r.point.0.round() as i32).unwrap() != 0, "on metal");
        // a bar: centroid, band +-30 px along it
        let (clean, f, _) = clean_mask(&bar(200, 20, 0.0), 10).unwrap().unwrap();
        let r = grasp_region("nail", &clean, &f, 30.0).unwrap();
        assert!((r.point.0 - 320.0).abs() < 1.0 && r.rule == "centroid");
        let xs: Vec<f64> = r.corners.iter().map(|c| c.0).collect();
        assert!((xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min) - 60.0).abs() < 1e-6);
        assert!(in_polygon(&r.corners, (320.0, 200.0)) && !in_polygon(&r.corners, (360.0, 200.0)));
    }
}
