//! SIFT re-tracking of the grasp patch: the keypoints of a window around the grasp pixel (on the object) are
//! matched into a later frame (nearest neighbours, channel by channel: SIFT runs on each of B, G and R, since
//! in grey the dark-grey stapler is as bright as the blue board), a rotation + translation is fitted with
//! RANSAC, and the grasp pixel is carried through it. This is how a grasp that knocked the object aside finds
//! it again. The motion model is rigid: grasp_exec looks again from the same camera pose, so the patch keeps
//! its size.
use opencv::core::{self, KeyPoint, Mat, Point2f, Ptr, Scalar, Vector};
use opencv::features2d::{BFMatcher, Feature2DTrait, SIFT};
use opencv::imgproc;
use opencv::prelude::*;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum TrackError {
    #[error("OpenCV: {0}")]
    Cv(#[from] opencv::Error),
    #[error("the patch has only {0} SIFT keypoints (need at least {1})")]
    TooFewKeypoints(usize, usize),
    #[error("only {0} matches pass the ratio test (need at least {1})")]
    TooFewMatches(usize, usize),
    #[error("RANSAC kept {0} inliers (need at least {1})")]
    TooFewInliers(usize, usize),
}

#[derive(Debug, Clone)]
pub struct TrackOptions {
    /// half side of the window around the grasp pixel, px
    pub half_window: i32,
    pub ratio: f32,
    pub min_keypoints: usize,
    pub min_inliers: usize,
    pub ransac_px: f64,
    /// SIFT contrast threshold (OpenCV's default 0.04; Pincer's untextured objects need lower)
    pub contrast: f64,
    /// the object mask is grown by this many px before it limits the patch's keypoints (its outline's corners)
    pub mask_grow: i32,
}

impl Default for TrackOptions {
    fn default() -> Self {
        TrackOptions { half_window: 60, ratio: 0.8, min_keypoints: 4, min_inliers: 4, ransac_px: 4.0, contrast: 0.005, mask_grow: 15 }
    }
}

/// The grasp patch: per colour channel its keypoints (image coordinates of the frame it came from) and
/// descriptors, and the grasp pixel.
pub struct Patch {
    channels: Vec<(Vec<Point2f>, Mat)>,
    pub pixel: (f64, f64),
    opts: TrackOptions,
}

/// Where the patch was found.
#[derive(Debug, Clone)]
pub struct Located {
    pub pixel: (f64, f64),
    /// rotation of the patch, rad (image plane)
    pub angle: f64,
    /// candidate correspondences the rigid motion agrees with
    pub inliers: usize,
    /// candidate correspondences tried (a keypoint's second-nearest neighbour too, when nearly as good)
    pub candidates: usize,
    /// candidates that passed the ratio test on their own
    pub distinctive: usize,
}

fn sift(o: &TrackOptions) -> Result<Ptr<SIFT>, TrackError> {
    Ok(SIFT::create(0, 3, o.contrast, 10.0, 1.6)?)
}

/// The image's channels (one for grey).
fn planes(img: &Mat) -> Result<Vec<Mat>, TrackError> {
    let mut v = Vector::<Mat>::new();
    core::split(img, &mut v)?;
    Ok(v.to_vec())
}

/// Keypoint positions and descriptors of one plane.
fn detect(plane: &Mat, mask: &Mat, o: &TrackOptions) -> Result<(Vec<Point2f>, Mat), TrackError> {
    let (mut kps, mut desc) = (Vector::<KeyPoint>::new(), Mat::default());
    sift(o)?.detect_and_compute(plane, mask, &mut kps, &mut desc, false)?;
    Ok((kps.iter().map(|k| k.pt()).collect(), desc))
}

impl Patch {
    /// Keypoints of `image` (BGR or grey) inside the window around `pixel` and inside `mask` (non-zero = object,
    /// grown by `mask_grow`; an empty Mat means no mask).
    pub fn capture(image: &Mat, mask: &Mat, pixel: (f64, f64), opts: &TrackOptions) -> Result<Patch, TrackError> {
        let mut m = Mat::new_rows_cols_with_default(image.rows(), image.cols(), core::CV_8UC1, Scalar::all(0.0))?;
        let h = opts.half_window;
        let r = core::Rect::new(pixel.0 as i32 - h, pixel.1 as i32 - h, 2 * h, 2 * h) & core::Rect::new(0, 0, image.cols(), image.rows());
        if r.width > 0 && r.height > 0 {
            let mut roi = Mat::roi_mut(&mut m, r)?;
            roi.set_to(&Scalar::all(255.0), &core::no_array())?;
        }
        if !mask.empty() {
            let g = opts.mask_grow.max(0);
            let k = imgproc::get_structuring_element_def(imgproc::MORPH_ELLIPSE, core::Size::new(2 * g + 1, 2 * g + 1))?;
            let (mut grown, mut both) = (Mat::default(), Mat::default());
            imgproc::dilate_def(mask, &mut grown, &k)?;
            core::bitwise_and(&m, &grown, &mut both, &core::no_array())?;
            m = both;
        }
        let channels = planes(image)?.iter().map(|p| detect(p, &m, opts)).collect::<Result<Vec<_>, _>>()?;
        let n: usize = channels.iter().map(|c| c.0.len()).sum();
        if n < opts.min_keypoints {
            return Err(TrackError::TooFewKeypoints(n, opts.min_keypoints));
        }
        Ok(Patch { channels, pixel, opts: opts.clone() })
    }

    pub fn keypoints(&self) -> usize {
        self.channels.iter().map(|c| c.0.len()).sum()
    }

    /// Finds the patch in `image` (optionally only where `mask` is non-zero).
    pub fn locate(&self, image: &Mat, mask: &Mat) -> Result<Located, TrackError> {
        self.locate_on(image, mask, &Mat::default())
    }

    /// As [`Patch::locate`], but only motions that carry the grasp pixel onto `object` (non-zero = the object
    /// as it is now; empty = anywhere) are considered. A nearly symmetric object (the stapler) otherwise lets
    /// RANSAC settle on a motion whose grasp pixel lands beside the object.
    pub fn locate_on(&self, image: &Mat, mask: &Mat, object: &Mat) -> Result<Located, TrackError> {
        let o = &self.opts;
        let planes = planes(image)?;
        if planes.len() != self.channels.len() {
            return Err(TrackError::TooFewMatches(0, o.min_inliers));
        }
        let matcher = BFMatcher::create(core::NORM_L2, false)?;
        // candidate correspondences: each patch keypoint's two nearest neighbours in the frame, the second one
        // only when it is nearly as good (symmetric objects: the true match may be either); RANSAC decides
        let mut pairs: Vec<(Point2f, Point2f)> = vec![];
        let mut distinct = 0usize;
        for ((points, descriptors), plane) in self.channels.iter().zip(&planes) {
            let (pts, desc) = detect(plane, mask, o)?;
            if pts.len() < 2 || points.is_empty() {
                continue;
            }
            let mut knn = Vector::<Vector<core::DMatch>>::new();
            matcher.knn_train_match_def(descriptors, &desc, &mut knn, 2)?;
            for m in knn.iter() {
                if m.len() < 2 {
                    continue;
                }
                let (a, b) = (m.get(0)?, m.get(1)?);
                pairs.push((points[a.query_idx as usize], pts[a.train_idx as usize]));
                if a.distance < o.ratio * b.distance {
                    distinct += 1
                } else {
                    pairs.push((points[b.query_idx as usize], pts[b.train_idx as usize]))
                }
            }
        }
        if pairs.len() < o.min_inliers {
            return Err(TrackError::TooFewMatches(pairs.len(), o.min_inliers));
        }
        let (u, v) = self.pixel;
        let carry = |th: f64, t: (f64, f64)| {
            let (c, s) = (th.cos(), th.sin());
            (c * u - s * v + t.0, s * u + c * v + t.1)
        };
        let on_object = |th: f64, t: (f64, f64)| {
            if object.empty() {
                return true;
            }
            let (x, y) = carry(th, t);
            x >= 0.0 && y >= 0.0 && object.at_2d::<u8>(y as i32, x as i32).map(|m| *m > 0).unwrap_or(false)
        };
        let (rot, t, inliers) = rigid_ransac(&pairs, o.ransac_px, &on_object).ok_or(TrackError::TooFewInliers(0, o.min_inliers))?;
        if inliers < o.min_inliers {
            return Err(TrackError::TooFewInliers(inliers, o.min_inliers));
        }
        Ok(Located { pixel: carry(rot, t), angle: rot, inliers, candidates: pairs.len(), distinctive: distinct })
    }
}

/// The re-tracked pixel moved onto the object's long axis (the line through its minimum-area rectangle's
/// centre along its long side), keeping where along the object it is (clamped to the rectangle). A rigid fit
/// on a handful of outline keypoints places the patch well along the object but can be several px off across
/// it, and the open jaws clear a 36 mm stapler by only 5 mm a side: off the centreline, a finger lands on it.
pub fn onto_long_axis(pixel: (f64, f64), rect: &contour::RotRect) -> (f64, f64) {
    let (c, s) = (rect.angle.cos(), rect.angle.sin());
    let (du, dv) = (pixel.0 - rect.center.0, pixel.1 - rect.center.1);
    let along = (du * c + dv * s).clamp(-rect.long / 2.0, rect.long / 2.0);
    (rect.center.0 + along * c, rect.center.1 + along * s)
}

/// Rotation + translation (the camera looks from the same view before and after, so no scale) that the most
/// correspondences agree with within `tol` px: every pair of correspondences proposes one (deterministic), the
/// best is refined by least squares on its inliers. Only motions that `accept` allows count (the refined one
/// too: if refining leaves what `accept` allows, the unrefined motion is kept). Returns (angle, translation,
/// inliers).
fn rigid_ransac(pairs: &[(Point2f, Point2f)], tol: f64, accept: &dyn Fn(f64, (f64, f64)) -> bool) -> Option<(f64, (f64, f64), usize)> {
    let p = |q: &Point2f| (q.x as f64, q.y as f64);
    let fit = |idx: &[usize]| -> Option<(f64, (f64, f64))> {
        // 2-D Kabsch: centroids, then the angle that best turns one set onto the other
        let n = idx.len() as f64;
        if idx.len() < 2 {
            return None;
        }
        let (mut ax, mut ay, mut bx, mut by) = (0.0, 0.0, 0.0, 0.0);
        for &i in idx {
            let (a, b) = (p(&pairs[i].0), p(&pairs[i].1));
            ax += a.0;
            ay += a.1;
            bx += b.0;
            by += b.1;
        }
        let (ax, ay, bx, by) = (ax / n, ay / n, bx / n, by / n);
        let (mut sxx, mut sxy) = (0.0, 0.0);
        for &i in idx {
            let (a, b) = (p(&pairs[i].0), p(&pairs[i].1));
            let (x1, y1, x2, y2) = (a.0 - ax, a.1 - ay, b.0 - bx, b.1 - by);
            sxx += x1 * x2 + y1 * y2;
            sxy += x1 * y2 - y1 * x2;
        }
        let th = sxy.atan2(sxx);
        let (c, s) = (th.cos(), th.sin());
        Some((th, (bx - (c * ax - s * ay), by - (s * ax + c * ay))))
    };
    let count = |th: f64, t: (f64, f64)| -> Vec<usize> {
        let (c, s) = (th.cos(), th.sin());
        (0..pairs.len())
            .filter(|&i| {
                let (a, b) = (p(&pairs[i].0), p(&pairs[i].1));
                (c * a.0 - s * a.1 + t.0 - b.0).hypot(s * a.0 + c * a.1 + t.1 - b.1) <= tol
            })
            .collect()
    };
    let n = pairs.len();
    let step = ((n * n / 2) / 4000).max(1);
    let mut best: Vec<usize> = vec![];
    let mut best_fit = (0.0, (0.0, 0.0));
    let mut k = 0usize;
    for i in 0..n {
        for j in i + 1..n {
            k += 1;
            if !k.is_multiple_of(step) {
                continue;
            }
            let (a0, b0, a1, b1) = (p(&pairs[i].0), p(&pairs[i].1), p(&pairs[j].0), p(&pairs[j].1));
            let (la, lb) = ((a1.0 - a0.0).hypot(a1.1 - a0.1), (b1.0 - b0.0).hypot(b1.1 - b0.1));
            // a rigid motion keeps distances: the pair must be far enough apart to fix the angle and keep its length
            if la < 8.0 || (la - lb).abs() > tol {
                continue;
            }
            if let Some((th, t)) = fit(&[i, j]) {
                if !accept(th, t) {
                    continue;
                }
                let inl = count(th, t);
                if inl.len() > best.len() {
                    best = inl;
                    best_fit = (th, t);
                }
            }
        }
    }
    if best.len() < 2 {
        return None;
    }
    match fit(&best) {
        Some((th, t)) if accept(th, t) => {
            let n = count(th, t).len();
            Some((th, t, n))
        }
        _ => Some((best_fit.0, best_fit.1, best.len())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Point, Size};

    /// A two-coloured tool (handle and shaft with a notch and a stripe) on a blue board.
    fn scene(offset: (f64, f64), angle_deg: f64) -> Mat {
        let mut base = Mat::new_rows_cols_with_default(400, 640, core::CV_8UC3, Scalar::new(160.0, 60.0, 20.0, 0.0)).unwrap();
        imgproc::rectangle(&mut base, core::Rect::new(200, 180, 120, 36), Scalar::new(20.0, 90.0, 230.0, 0.0), -1, imgproc::LINE_8, 0).unwrap();
        imgproc::rectangle(&mut base, core::Rect::new(320, 193, 110, 10), Scalar::new(170.0, 170.0, 180.0, 0.0), -1, imgproc::LINE_8, 0).unwrap();
        imgproc::rectangle(&mut base, core::Rect::new(240, 180, 8, 36), Scalar::new(30.0, 30.0, 30.0, 0.0), -1, imgproc::LINE_8, 0).unwrap();
        imgproc::circle(&mut base, Point::new(290, 198), 7, Scalar::new(240.0, 240.0, 240.0, 0.0), -1, imgproc::LINE_8, 0).unwrap();
        imgproc::rectangle(&mut base, core::Rect::new(430, 195, 14, 6), Scalar::new(80.0, 80.0, 90.0, 0.0), -1, imgproc::LINE_8, 0).unwrap();
        let rot = imgproc::get_rotation_matrix_2d(core::Point2f::new(300.0, 198.0), angle_deg, 1.0).unwrap();
        let mut m = rot.clone();
        *m.at_2d_mut::<f64>(0, 2).unwrap() += offset.0;
        *m.at_2d_mut::<f64>(1, 2).unwrap() += offset.1;
        let mut out = Mat::default();
        imgproc::warp_affine(
            &base,
            &mut out,
            &m,
            Size::new(640, 400),
            imgproc::INTER_LINEAR,
            core::BORDER_CONSTANT,
            Scalar::new(160.0, 60.0, 20.0, 0.0),
        )
        .unwrap();
        out
    }

    fn moved(p: (f64, f64), offset: (f64, f64), angle_deg: f64) -> (f64, f64) {
        // the same map as get_rotation_matrix_2d (positive angle = counter-clockwise on screen)
        let (c, s) = (angle_deg.to_radians().cos(), angle_deg.to_radians().sin());
        let (x, y) = (p.0 - 300.0, p.1 - 198.0);
        (300.0 + c * x + s * y + offset.0, 198.0 - s * x + c * y + offset.1)
    }

    #[test]
    fn finds_a_displaced_and_turned_patch() {
        let a = scene((0.0, 0.0), 0.0);
        let grasp = (270.0, 198.0);
        let patch = Patch::capture(&a, &Mat::default(), grasp, &TrackOptions::default()).unwrap();
        assert!(patch.keypoints() >= 4, "{} keypoints", patch.keypoints());
        for (off, ang) in [((0.0, 0.0), 0.0), ((45.0, -20.0), 0.0), ((-30.0, 25.0), 30.0), ((60.0, 40.0), -75.0)] {
            let b = scene(off, ang);
            let l = patch.locate(&b, &Mat::default()).unwrap();
            let want = moved(grasp, off, ang);
            let err = (l.pixel.0 - want.0).hypot(l.pixel.1 - want.1);
            assert!(err < 3.0, "offset {off:?} angle {ang}: found {:?}, want {want:?} ({err:.1} px, {} inliers)", l.pixel, l.inliers);
        }
    }

    #[test]
    fn a_pixel_beside_the_centreline_moves_onto_it_keeping_its_place_along_the_object() {
        let r = contour::RotRect { center: (300.0, 200.0), long: 120.0, short: 36.0, angle: 30f64.to_radians() };
        let (c, s) = (r.angle.cos(), r.angle.sin());
        // 25 px along the axis and 7 px across it
        let p = (300.0 + 25.0 * c - 7.0 * s, 200.0 + 25.0 * s + 7.0 * c);
        let q = onto_long_axis(p, &r);
        assert!((q.0 - (300.0 + 25.0 * c)).abs() < 1e-9 && (q.1 - (200.0 + 25.0 * s)).abs() < 1e-9, "{q:?}");
        // beyond the rectangle's end: clamped to it
        let far = onto_long_axis((300.0 + 200.0 * c, 200.0 + 200.0 * s), &r);
        assert!(((far.0 - 300.0).hypot(far.1 - 200.0) - 60.0).abs() < 1e-9);
    }

    #[test]
    fn only_motions_that_land_on_the_object_count() {
        let a = scene((0.0, 0.0), 0.0);
        let grasp = (270.0, 198.0);
        let patch = Patch::capture(&a, &Mat::default(), grasp, &TrackOptions::default()).unwrap();
        let (off, ang) = ((40.0, 30.0), 20.0);
        let b = scene(off, ang);
        let want = moved(grasp, off, ang);
        let disc = |c: (f64, f64)| {
            let mut m = Mat::new_rows_cols_with_default(400, 640, core::CV_8UC1, Scalar::all(0.0)).unwrap();
            imgproc::circle(&mut m, Point::new(c.0 as i32, c.1 as i32), 25, Scalar::all(255.0), -1, imgproc::LINE_8, 0).unwrap();
            m
        };
        let l = patch.locate_on(&b, &Mat::default(), &disc(want)).unwrap();
        assert!((l.pixel.0 - want.0).hypot(l.pixel.1 - want.1) < 3.0, "{:?} vs {want:?}", l.pixel);
        // an "object" away from where the patch went: the true motion is not allowed, so the answer is either
        // an error or a weak motion that lands inside that disc, never the true spot
        let elsewhere = (want.0 - 150.0, want.1 + 100.0);
        match patch.locate_on(&b, &Mat::default(), &disc(elsewhere)) {
            Err(_) => {}
            Ok(w) => {
                assert!((w.pixel.0 - elsewhere.0).hypot(w.pixel.1 - elsewhere.1) <= 26.0, "{:?}", w.pixel);
                assert!(w.inliers < l.inliers, "{} vs {}", w.inliers, l.inliers);
            }
        }
    }

    #[test]
    fn an_empty_board_is_an_error_not_a_guess() {
        let a = scene((0.0, 0.0), 0.0);
        let patch = Patch::capture(&a, &Mat::default(), (270.0, 198.0), &TrackOptions::default()).unwrap();
        let empty = Mat::new_rows_cols_with_default(400, 640, core::CV_8UC3, Scalar::new(160.0, 60.0, 20.0, 0.0)).unwrap();
        assert!(patch.locate(&empty, &Mat::default()).is_err());
        // a window with nothing in it has no keypoints
        assert!(matches!(Patch::capture(&empty, &Mat::default(), (100.0, 100.0), &TrackOptions::default()), Err(TrackError::TooFewKeypoints(..))));
    }
}
