//! The Baxter project's object finder on OpenCV, as plain functions on a BGR `Mat`:
//!
//! 1. **Board**: HSV colour filter for the blue workspace board, largest component, its convex hull
//!    (the workspace polygon).
//! 2. **Background model**: the empty board is modelled by its colour: the per-channel median B, G, R
//!    of the pixels inside the hull that pass the board colour filter (sampled on the half-resolution
//!    grid). It is refreshed every frame as an exponential moving average (`model_alpha`) and reset
//!    outright when the board's brightness jumps by more than `relight_jump` (a light change), so one
//!    frame with a large object never corrupts it.
//! 3. **Object**: pixels inside the hull (shrunk by `edge_margin_px`) whose colour distance from the
//!    model exceeds `diff_threshold`, opened to drop speckle; blobs (outer contours) of at least
//!    `min_blob_area_px`; the largest one gives the contour, centroid (image moments of its filled
//!    region), area and minimum-area rectangle.
//!
//! The board is found at half resolution (its hull is only a search region); the object at full
//! resolution. One 640x400 frame takes about 2 ms on one core (`cargo bench -p projection`).
//!
//! Every frame gives a defined [`Status`]: no board, no object, several blobs (largest reported),
//! touching the board edge or image border (visible part reported), or OK.
//!
//! 4. **Every object**: each blob is described the same way ([`Blob`], largest first), and [`track::Tracker`]
//!    gives each an id that stays while the object stays, and flags a blob into which objects tracked apart
//!    have merged (touching objects).
pub mod track;

