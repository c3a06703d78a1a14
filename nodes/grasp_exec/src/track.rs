//! SIFT re-tracking of the grasp patch: the keypoints of a window around the grasp pixel (on the object) are
//! matched into a later frame (Lowe's ratio test), a rotation + scale + translation is fitted with RANSAC
//! (`estimateAffinePartial2D`), and the grasp pixel is carried through it. This is how a grasp that knocked
//! the object aside finds it again.
use opencv::core::{self, KeyPoint, Mat, Point2f, Ptr, Scalar, Vector};
use opencv::features2d::{BFMatcher, Feature2DTrait, SIFT};
use opencv::prelude::*;
use opencv::{calib3d, imgproc};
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
    #[error("implausible motion: scale {0:.2}")]
    Implausible(f64),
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
}

impl Default for TrackOptions {
    fn default() -> Self { TrackOptions { half_window: 60, ratio: 0.8, min_keypoints: 4, min_inliers: 4, ransac_px: 4.0, contrast: 0.02 } }
}

/// The grasp patch: its keypoints (image coordinates of the frame it came from), descriptors and the grasp pixel.
pub struct Patch {
    points: Vec<Point2f>,
    descriptors: Mat,
    pub pixel: (f64, f64),
    opts: TrackOptions,
}

/// Where the patch was found.
#[derive(Debug, Clone)]
pub struct Located {
    pub pixel: (f64, f64),
    /// rotation of the patch, rad (image plane), and its scale
    pub angle: f64,
    pub scale: f64,
    pub inliers: usize,
    pub matches: usize,
}

fn sift(o: &TrackOptions) -> Result<Ptr<SIFT>, TrackError> { Ok(SIFT::create(0, 3, o.contrast, 10.0, 1.6)?) }

fn grey(img: &Mat) -> Result<Mat, TrackError> {
    if img.channels() == 1 { return Ok(img.clone()) }
    let mut g = Mat::default();
    imgproc::cvt_color_def(img, &mut g, imgproc::COLOR_BGR2GRAY)?;
    Ok(g)
}

impl Patch {
    /// Keypoints of `image` (BGR or grey) inside the window around `pixel` and inside `mask` (non-zero = object,
    /// dilated by the caller as it sees fit; an empty Mat means no mask).
    pub fn capture(image: &Mat, mask: &Mat, pixel: (f64, f64), opts: &TrackOptions) -> Result<Patch, TrackError> {
        let g = grey(image)?;
        let mut m = Mat::new_rows_cols_with_default(g.rows(), g.cols(), core::CV_8UC1, Scalar::all(0.0))?;
        let h = opts.half_window;
        let r = core::Rect::new(pixel.0 as i32 - h, pixel.1 as i32 - h, 2 * h, 2 * h) & core::Rect::new(0, 0, g.cols(), g.rows());
        if r.width > 0 && r.height > 0 {
            let mut roi = Mat::roi_mut(&mut m, r)?;
            roi.set_to(&Scalar::all(255.0), &core::no_array())?;
        }
        if !mask.empty() {
            let mut both = Mat::default();
            core::bitwise_and(&m, mask, &mut both, &core::no_array())?;
            m = both;
        }
        let (mut kps, mut desc) = (Vector::<KeyPoint>::new(), Mat::default());
        sift(opts)?.detect_and_compute(&g, &m, &mut kps, &mut desc, false)?;
        if kps.len() < opts.min_keypoints { return Err(TrackError::TooFewKeypoints(kps.len(), opts.min_keypoints)) }
        Ok(Patch { points: kps.iter().map(|k| k.pt()).collect(), descriptors: desc, pixel, opts: opts.clone() })
    }

    pub fn keypoints(&self) -> usize { self.points.len() }

    /// Finds the patch in `image` (optionally only where `mask` is non-zero).
    pub fn locate(&self, image: &Mat, mask: &Mat) -> Result<Located, TrackError> {
        let o = &self.opts;
        let g = grey(image)?;
        let (mut kps, mut desc) = (Vector::<KeyPoint>::new(), Mat::default());
        sift(o)?.detect_and_compute(&g, mask, &mut kps, &mut desc, false)?;
        if kps.len() < 2 { return Err(TrackError::TooFewMatches(0, o.min_inliers)) }
        let matcher = BFMatcher::create(core::NORM_L2, false)?;
        let mut knn = Vector::<Vector<core::DMatch>>::new();
        matcher.knn_train_match_def(&self.descriptors, &desc, &mut knn, 2)?;
        let (mut from, mut to) = (Vector::<Point2f>::new(), Vector::<Point2f>::new());
        for m in knn.iter() {
            if m.len() < 2 { continue }
            let (a, b) = (m.get(0)?, m.get(1)?);
            if a.distance < o.ratio * b.distance {
                from.push(self.points[a.query_idx as usize]);
                to.push(kps.get(a.train_idx as usize)?.pt());
            }
        }
        if from.len() < o.min_inliers { return Err(TrackError::TooFewMatches(from.len(), o.min_inliers)) }
        let mut inl = Mat::default();
        let a = calib3d::estimate_affine_partial_2d(&from, &to, &mut inl, calib3d::RANSAC, o.ransac_px, 2000, 0.99, 10)?;
        if a.empty() { return Err(TrackError::TooFewInliers(0, o.min_inliers)) }
        let inliers = (0..inl.rows()).filter(|&i| *inl.at_2d::<u8>(i, 0).unwrap_or(&0) != 0).count();
        if inliers < o.min_inliers { return Err(TrackError::TooFewInliers(inliers, o.min_inliers)) }
        let at = |r: i32, c: i32| *a.at_2d::<f64>(r, c).unwrap();
        let (a00, a01, a02, a10, a11, a12) = (at(0, 0), at(0, 1), at(0, 2), at(1, 0), at(1, 1), at(1, 2));
        let scale = a00.hypot(a10);
        if !(0.5..2.0).contains(&scale) { return Err(TrackError::Implausible(scale)) }
        let (u, v) = self.pixel;
        Ok(Located { pixel: (a00 * u + a01 * v + a02, a10 * u + a11 * v + a12), angle: a10.atan2(a00), scale, inliers, matches: from.len() })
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
        imgproc::warp_affine(&base, &mut out, &m, Size::new(640, 400), imgproc::INTER_LINEAR, core::BORDER_CONSTANT, Scalar::new(160.0, 60.0, 20.0, 0.0)).unwrap();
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
    fn an_empty_board_is_an_error_not_a_guess() {
        let a = scene((0.0, 0.0), 0.0);
        let patch = Patch::capture(&a, &Mat::default(), (270.0, 198.0), &TrackOptions::default()).unwrap();
        let empty = Mat::new_rows_cols_with_default(400, 640, core::CV_8UC3, Scalar::new(160.0, 60.0, 20.0, 0.0)).unwrap();
        assert!(patch.locate(&empty, &Mat::default()).is_err());
        // a window with nothing in it has no keypoints
        assert!(matches!(Patch::capture(&empty, &Mat::default(), (100.0, 100.0), &TrackOptions::default()), Err(TrackError::TooFewKeypoints(..))));
    }
}
