//! ArUco markers: dictionaries by name, marker images for the simulator, detection, and pose by
//! solvePnP (IPPE_SQUARE) with the camera's own intrinsics. Plain data in, plain data out: no DDS.
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use opencv::core::{self, Mat, Point2f, Point3f, Ptr, Scalar, Vector};
use opencv::prelude::*;
use opencv::{aruco, calib3d, imgproc};
use pincer_common::image::Pinhole;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum ArucoError {
    #[error("unknown ArUco dictionary '{0}' (use e.g. 4x4_50, 4x4_100, 5x5_50, 6x6_250, 7x7_1000, original)")]
    Dictionary(String),
    #[error("marker id {id} is outside dictionary {dict} (0..{size})")]
    Id { id: i32, dict: String, size: i32 },
    #[error("marker side must be positive and finite, got {0} m")]
    Side(f64),
    #[error("opencv: {0}")]
    OpenCv(#[from] opencv::Error),
}

pincer_common::node_config! {
    /// The aruco_pose node's parameters (`config/aruco_pose.yaml`).
    pub struct ArucoConfig {
        /// the marker dictionary: 4x4_50, 5x5_100, ... (OpenCV's predefined ones)
        dictionary: String = "4x4_50".into(),
        /// the black square's side, m (sim_bridge's marker plates)
        marker_side: f64 = 0.030,
        /// publish each marker as /tf frame <frame_prefix><id>, parent the camera optical frame
        publish_tf: bool = true,
        /// prefix of the marker frames
        frame_prefix: String = "aruco_".into(),
        /// period of the /diagnostics status, wall s
        diagnostics_period_s: f64 = 1.0,
        /// the camera's frame rate in sim time, Hz (config/scene.yaml): frames missed are counted against it
        camera_hz: f64 = pincer_common::scene::Scene::defaults().camera_hz,
    }
}

impl ArucoConfig {
    /// Parameters fixed at start-up: the node's rates. The others may be set while the node runs and apply from
    /// the next frame.
    pub const READ_ONLY: [&'static str; 2] = ["diagnostics_period_s", "camera_hz"];
}

impl pincer_common::config::Validate for ArucoConfig {
    fn validate(&self) -> Result<(), String> {
        dictionary(&self.dictionary).map_err(|e| e.to_string())?;
        pincer_common::config::positive(&[
            ("marker_side", self.marker_side),
            ("diagnostics_period_s", self.diagnostics_period_s),
            ("camera_hz", self.camera_hz),
        ])
    }
}

/// A predefined dictionary from its name (`4x4_50`, `DICT_4X4_50`, ...), with its size.
pub fn dictionary(name: &str) -> Result<(Ptr<aruco::Dictionary>, i32), ArucoError> {
    let n = name.trim().to_ascii_lowercase();
    let n = n.strip_prefix("dict_").unwrap_or(&n);
    let table: [(&str, i32, i32); 17] = [
        ("4x4_50", aruco::DICT_4X4_50, 50),
        ("4x4_100", aruco::DICT_4X4_100, 100),
        ("4x4_250", aruco::DICT_4X4_250, 250),
        ("4x4_1000", aruco::DICT_4X4_1000, 1000),
        ("5x5_50", aruco::DICT_5X5_50, 50),
        ("5x5_100", aruco::DICT_5X5_100, 100),
        ("5x5_250", aruco::DICT_5X5_250, 250),
        ("5x5_1000", aruco::DICT_5X5_1000, 1000),
        ("6x6_50", aruco::DICT_6X6_50, 50),
        ("6x6_100", aruco::DICT_6X6_100, 100),
        ("6x6_250", aruco::DICT_6X6_250, 250),
        ("6x6_1000", aruco::DICT_6X6_1000, 1000),
        ("7x7_50", aruco::DICT_7X7_50, 50),
        ("7x7_100", aruco::DICT_7X7_100, 100),
        ("7x7_250", aruco::DICT_7X7_250, 250),
        ("7x7_1000", aruco::DICT_7X7_1000, 1000),
        ("original", aruco::DICT_ARUCO_ORIGINAL, 1024),
    ];
    let (_, code, size) = table.iter().find(|(k, _, _)| *k == n).ok_or_else(|| ArucoError::Dictionary(name.to_string()))?;
    Ok((aruco::get_predefined_dictionary_i32(*code)?, *size))
}

/// Marker cells per side including the black border (4x4 -> 6).
pub fn cells_per_side(dict: &Ptr<aruco::Dictionary>) -> i32 {
    dict.marker_size() + 2
}

/// A grey marker image: the marker (border included) with `quiet_cells` of white around it, `cell_px` per cell.
/// The simulator's marker plate maps this image onto its top face, so the black square's side is
/// plate side x cells / (cells + 2 quiet_cells).
pub fn marker_image(dict_name: &str, id: i32, cell_px: i32, quiet_cells: i32) -> Result<Mat, ArucoError> {
    let (dict, size) = dictionary(dict_name)?;
    if id < 0 || id >= size {
        return Err(ArucoError::Id { id, dict: dict_name.to_string(), size });
    }
    let cells = cells_per_side(&dict);
    let mut m = Mat::default();
    aruco::draw_marker(&dict, id, cells * cell_px, &mut m, 1)?;
    let q = quiet_cells * cell_px;
    let mut out = Mat::default();
    core::copy_make_border(&m, &mut out, q, q, q, q, core::BORDER_CONSTANT, Scalar::all(255.0))?;
    Ok(out)
}

/// One detected marker: id and its four corners in pixels (OpenCV order: top-left, top-right,
/// bottom-right, bottom-left of the marker as drawn).
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    pub id: i32,
    pub corners: [(f32, f32); 4],
}

/// Detector with sub-pixel corner refinement.
pub struct Detector {
    dict: Ptr<aruco::Dictionary>,
    params: Ptr<aruco::DetectorParameters>,
}

impl Detector {
    pub fn new(dict_name: &str) -> Result<Detector, ArucoError> {
        let (dict, _) = dictionary(dict_name)?;
        let mut params = aruco::DetectorParameters::create()?;
        // one adaptive-threshold pass (window 13 px) instead of OpenCV's three (3, 13, 23): markers here
        // are 50-130 px wide, which one window finds; the detection costs a third (cargo bench -p projection)
        params.set_adaptive_thresh_win_size_min(13);
        params.set_adaptive_thresh_win_size_max(13);
        params.set_adaptive_thresh_win_size_step(10);
        params.set_corner_refinement_method(aruco::CORNER_REFINE_SUBPIX);
        params.set_corner_refinement_win_size(5);
        params.set_corner_refinement_max_iterations(50);
        params.set_corner_refinement_min_accuracy(0.01);
        Ok(Detector { dict, params })
    }

    /// All markers in a BGR or grey image, sorted by id.
    pub fn detect(&self, img: &Mat) -> Result<Vec<Detection>, ArucoError> {
        let grey = if img.channels() == 1 {
            img.clone()
        } else {
            let mut g = Mat::default();
            imgproc::cvt_color_def(img, &mut g, imgproc::COLOR_BGR2GRAY)?;
            g
        };
        let mut corners: Vector<Vector<Point2f>> = Vector::new();
        let mut ids: Vector<i32> = Vector::new();
        let mut rejected: Vector<Vector<Point2f>> = Vector::new();
        aruco::detect_markers(&grey, &self.dict, &mut corners, &mut ids, &self.params, &mut rejected)?;
        let mut out: Vec<Detection> = ids
            .iter()
            .zip(corners.iter())
            .filter(|(_, c)| c.len() == 4)
            .map(|(id, c)| {
                let p = |i: usize| {
                    let q = c.get(i).unwrap();
                    (q.x, q.y)
                };
                Detection { id, corners: [p(0), p(1), p(2), p(3)] }
            })
            .collect();
        out.sort_by_key(|d| d.id);
        Ok(out)
    }
}

/// A marker's pose in the camera optical frame (z forward, x right, y down).
#[derive(Debug, Clone)]
pub struct MarkerPose {
    pub id: i32,
    /// marker centre in the optical frame, metres
    pub position: Vector3<f64>,
    /// marker axes in the optical frame: x, y in the marker plane, z out of the marker face (toward the camera)
    pub rotation: UnitQuaternion<f64>,
    /// RMS reprojection error of the four corners, pixels
    pub reprojection_px: f64,
}

impl MarkerPose {
    /// The marker face's normal (its z axis) in the optical frame.
    pub fn normal(&self) -> Vector3<f64> {
        self.rotation * Vector3::z()
    }
}

fn camera_matrix(k: &Pinhole) -> Result<Mat, opencv::Error> {
    Mat::from_slice_2d(&[[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]])
}

/// Pose of a detected marker of side `side` metres by solvePnP with IPPE_SQUARE (no distortion:
/// the intrinsics are the camera_info's K).
pub fn estimate_pose(det: &Detection, side: f64, k: &Pinhole) -> Result<MarkerPose, ArucoError> {
    if !(side > 0.0 && side.is_finite()) {
        return Err(ArucoError::Side(side));
    }
    let h = (side / 2.0) as f32;
    // IPPE_SQUARE's required object point order matches ArUco's corner order
    let obj: Vector<Point3f> =
        Vector::from_iter([Point3f::new(-h, h, 0.0), Point3f::new(h, h, 0.0), Point3f::new(h, -h, 0.0), Point3f::new(-h, -h, 0.0)]);
    let img: Vector<Point2f> = Vector::from_iter(det.corners.iter().map(|&(x, y)| Point2f::new(x, y)));
    let cam = camera_matrix(k)?;
    let dist = Mat::zeros(4, 1, core::CV_64F)?.to_mat()?;
    let solve = |flag: i32| -> Result<(Mat, Mat, f64), ArucoError> {
        let (mut rvec, mut tvec) = (Mat::default(), Mat::default());
        calib3d::solve_pnp(&obj, &img, &cam, &dist, &mut rvec, &mut tvec, false, flag)?;
        let mut proj: Vector<Point2f> = Vector::new();
        calib3d::project_points(&obj, &rvec, &tvec, &cam, &dist, &mut proj, &mut core::no_array(), 0.0)?;
        let sq: f64 = proj.iter().zip(img.iter()).map(|(a, b)| ((a.x - b.x) as f64).powi(2) + ((a.y - b.y) as f64).powi(2)).sum();
        Ok((rvec, tvec, (sq / 4.0).sqrt()))
    };
    // OpenCV 4.6's IPPE_SQUARE returns a face-away pose for an exactly fronto-parallel, axis-aligned
    // square (its corners reproject with pixels of error; found by the unit test below). The camera
    // hovering straight over a marker is close to that case, so a poor IPPE fit is re-solved
    // iteratively and the better of the two kept.
    let (mut rvec, mut tvec, mut err) = solve(calib3d::SOLVEPNP_IPPE_SQUARE)?;
    if err > 0.25 {
        let (r2, t2, e2) = solve(calib3d::SOLVEPNP_ITERATIVE)?;
        if e2 < err {
            (rvec, tvec, err) = (r2, t2, e2);
        }
    }
    let mut rmat = Mat::default();
    calib3d::rodrigues(&rvec, &mut rmat, &mut core::no_array())?;
    let r = |i: i32, j: i32| *rmat.at_2d::<f64>(i, j).unwrap();
    let m = Matrix3::new(r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2), r(2, 0), r(2, 1), r(2, 2));
    let t = Vector3::new(*tvec.at::<f64>(0)?, *tvec.at::<f64>(1)?, *tvec.at::<f64>(2)?);
    Ok(MarkerPose {
        id: det.id,
        position: t,
        rotation: UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m)),
        reprojection_px: err,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dictionary_names_and_errors() {
        assert_eq!(dictionary("4x4_50").unwrap().1, 50);
        assert_eq!(dictionary("DICT_6X6_250").unwrap().1, 250);
        assert!(matches!(dictionary("9x9_1"), Err(ArucoError::Dictionary(_))));
        assert!(matches!(marker_image("4x4_50", 50, 10, 1), Err(ArucoError::Id { .. })));
    }

    /// A marker drawn into a synthetic image is found again with its id and the corners where it was drawn.
    #[test]
    fn detects_drawn_markers() {
        let det = Detector::new("4x4_50").unwrap();
        for id in [0, 7, 23, 49] {
            let m = marker_image("4x4_50", id, 12, 1).unwrap(); // 8 cells x 12 px = 96 px
            let mut canvas = Mat::new_rows_cols_with_default(240, 320, core::CV_8UC1, Scalar::all(255.0)).unwrap();
            let mut roi = Mat::roi_mut(&mut canvas, core::Rect::new(100, 60, 96, 96)).unwrap();
            m.copy_to(&mut roi).unwrap();
            let found = det.detect(&canvas).unwrap();
            assert_eq!(found.len(), 1, "id {id}");
            assert_eq!(found[0].id, id);
            // the black square spans cells 1..7 of the 8: pixels 112..184 (corner at the pixel edge, -0.5)
            let (x0, y0) = found[0].corners[0];
            assert!((x0 - 111.5).abs() < 1.0 && (y0 - 71.5).abs() < 1.0, "corner {x0},{y0}");
        }
    }

    /// Pose from exactly projected corners, fronto-parallel and tilted: position within 0.1 mm,
    /// normal within 0.05 degree, and the face normal points back at the camera.
    #[test]
    fn pose_of_projected_corners() {
        let k = Pinhole { fx: 428.9, fy: 428.9, cx: 319.5, cy: 199.5, width: 640, height: 400 };
        let side = 0.03;
        let h = side / 2.0;
        for (tilt_deg, yaw_deg, off) in
            [(0.0, 0.0, 0.01), (0.0, 30.0, -0.02), (0.3, 0.0, 0.0), (5.0, 10.0, 0.03), (20.0, -70.0, 0.0), (0.0, 90.0, 0.0)]
        {
            // marker frame in the optical frame: facing the camera (z toward it) is a rotation of pi about x
            let r = UnitQuaternion::from_euler_angles(std::f64::consts::PI + f64::to_radians(tilt_deg), 0.0, 0.0)
                * UnitQuaternion::from_euler_angles(0.0, 0.0, f64::to_radians(yaw_deg));
            let t = Vector3::new(off, if yaw_deg == 0.0 { 0.0 } else { 0.005 }, 0.2);
            let obj = [(-h, h), (h, h), (h, -h), (-h, -h)];
            let px: Vec<(f32, f32)> = obj
                .iter()
                .map(|&(x, y)| {
                    let p = t + r * Vector3::new(x, y, 0.0);
                    let (u, v) = k.project([p.x, p.y, p.z]).unwrap();
                    (u as f32, v as f32)
                })
                .collect();
            let det = Detection { id: 3, corners: [px[0], px[1], px[2], px[3]] };
            let p = estimate_pose(&det, side, &k).unwrap();
            assert!((p.position - t).norm() < 1e-4, "tilt {tilt_deg}: {:?}", p.position);
            let n_err = p.normal().angle(&(r * Vector3::z())).to_degrees();
            assert!(n_err < 0.05, "tilt {tilt_deg} yaw {yaw_deg}: normal off by {n_err} deg");
            assert!(p.normal().z < 0.0, "normal must face the camera");
            assert!(p.rotation.angle_to(&r).to_degrees() < 0.1, "tilt {tilt_deg} yaw {yaw_deg}: in-plane rotation");
            assert!(p.reprojection_px < 0.01);
        }
        let det = Detection { id: 3, corners: [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] };
        assert!(matches!(estimate_pose(&det, 0.0, &k), Err(ArucoError::Side(_))));
    }
}