use opencv::core::{self, Mat, Point, Point2f, Rect, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum ContourError {
    #[error("expected an 8-bit BGR image, got type {0}")]
    ImageType(i32),
    #[error("invalid parameter: {0}")]
    Param(String),
    #[error("opencv: {0}")]
    OpenCv(#[from] opencv::Error),
    #[error("{0}")]
    Config(#[from] pincer_common::config::ConfigError),
}

pincer_common::node_config! {
    /// The contour node's parameters (`config/contour.yaml`; `ros2 param describe` shows these texts).
    pub struct Params {
        /// the board's colour, RGB 0..1 (config/scene.yaml, shared with the simulator)
        board_rgb: [f64; 3] = pincer_common::scene::Scene::defaults().board_rgb,
        /// board colour filter: hues within this of the board colour's (OpenCV H, 0..180)
        board_hue_tolerance: u8 = 15,
        /// board colour filter: saturation above this (0..255)
        board_saturation_min: u8 = 100,
        /// board colour filter: value above this (0..255)
        board_value_min: u8 = 25,
        /// the board must cover at least this share of the image
        min_board_fraction: f64 = 0.05,
        /// colour distance (Euclidean in B, G, R) from the board model that makes a pixel "object"
        diff_threshold: f64 = 45.0,
        /// blobs smaller than this are ignored, px
        min_blob_area_px: f64 = 80.0,
        /// pixels this close to the hull boundary are not searched (board edge), px
        edge_margin_px: u32 = 3,
        /// faint pixels: farther than this share of diff_threshold from the model, but not object pixels. Faint
        /// pixels connected to object pixels join their blob; a blob of faint pixels alone makes the status
        /// LowContrast when no object is found
        faint_fraction: f64 = 0.5,
        /// EMA rate of the board colour model (1 = this frame only)
        model_alpha: f64 = 0.3,
        /// relative lightness jump that resets the model
        relight_jump: f64 = 0.15,
        /// contour points kept in the observation (the contour is subsampled evenly beyond this)
        max_contour_points: usize = 400,
        /// an object keeps its id from one frame to the next when its centroid moved at most this far (px)
        track_gate_px: f64 = 20.0,
        /// a tracked object that is not seen for more than this many frames is forgotten (its id is not reused)
        track_max_missed: u32 = 10,
        /// the largest motion of the whole view from one frame to the next that the tracker follows (px; the
        /// camera moving): objects keep their ids through it
        track_max_shift_px: f64 = 80.0,
        /// period of the /diagnostics status, wall s (fixed at start-up)
        diagnostics_period_s: f64 = 1.0,
        /// the camera's frame rate in sim time, Hz (config/scene.yaml): frames missed are counted against it
        camera_hz: f64 = pincer_common::scene::Scene::defaults().camera_hz,
    }
}

/// The contour node's parameters that are fixed at start-up (the others change at run time).
pub const READ_ONLY: [&str; 2] = ["diagnostics_period_s", "camera_hz"];

impl Params {
    /// The board filter's hue intervals (OpenCV H, 0..180): the board colour's hue +- the tolerance, split in
    /// two where it wraps past 0 or 180 (a red board).
    pub fn board_hues(&self) -> Vec<(f64, f64)> {
        let (h, _, _) = pincer_common::scene::opencv_hsv(self.board_rgb);
        let (lo, hi) = (h - self.board_hue_tolerance as f64, h + self.board_hue_tolerance as f64);
        if lo < 0.0 {
            vec![(0.0, hi), (lo + 180.0, 180.0)]
        } else if hi > 180.0 {
            vec![(lo, 180.0), (0.0, hi - 180.0)]
        } else {
            vec![(lo, hi)]
        }
    }

    /// The parameters from the node's ROS parameters, typed and checked.
    pub fn from_ros(p: &pincer_common::params::Params) -> Result<Params, ContourError> {
        Ok(Params::from_params(p)?)
    }

    /// [`Validate`](pincer_common::config::Validate)'s check, as a contour error.
    pub fn validate(&self) -> Result<(), ContourError> {
        pincer_common::config::Validate::validate(self).map_err(ContourError::Param)
    }
}

impl pincer_common::config::Validate for Params {
    fn validate(&self) -> Result<(), String> {
        let bad = |m: &str| Err(m.to_string());
        if !self.board_rgb.iter().all(|c| (0.0..=1.0).contains(c)) {
            return bad("board_rgb must be three values in 0..1");
        }
        if self.board_hue_tolerance == 0 || self.board_hue_tolerance > 60 {
            return bad("board_hue_tolerance must be 1..60 (OpenCV hue units)");
        }
        let (_, s, v) = pincer_common::scene::opencv_hsv(self.board_rgb);
        if s <= self.board_saturation_min as f64 || v <= self.board_value_min as f64 {
            return Err(format!(
                "board_rgb {:?} has saturation {s:.0} and value {v:.0} (0..255): the board filter needs more than \
                board_saturation_min {} and board_value_min {}; choose a stronger colour",
                self.board_rgb, self.board_saturation_min, self.board_value_min
            ));
        }
        if !(0.0..1.0).contains(&self.min_board_fraction) {
            return bad("min_board_fraction must be in [0, 1)");
        }
        if !(self.diff_threshold > 0.0) {
            return bad("diff_threshold must be > 0");
        }
        if !(self.model_alpha > 0.0 && self.model_alpha <= 1.0) {
            return bad("model_alpha must be in (0, 1]");
        }
        if self.edge_margin_px > 100 {
            return bad("edge_margin_px must be 0..100");
        }
        if !(self.faint_fraction > 0.0 && self.faint_fraction < 1.0) {
            return bad("faint_fraction must be in (0, 1)");
        }
        if self.max_contour_points < 4 {
            return bad("max_contour_points must be >= 4");
        }
        pincer_common::config::non_negative(&[("track_max_shift_px", self.track_max_shift_px)])?;
        pincer_common::config::positive(&[
            ("track_gate_px", self.track_gate_px),
            ("diagnostics_period_s", self.diagnostics_period_s),
            ("camera_hz", self.camera_hz),
        ])
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Ok = 0,
    NoBoard = 1,
    NoObject = 2,
    SeveralBlobs = 3,
    TouchesEdge = 4,
    LowContrast = 5,
}

impl Status {
    /// Short name used in reports and tests.
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::NoBoard => "no_board",
            Status::NoObject => "no_object",
            Status::SeveralBlobs => "several_blobs",
            Status::TouchesEdge => "touches_edge",
            Status::LowContrast => "low_contrast",
        }
    }
    pub fn text(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::NoBoard => "no board in view",
            Status::NoObject => "board seen, no object on it",
            Status::SeveralBlobs => "several blobs on the board: the largest is reported",
            Status::TouchesEdge => "object crosses the board edge or the image border: the visible part is reported",
            Status::LowContrast => {
                "something on the board is too close to the board's colour to be told from it: choose another board_rgb (config/scene.yaml)"
            }
        }
    }
}

/// Minimum-area rectangle: centre, long and short side (px), long-side direction (rad, (-pi/2, pi/2]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RotRect {
    pub center: (f64, f64),
    pub long: f64,
    pub short: f64,
    pub angle: f64,
}

/// One blob on the board: the object (or the objects touching each other) it shows.
#[derive(Debug, Clone, Default)]
pub struct Blob {
    pub area: f64,
    pub centroid: (f64, f64),
    pub rect: RotRect,
    /// outer contour, subsampled to at most max_contour_points
    pub contour: Vec<(i32, i32)>,
    pub touches_board_edge: bool,
    pub touches_image_border: bool,
}

#[derive(Debug, Clone, Default)]
pub struct Observation {
    pub status: Option<Status>,
    pub blob_count: usize,
    pub area: f64,
    pub centroid: (f64, f64),
    pub rect: RotRect,
    pub contour: Vec<(i32, i32)>,
    /// convex hull of the board, image pixels
    pub hull: Vec<(i32, i32)>,
    /// board colour model in use: median B, G, R
    pub board_bgr: [f64; 3],
    pub board_fraction: f64,
    pub touches_board_edge: bool,
    pub touches_image_border: bool,
    /// every blob of at least min_blob_area_px, largest first (the first is the one the fields above describe)
    pub objects: Vec<Blob>,
}

impl Observation {
    pub fn status(&self) -> Status {
        self.status.unwrap_or(Status::NoBoard)
    }

    /// Makes blob `i` of `objects` the reported object (its measures in the observation's own fields; the
    /// status TouchesEdge, SeveralBlobs or Ok). Out of range: nothing changes.
    pub fn report(&mut self, i: usize) {
        let Some(b) = self.objects.get(i).cloned() else { return };
        self.area = b.area;
        self.centroid = b.centroid;
        self.rect = b.rect;
        self.contour = b.contour;
        self.touches_board_edge = b.touches_board_edge;
        self.touches_image_border = b.touches_image_border;
        self.status = Some(if b.touches_board_edge || b.touches_image_border {
            Status::TouchesEdge
        } else if self.blob_count > 1 {
            Status::SeveralBlobs
        } else {
            Status::Ok
        });
    }

    /// Reports no object (the one asked for is not in this frame); `objects` and the board stay.
    pub fn report_none(&mut self) {
        if self.status() == Status::NoBoard {
            return;
        }
        self.area = 0.0;
        self.centroid = (0.0, 0.0);
        self.rect = RotRect::default();
        self.contour.clear();
        self.touches_board_edge = false;
        self.touches_image_border = false;
        self.status = Some(Status::NoObject);
    }
}

/// The stateful finder: parameters plus the board colour model carried between frames.
pub struct Finder {
    pub params: Params,
    model: Option<[f64; 3]>,
    kernel3: Mat,
}

fn to_pts(v: &Vector<Point>) -> Vec<(i32, i32)> {
    v.iter().map(|p| (p.x, p.y)).collect()
}

/// Median of a 256-bin histogram holding `n` samples.
fn hist_median(h: &[u64; 256], n: u64) -> f64 {
    let mut acc = 0;
    for (i, c) in h.iter().enumerate() {
        acc += c;
        if acc * 2 >= n {
            return i as f64;
        }
    }
    255.0
}

/// Long-side direction of a rotated rectangle from its corner points, in (-pi/2, pi/2].
pub fn rect_from(r: &core::RotatedRect) -> Result<RotRect, opencv::Error> {
    let mut pts = [Point2f::default(); 4];
    r.points(&mut pts)?;
    let e1 = (pts[1].x - pts[0].x, pts[1].y - pts[0].y);
    let e2 = (pts[2].x - pts[1].x, pts[2].y - pts[1].y);
    let (l1, l2) = ((e1.0 as f64).hypot(e1.1 as f64), (e2.0 as f64).hypot(e2.1 as f64));
    let (long, short, e) = if l1 >= l2 { (l1, l2, e1) } else { (l2, l1, e2) };
    let mut a = (e.1 as f64).atan2(e.0 as f64);
    if a > std::f64::consts::FRAC_PI_2 {
        a -= std::f64::consts::PI;
    }
    if a <= -std::f64::consts::FRAC_PI_2 {
        a += std::f64::consts::PI;
    }
    Ok(RotRect { center: (r.center.x as f64, r.center.y as f64), long, short, angle: a })
}

impl Finder {
    pub fn new(params: Params) -> Result<Finder, ContourError> {
        params.validate()?;
        let k = |n| imgproc::get_structuring_element(imgproc::MORPH_ELLIPSE, Size::new(n, n), Point::new(-1, -1));
        Ok(Finder { params, model: None, kernel3: k(3)? })
    }

    /// New parameters from the next frame on (validated first; the board colour model is kept unless the
    /// board colour itself changed).
    pub fn set_params(&mut self, params: Params) -> Result<(), ContourError> {
        params.validate()?;
        if params.board_rgb != self.params.board_rgb {
            self.model = None;
        }
        self.params = params;
        Ok(())
    }

    /// Forget the board colour model (e.g. after a scene reset).
    pub fn reset_model(&mut self) {
        self.model = None;
    }
    pub fn model(&self) -> Option<[f64; 3]> {
        self.model
    }

    /// The board at half resolution: its convex hull (full-resolution pixels), the board colour
    /// samples inside it (B, G, R of the half-resolution pixels), and its share of the image.
    fn board(&self, bgr: &Mat) -> Result<Option<(Vector<Point>, Vec<[u8; 3]>, f64)>, ContourError> {
        let p = &self.params;
        let mut small = Mat::default();
        imgproc::resize(bgr, &mut small, Size::new(bgr.cols() / 2, bgr.rows() / 2), 0.0, 0.0, imgproc::INTER_NEAREST)?;
        let mut hsv = Mat::default();
        imgproc::cvt_color_def(&small, &mut hsv, imgproc::COLOR_BGR2HSV)?;
        let mut mask = Mat::default();
        for (k, (lo, hi)) in p.board_hues().into_iter().enumerate() {
            let mut part = Mat::default();
            core::in_range(
                &hsv,
                &Scalar::new(lo, p.board_saturation_min as f64, p.board_value_min as f64, 0.0),
                &Scalar::new(hi, 255.0, 255.0, 0.0),
                &mut part,
            )?;
            if k == 0 {
                mask = part
            } else {
                let prev = mask.clone();
                core::bitwise_or(&prev, &part, &mut mask, &core::no_array())?;
            }
        }
        let contours = self.outer_contours(&mask)?;
        let mut best: Option<(f64, Vector<Point>)> = None;
        for c in contours.iter() {
            let a = imgproc::contour_area(&c, false)?;
            if best.as_ref().is_none_or(|b| a > b.0) {
                best = Some((a, c));
            }
        }
        let Some((_, board)) = best else { return Ok(None) };
        let mut hull_small: Vector<Point> = Vector::new();
        imgproc::convex_hull(&board, &mut hull_small, false, true)?;
        let total = (small.rows() * small.cols()) as f64;
        let frac = imgproc::contour_area(&hull_small, false)? / total;
        if frac < p.min_board_fraction {
            return Ok(None);
        }
        // colour samples: board-coloured half-resolution pixels inside the hull
        let mut hull_mask = Mat::new_rows_cols_with_default(small.rows(), small.cols(), core::CV_8UC1, Scalar::all(0.0))?;
        imgproc::fill_convex_poly(&mut hull_mask, &hull_small, Scalar::all(255.0), imgproc::LINE_8, 0)?;
        let (sd, md, hd) = (small.data_bytes()?, mask.data_bytes()?, hull_mask.data_bytes()?);
        let samples = (0..md.len()).filter(|&i| md[i] != 0 && hd[i] != 0).map(|i| [sd[3 * i], sd[3 * i + 1], sd[3 * i + 2]]).collect();
        // back to full resolution (pixel centres scale as 2x + 0.5); the image border stays the image border
        let (sw, sh, w, h) = (small.cols(), small.rows(), bgr.cols(), bgr.rows());
        let up = |v: i32, n: i32, full: i32| {
            if v <= 0 {
                0
            } else if v >= n - 1 {
                full - 1
            } else {
                2 * v + 1
            }
        };
        let hull: Vector<Point> = hull_small.iter().map(|q| Point::new(up(q.x, sw, w), up(q.y, sh, h))).collect();
        Ok(Some((hull, samples, frac)))
    }

    /// A mask after a 3x3 opening (specks and one-pixel bridges removed).
    fn open3(&self, mask: &Mat) -> Result<Mat, ContourError> {
        let mut opened = Mat::default();
        imgproc::morphology_ex(
            mask,
            &mut opened,
            imgproc::MORPH_OPEN,
            &self.kernel3,
            Point::new(-1, -1),
            1,
            core::BORDER_CONSTANT,
            imgproc::morphology_default_border_value()?,
        )?;
        Ok(opened)
    }

    /// The outer contours of a mask after a 3x3 opening.
    fn outer_contours(&self, mask: &Mat) -> Result<Vector<Vector<Point>>, ContourError> {
        let opened = self.open3(mask)?;
        let mut contours: Vector<Vector<Point>> = Vector::new();
        imgproc::find_contours(&opened, &mut contours, imgproc::RETR_EXTERNAL, imgproc::CHAIN_APPROX_SIMPLE, Point::new(0, 0))?;
        Ok(contours)
    }

    /// Hysteresis, as in Canny's edge linking: the object pixels (`strong`, already opened) and every faint
    /// pixel connected to them (8-neighbours, through faint pixels). A face of an object lit close to the board's
    /// colour (farther than faint_fraction x diff_threshold, nearer than diff_threshold) is then part of its
    /// object's blob instead of cutting it short; faint pixels that touch no object pixel stay out.
    fn grow_into_faint(&self, strong: &Mat, faint: &Mat) -> Result<Mat, ContourError> {
        let mut either = Mat::default();
        core::bitwise_or(strong, faint, &mut either, &core::no_array())?;
        // opening is monotone and `strong` is already open, so every strong pixel is still in `either`
        let either = self.open3(&either)?;
        let mut labels = Mat::default();
        let n = imgproc::connected_components(&either, &mut labels, 8, core::CV_32S)?;
        let lab = labels.data_typed::<i32>()?;
        let mut seeded = vec![false; n.max(1) as usize];
        for (i, &v) in strong.data_bytes()?.iter().enumerate() {
            if v != 0 {
                seeded[lab[i] as usize] = true;
            }
        }
        seeded[0] = false;
        let mut out = Mat::new_rows_cols_with_default(strong.rows(), strong.cols(), core::CV_8UC1, Scalar::all(0.0))?;
        for (o, &l) in out.data_bytes_mut()?.iter_mut().zip(lab) {
            if seeded[l as usize] {
                *o = 255;
            }
        }
        Ok(out)
    }

    /// Whether a mask holds a blob of at least min_blob_area_px after the 3x3 opening.
    fn has_blob(&self, mask: &Mat) -> Result<bool, ContourError> {
        let contours = self.outer_contours(mask)?;
        for c in contours.iter() {
            if imgproc::contour_area(&c, false)? + imgproc::arc_length(&c, true)? / 2.0 + 1.0 >= self.params.min_blob_area_px {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// One frame: the board, the object on it and the updated board model.
    pub fn observe(&mut self, bgr: &Mat) -> Result<Observation, ContourError> {
        if bgr.typ() != core::CV_8UC3 {
            return Err(ContourError::ImageType(bgr.typ()));
        }
        let p = self.params.clone();
        let (w, h) = (bgr.cols(), bgr.rows());
        let mut obs = Observation::default();
        let Some((hull, samples, frac)) = self.board(bgr)? else {
            obs.status = Some(Status::NoBoard);
            return Ok(obs);
        };
        obs.hull = to_pts(&hull);
        obs.board_fraction = frac;
        // search region: the hull shrunk by edge_margin_px (a convex polygon: fill it, then blank a band
        // along its outline; outside the image counts as board so objects at the image border are kept)
        let mut search = Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0))?;
        imgproc::fill_convex_poly(&mut search, &hull, Scalar::all(255.0), imgproc::LINE_8, 0)?;
        if p.edge_margin_px > 0 {
            let pts: Vec<Point> = hull.iter().collect();
            for i in 0..pts.len() {
                let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
                // hull edges that run along the image border are the view's limit, not the board's edge
                let along_border =
                    (a.x <= 0 && b.x <= 0) || (a.x >= w - 1 && b.x >= w - 1) || (a.y <= 0 && b.y <= 0) || (a.y >= h - 1 && b.y >= h - 1);
                if !along_border {
                    imgproc::line(&mut search, a, b, Scalar::all(0.0), 2 * p.edge_margin_px as i32 + 1, imgproc::LINE_8, 0)?;
                }
            }
        }
        // board colour model: per-channel median of the samples
        let mut hist = [[0u64; 256]; 3];
        for s in &samples {
            for c in 0..3 {
                hist[c][s[c] as usize] += 1;
            }
        }
        let n = samples.len() as u64;
        let now = [hist_median(&hist[0], n), hist_median(&hist[1], n), hist_median(&hist[2], n)];
        let bright = |m: &[f64; 3]| m[0] + m[1] + m[2];
        let model = match self.model {
            Some(m) if (bright(&now) - bright(&m)).abs() <= p.relight_jump * bright(&m).max(1.0) => {
                [0, 1, 2].map(|c| m[c] + p.model_alpha * (now[c] - m[c]))
            }
            _ => now,
        };
        self.model = Some(model);
        obs.board_bgr = model;
        // object pixels: far from the board colour, inside the search region (integer distance)
        let thr2 = (p.diff_threshold * p.diff_threshold) as i32;
        let faint2 = (p.diff_threshold * p.faint_fraction).powi(2) as i32;
        let mi = model.map(|v| v.round() as i32);
        let img = bgr.data_bytes()?;
        let mut fg = Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0))?;
        let mut faint = Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0))?;
        {
            let sm = search.data_bytes()?;
            let f = fg.data_bytes_mut()?;
            let fa = faint.data_bytes_mut()?;
            for i in 0..(w * h) as usize {
                if sm[i] == 0 {
                    continue;
                }
                let (d0, d1, d2) = (img[3 * i] as i32 - mi[0], img[3 * i + 1] as i32 - mi[1], img[3 * i + 2] as i32 - mi[2]);
                let d2sum = d0 * d0 + d1 * d1 + d2 * d2;
                if d2sum > thr2 {
                    f[i] = 255;
                } else if d2sum > faint2 {
                    fa[i] = 255;
                }
            }
        }
        let opened = self.grow_into_faint(&self.open3(&fg)?, &faint)?;
        let mut contours: Vector<Vector<Point>> = Vector::new();
        imgproc::find_contours(&opened, &mut contours, imgproc::RETR_EXTERNAL, imgproc::CHAIN_APPROX_NONE, Point::new(0, 0))?;
        // a blob's area: its outer contour's area plus the half-pixel border it leaves out (about its pixel count)
        let mut blobs: Vec<(f64, Vector<Point>)> = vec![];
        for c in contours.iter() {
            let a = imgproc::contour_area(&c, false)? + imgproc::arc_length(&c, true)? / 2.0 + 1.0;
            if a >= p.min_blob_area_px {
                blobs.push((a, c));
            }
        }
        blobs.sort_by(|a, b| b.0.total_cmp(&a.0));
        obs.blob_count = blobs.len();
        if blobs.is_empty() {
            obs.status = Some(if self.has_blob(&faint)? { Status::LowContrast } else { Status::NoObject });
            return Ok(obs);
        }
        for (_, contour) in &blobs {
            obs.objects.push(describe(contour, &opened, &search, p.max_contour_points)?);
        }
        obs.report(0);
        Ok(obs)
    }
}

/// One blob's measures: its own pixels (the outer contour filled, holes kept as in the mask) give area and
/// centroid; the contour gives the minimum-area rectangle; touching: the blob reaches the image border, or a
/// contour pixel's neighbour is outside the search region.
fn describe(contour: &Vector<Point>, mask: &Mat, search: &Mat, max_points: usize) -> Result<Blob, ContourError> {
    let (w, h) = (mask.cols(), mask.rows());
    let br: Rect = imgproc::bounding_rect(contour)?;
    let roi_mask = Mat::roi(mask, br)?;
    let mut filled = Mat::new_rows_cols_with_default(br.height, br.width, core::CV_8UC1, Scalar::all(0.0))?;
    let one: Vector<Vector<Point>> = Vector::from_iter([contour.clone()]);
    imgproc::draw_contours(&mut filled, &one, 0, Scalar::all(255.0), -1, imgproc::LINE_8, &core::no_array(), i32::MAX, Point::new(-br.x, -br.y))?;
    let mut blob = Mat::default();
    core::bitwise_and(&filled, &roi_mask, &mut blob, &core::no_array())?;
    let m = imgproc::moments(&blob, true)?;
    let all = to_pts(contour);
    let step = all.len().div_ceil(max_points).max(1);
    let sm = search.data_bytes()?;
    let touches_board_edge = all.iter().any(|&(x, y)| {
        (-1..=1).any(|dy| {
            (-1..=1).any(|dx| {
                let (u, v) = (x + dx, y + dy);
                u >= 0 && v >= 0 && u < w && v < h && sm[(v * w + u) as usize] == 0
            })
        })
    });
    Ok(Blob {
        area: m.m00,
        centroid: (m.m10 / m.m00 + br.x as f64, m.m01 / m.m00 + br.y as f64),
        rect: rect_from(&imgproc::min_area_rect(contour)?)?,
        contour: all.iter().step_by(step).copied().collect(),
        touches_board_edge,
        touches_image_border: br.x <= 0 || br.y <= 0 || br.x + br.width >= w || br.y + br.height >= h,
    })
}

/// Draws a solid rotated rectangle (test and benchmark helper).
pub fn fill_rot_rect(img: &mut Mat, center: (f32, f32), size: (f32, f32), angle_deg: f32, bgr: (u8, u8, u8)) -> Result<(), opencv::Error> {
    let r = core::RotatedRect::new(Point2f::new(center.0, center.1), core::Size2f::new(size.0, size.1), angle_deg)?;
    let mut pts = [Point2f::default(); 4];
    r.points(&mut pts)?;
    let v: Vector<Point> = pts.iter().map(|p| Point::new(p.x.round() as i32, p.y.round() as i32)).collect();
    imgproc::fill_convex_poly(img, &v, Scalar::new(bgr.0 as f64, bgr.1 as f64, bgr.2 as f64, 0.0), imgproc::LINE_8, 0)
}

/// A synthetic frame: table brown, the blue board as an axis-aligned rectangle (test and benchmark helper).
pub fn synthetic_board(w: i32, h: i32, board: Rect, level: f64) -> Result<Mat, opencv::Error> {
    let s = |b: f64, g: f64, r: f64| Scalar::new(b * level, g * level, r * level, 0.0);
    let mut img = Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, s(45.0, 64.0, 84.0))?;
    imgproc::rectangle(&mut img, board, s(137.0, 38.0, 17.0), -1, imgproc::LINE_8, 0)?;
    Ok(img)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(level: f64) -> Mat {
        synthetic_board(640, 400, Rect::new(80, 0, 480, 400), level).unwrap()
    }

    #[test]
    fn ros_parameters_map_and_validate() {
        let mut rp = pincer_common::params::Params::new(&Params::defaults());
        assert_eq!(Params::from_ros(&rp).unwrap(), Params::default());
        // the committed board colour's filter is the hue band the blue board always had (about 115 +- 15)
        let (lo, hi) = Params::default().board_hues()[0];
        assert!((lo - 100.0).abs() < 1.0 && (hi - 130.0).abs() < 1.0, "{lo} {hi}");
        rp.apply_override("board_rgb:=[0.1, 1.5, 0.2]").unwrap();
        assert!(Params::from_ros(&rp).is_err());
        rp.apply_override("board_rgb:=[0.5, 0.5, 0.5]").unwrap();
        assert!(Params::from_ros(&rp).unwrap_err().to_string().contains("saturation"), "a grey board cannot be told by its hue");
        // a red board wraps around hue 0
        let red = Params { board_rgb: [0.85, 0.1, 0.12], ..Params::default() };
        assert_eq!(red.board_hues().len(), 2);
        // a byte out of range and a negative margin are refused with the parameter's name
        let mut rp = pincer_common::params::Params::new(&Params::defaults());
        rp.apply_override("board_value_min:=300").unwrap();
        assert!(Params::from_ros(&rp).unwrap_err().to_string().contains("board_value_min"));
        let mut rp = pincer_common::params::Params::new(&Params::defaults());
        rp.apply_override("edge_margin_px:=-1").unwrap();
        assert!(Params::from_ros(&rp).unwrap_err().to_string().contains("edge_margin_px"));
        // every parameter has its documentation for `param describe`
        assert!(Params::docs().iter().all(|(_, d)| !d.trim().is_empty()));
    }

    #[test]
    fn statuses_are_the_message_constants() {
        use pincer_common::msg::pincer::ObjectObservation as O;
        for (st, c) in [
            (Status::Ok, O::STATUS_OK),
            (Status::NoBoard, O::STATUS_NO_BOARD),
            (Status::NoObject, O::STATUS_NO_OBJECT),
            (Status::SeveralBlobs, O::STATUS_SEVERAL_BLOBS),
            (Status::TouchesEdge, O::STATUS_TOUCHES_EDGE),
            (Status::LowContrast, O::STATUS_LOW_CONTRAST),
        ] {
            assert_eq!(st as u8, c, "{}", st.name());
        }
    }

    #[test]
    fn an_object_of_nearly_the_board_colour_is_low_contrast_not_absent() {
        let mut f = Finder::new(Params::default()).unwrap();
        assert_eq!(f.observe(&scene(1.0)).unwrap().status(), Status::NoObject);
        let mut img = scene(1.0);
        // 32 grey levels from the board (137, 38, 17): under diff_threshold 45, over half of it
        fill_rot_rect(&mut img, (300.0, 180.0), (80.0, 40.0), 10.0, (110, 50, 30)).unwrap();
        let mut f = Finder::new(Params::default()).unwrap();
        let o = f.observe(&img).unwrap();
        assert_eq!((o.status(), o.blob_count), (Status::LowContrast, 0), "{o:?}");
        // 15 levels off (a soft shadow's depth): still just the board
        let mut img = scene(1.0);
        fill_rot_rect(&mut img, (300.0, 180.0), (80.0, 40.0), 10.0, (125, 45, 22)).unwrap();
        assert_eq!(Finder::new(Params::default()).unwrap().observe(&img).unwrap().status(), Status::NoObject);
    }

    #[test]
    fn a_face_lit_close_to_the_board_colour_stays_part_of_its_object() {
        // an object whose top face is 32 levels from the board (under diff_threshold, over half of it) beside
        // a side face far from it, as a bluish mesh lit from above; and a faint patch apart from any object
        let mut img = scene(1.0);
        fill_rot_rect(&mut img, (300.0, 160.0), (100.0, 40.0), 0.0, (110, 50, 30)).unwrap();
        fill_rot_rect(&mut img, (300.0, 200.0), (100.0, 40.0), 0.0, (90, 47, 32)).unwrap();
        fill_rot_rect(&mut img, (450.0, 320.0), (40.0, 40.0), 0.0, (110, 50, 30)).unwrap();
        let o = Finder::new(Params::default()).unwrap().observe(&img).unwrap();
        assert_eq!((o.status(), o.objects.len()), (Status::Ok, 1), "{o:?}");
        let b = &o.objects[0];
        assert!((b.centroid.0 - 300.0).abs() < 0.6 && (b.centroid.1 - 180.0).abs() < 0.6, "{:?}", b.centroid);
        assert!((b.area - 8000.0).abs() < 300.0, "area {}", b.area);
        assert!((b.rect.long - 100.0).abs() < 2.5 && (b.rect.short - 80.0).abs() < 2.5, "{:?}", b.rect);
    }

    #[test]
    fn finds_a_rotated_box_centroid_rect_and_angle() {
        let mut img = scene(1.0);
        fill_rot_rect(&mut img, (300.0, 180.0), (120.0, 40.0), 30.0, (20, 30, 200)).unwrap();
        let mut f = Finder::new(Params::default()).unwrap();
        let o = f.observe(&img).unwrap();
        assert_eq!(o.status(), Status::Ok, "{o:?}");
        assert_eq!(o.blob_count, 1);
        assert!((o.centroid.0 - 300.0).abs() < 0.6 && (o.centroid.1 - 180.0).abs() < 0.6, "{:?}", o.centroid);
        assert!((o.area - 4800.0).abs() < 250.0, "area {}", o.area);
        assert!((o.rect.long - 120.0).abs() < 2.5 && (o.rect.short - 40.0).abs() < 2.5, "{:?}", o.rect);
        assert!((o.rect.angle.to_degrees() - 30.0).abs() < 1.0, "angle {}", o.rect.angle.to_degrees());
        // the hull is the board rectangle
        assert!(o.hull.len() >= 4 && (o.board_fraction - 0.75).abs() < 0.01, "{}", o.board_fraction);
    }

    #[test]
    fn no_board_no_object_and_bad_type() {
        let mut f = Finder::new(Params::default()).unwrap();
        let table = synthetic_board(640, 400, Rect::new(0, 0, 0, 0), 1.0).unwrap();
        assert_eq!(f.observe(&table).unwrap().status(), Status::NoBoard);
        let o = f.observe(&scene(1.0)).unwrap();
        assert_eq!((o.status(), o.blob_count), (Status::NoObject, 0));
        let grey = Mat::new_rows_cols_with_default(10, 10, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        assert!(matches!(f.observe(&grey), Err(ContourError::ImageType(_))));
        assert!(Finder::new(Params { diff_threshold: 0.0, ..Default::default() }).is_err());
    }

    #[test]
    fn several_blobs_report_the_largest() {
        let mut img = scene(1.0);
        fill_rot_rect(&mut img, (200.0, 200.0), (80.0, 40.0), 0.0, (20, 30, 200)).unwrap();
        fill_rot_rect(&mut img, (450.0, 120.0), (30.0, 30.0), 0.0, (200, 200, 200)).unwrap();
        let o = Finder::new(Params::default()).unwrap().observe(&img).unwrap();
        assert_eq!((o.status(), o.blob_count), (Status::SeveralBlobs, 2));
        assert!((o.centroid.0 - 200.0).abs() < 1.0 && (o.centroid.1 - 200.0).abs() < 1.0);
    }

    #[test]
    fn every_object_is_described_largest_first_with_ids_that_stay() {
        let mut img = scene(1.0);
        fill_rot_rect(&mut img, (200.0, 200.0), (80.0, 40.0), 30.0, (20, 30, 200)).unwrap();
        fill_rot_rect(&mut img, (450.0, 120.0), (30.0, 30.0), 0.0, (200, 200, 200)).unwrap();
        fill_rot_rect(&mut img, (420.0, 300.0), (50.0, 20.0), -60.0, (40, 180, 40)).unwrap();
        let mut f = Finder::new(Params::default()).unwrap();
        let mut t = track::Tracker::new(20.0, 10, 80.0);
        let o = f.observe(&img).unwrap();
        let want = [((200.0, 200.0), 3200.0, 30.0), ((420.0, 300.0), 1000.0, -60.0), ((450.0, 120.0), 900.0, 0.0)];
        assert_eq!(o.objects.len(), 3);
        for (b, (c, a, deg)) in o.objects.iter().zip(want) {
            assert!((b.centroid.0 - c.0).abs() < 1.0 && (b.centroid.1 - c.1).abs() < 1.0, "{b:?}");
            assert!((b.area - a).abs() / a < 0.1, "{b:?}");
            if deg != 0.0 {
                assert!((b.rect.angle.to_degrees() - deg).abs() < 2.0, "{b:?}");
            }
            assert!(!b.touches_board_edge && !b.touches_image_border);
        }
        let first: Vec<u32> = t.update(&o.objects).iter().map(|x| x.id).collect();
        for _ in 0..5 {
            let again: Vec<u32> = t.update(&f.observe(&img).unwrap().objects).iter().map(|x| x.id).collect();
            assert_eq!(again, first);
        }
        // any blob can be the reported one (the focus); none: no object, the blobs and the board stay
        let mut o = o;
        assert_eq!((o.status(), o.centroid), (Status::SeveralBlobs, o.objects[0].centroid));
        o.report(2);
        assert_eq!((o.status(), o.centroid, o.area), (Status::SeveralBlobs, o.objects[2].centroid, o.objects[2].area));
        assert_eq!(o.contour, o.objects[2].contour);
        o.report_none();
        assert_eq!((o.status(), o.area, o.objects.len()), (Status::NoObject, 0.0, 3));
        assert!(o.contour.is_empty() && !o.hull.is_empty());
    }

    #[test]
    fn object_on_the_board_edge_or_image_border() {
        let mut img = scene(1.0);
        // straddles the board's left edge at u = 80: part of it lies on the table
        fill_rot_rect(&mut img, (85.0, 200.0), (60.0, 30.0), 0.0, (20, 30, 200)).unwrap();
        let o = Finder::new(Params::default()).unwrap().observe(&img).unwrap();
        assert_eq!(o.status(), Status::TouchesEdge, "{o:?}");
        assert!(o.touches_board_edge && o.centroid.0 > 80.0);
        let mut img = scene(1.0);
        fill_rot_rect(&mut img, (300.0, 5.0), (60.0, 30.0), 0.0, (20, 30, 200)).unwrap();
        let o = Finder::new(Params::default()).unwrap().observe(&img).unwrap();
        assert_eq!(o.status(), Status::TouchesEdge);
        assert!(o.touches_image_border);
    }

    /// Halving or raising the light level: the model resets at the jump and the object is still found.
    #[test]
    fn light_level_change_resets_the_model() {
        let mut f = Finder::new(Params::default()).unwrap();
        for level in [1.0, 1.0, 0.5, 0.5, 1.4] {
            let mut img = scene(level);
            let c = ((20.0 * level) as u8, (30.0 * level) as u8, (200.0 * level).min(255.0) as u8);
            fill_rot_rect(&mut img, (320.0, 200.0), (100.0, 30.0), -45.0, c).unwrap();
            let o = f.observe(&img).unwrap();
            assert_eq!(o.status(), Status::Ok, "level {level}: {o:?}");
            assert!((o.centroid.0 - 320.0).abs() < 1.0 && (o.centroid.1 - 200.0).abs() < 1.0);
            assert!((o.rect.angle.to_degrees() + 45.0).abs() < 1.5);
        }
    }
}
