//! Pinhole back-projection (x/X = f/Z with the camera's own fx, fy, cx, cy) of an image pixel onto a
//! horizontal plane of the base frame, and the grasp it implies: position, yaw from the object's
//! minimum-area rectangle (the fingers close across the narrow side), and the jaw width needed.
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use pincer_common::image::Pinhole;
use std::f64::consts::{FRAC_PI_2, PI};
use thiserror::Error;

pub mod draw;
pub mod parallax;

pincer_common::node_config! {
    /// The projection node's parameters (`config/projection.yaml`).
    pub struct ProjectionConfig {
        /// the board's top in the base frame, m (config/scene.yaml)
        board_plane_z: f64 = pincer_common::scene::Scene::defaults().board_plane_z,
        /// without a marker or a height from parallax the pixel is projected onto the board plane raised by this, m
        grasp_height: f64 = 0.015,
        /// a marker gives the depth only when it is this large in the image (mean side, px) ...
        marker_min_side_px: f64 = 40.0,
        /// ... and its plane lies between the board and this height above it, m
        max_object_height: f64 = 0.20,
        /// the grasp pixel: centroid, or grasp_point (the best of grasp_point's candidates, per frame)
        pixel_source: String = "centroid".into(),
        /// the plan's best this many grasps are drawn on the debug image (the chosen one in yellow)
        plan_draw_top: u32 = 3,
        /// the frame targets are given in
        base_frame: String = "base".into(),
        /// the camera pose is taken from /tf within this of the image stamp, s
        tf_tolerance_s: f64 = 0.1,
        /// publish the annotated debug image
        debug_image: bool = true,
        /// its encoding: jpeg or png
        debug_format: String = "jpeg".into(),
        /// JPEG quality 1..100
        debug_jpeg_quality: u32 = 80,
        /// period of the /diagnostics status, wall s
        diagnostics_period_s: f64 = 1.0,
    }
}

impl ProjectionConfig {
    /// Parameters fixed at start-up: the scene's shared board plane, the frame targets are in, the diagnostics
    /// period. The others may be set while the node runs and apply from the next frame.
    pub const READ_ONLY: [&'static str; 3] = ["board_plane_z", "base_frame", "diagnostics_period_s"];
}

impl pincer_common::config::Validate for ProjectionConfig {
    fn validate(&self) -> Result<(), String> {
        use pincer_common::config::{non_negative, one_of, positive};
        one_of("pixel_source", &self.pixel_source, &["centroid", "grasp_point"])?;
        one_of("debug_format", &self.debug_format, &["jpeg", "png"])?;
        if !(1..=100).contains(&self.debug_jpeg_quality) {
            return Err(format!("debug_jpeg_quality must be 1..100, got {}", self.debug_jpeg_quality));
        }
        non_negative(&[("grasp_height", self.grasp_height), ("max_object_height", self.max_object_height), ("tf_tolerance_s", self.tf_tolerance_s)])?;
        positive(&[("diagnostics_period_s", self.diagnostics_period_s), ("marker_min_side_px", self.marker_min_side_px)])?;
        if !self.board_plane_z.is_finite() {
            return Err(format!("board_plane_z must be finite, got {}", self.board_plane_z));
        }
        Ok(())
    }
}

/// The height in base of a detected marker's plane, when the marker can be trusted for depth: seen large
/// enough (`min_side_px`, mean side of its corner quadrilateral) and lying between the board and
/// `max_height` above it. A 23 px marker at 0.55 m gave a plane 9 cm off in the graph (IPPE's two
/// solutions are close for small, nearly fronto-parallel markers), hence the guard.
pub fn marker_plane_z(
    cam: &Isometry3<f64>,
    position_optical: &Vector3<f64>,
    corners: &[(f32, f32); 4],
    board_z: f64,
    min_side_px: f64,
    max_height: f64,
) -> Option<f64> {
    let side = (0..4)
        .map(|i| {
            let (a, b) = (corners[i], corners[(i + 1) % 4]);
            ((a.0 - b.0) as f64).hypot((a.1 - b.1) as f64)
        })
        .sum::<f64>()
        / 4.0;
    let z = (cam * nalgebra::Point3::from(*position_optical)).z;
    (side >= min_side_px && z >= board_z - 0.01 && z <= board_z + max_height).then_some(z)
}

#[derive(Debug, Error, PartialEq)]
pub enum ProjectionError {
    #[error("the ray through pixel ({u:.1}, {v:.1}) does not meet the plane z = {plane_z:.3} m in front of the camera")]
    NoIntersection { u: f64, v: f64, plane_z: f64 },
}

/// Where a depth came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthSource {
    Marker,
    Parallax,
    Board,
}

impl DepthSource {
    pub fn name(self) -> &'static str {
        use pincer_common::msg::pincer::GraspTarget as T;
        match self {
            DepthSource::Marker => T::DEPTH_SOURCE_MARKER,
            DepthSource::Parallax => T::DEPTH_SOURCE_PARALLAX,
            DepthSource::Board => T::DEPTH_SOURCE_BOARD,
        }
    }
}

/// The plane the grasp pixel is projected onto, best source first: the marker's, the object's top at its
/// parallax height above the board (`height`, when measured), else the board raised by `grasp_h`.
pub fn grasp_plane(marker_z: Option<f64>, height: Option<f64>, board_z: f64, grasp_h: f64) -> (f64, DepthSource) {
    match (marker_z, height.filter(|h| h.is_finite() && *h >= 0.0)) {
        (Some(z), _) => (z, DepthSource::Marker),
        (None, Some(h)) => (board_z + h, DepthSource::Parallax),
        (None, None) => (board_z + grasp_h, DepthSource::Board),
    }
}

/// The depth Z (along the optical axis) at which the ray through (u, v) meets the horizontal plane
/// `z = plane_z` of the base frame; `cam` is the optical frame's pose in base.
pub fn depth_on_plane(k: &Pinhole, cam: &Isometry3<f64>, u: f64, v: f64, plane_z: f64) -> Result<f64, ProjectionError> {
    let ray = cam.rotation * Vector3::from(k.back_project(u, v, 1.0)); // point at Z = 1, in base orientation
    let dz = plane_z - cam.translation.vector.z;
    let z = dz / ray.z;
    if !(z.is_finite() && z > 0.0) {
        return Err(ProjectionError::NoIntersection { u, v, plane_z });
    }
    Ok(z)
}

/// Back-projects (u, v) at depth Z into the optical frame (x = (u - cx) Z / fx, ...) and then into base.
pub fn to_base(k: &Pinhole, cam: &Isometry3<f64>, u: f64, v: f64, z: f64) -> Vector3<f64> {
    (cam * nalgebra::Point3::from(Vector3::from(k.back_project(u, v, z)))).coords
}

/// Angle folded into (-pi/2, pi/2] (a direction without a sign).
pub fn fold_half_turn(a: f64) -> f64 {
    let mut a = a.rem_euclid(PI);
    if a > FRAC_PI_2 {
        a -= PI;
    }
    a
}

/// Gripper pose at `position`: z straight down, x along `yaw` (the object's long side), y across it.
pub fn grasp_orientation(yaw: f64) -> UnitQuaternion<f64> {
    let z = Vector3::new(0.0, 0.0, -1.0);
    let x = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let y = z.cross(&x);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z])))
}

#[derive(Debug, Clone, PartialEq)]
pub struct Grasp {
    pub pose: Isometry3<f64>,
    pub pixel: (f64, f64),
    pub depth: f64,
    pub plane_z: f64,
    pub source: DepthSource,
    /// long-side direction in base, (-pi/2, pi/2]
    pub yaw: f64,
    /// object size across the jaws (the rectangle's short side on the plane), metres
    pub width: f64,
    /// object length along the long side on the plane, metres
    pub length: f64,
}

/// The grasp for a pixel and the object's minimum-area rectangle (centre, long, short, angle in px/rad),
/// projected on the plane `z = plane_z` in base.
pub fn grasp(
    k: &Pinhole,
    cam: &Isometry3<f64>,
    pixel: (f64, f64),
    rect: &contour::RotRect,
    plane_z: f64,
    source: DepthSource,
) -> Result<Grasp, ProjectionError> {
    let on_plane = |u: f64, v: f64| -> Result<Vector3<f64>, ProjectionError> {
        let z = depth_on_plane(k, cam, u, v, plane_z)?;
        Ok(to_base(k, cam, u, v, z))
    };
    let depth = depth_on_plane(k, cam, pixel.0, pixel.1, plane_z)?;
    let p = to_base(k, cam, pixel.0, pixel.1, depth);
    let (c, s) = (rect.angle.cos(), rect.angle.sin());
    let (cu, cv) = rect.center;
    let (hl, hs) = (rect.long / 2.0, rect.short / 2.0);
    let a = on_plane(cu - c * hl, cv - s * hl)?;
    let b = on_plane(cu + c * hl, cv + s * hl)?;
    let a2 = on_plane(cu + s * hs, cv - c * hs)?;
    let b2 = on_plane(cu - s * hs, cv + c * hs)?;
    let d = b - a;
    let yaw = fold_half_turn(d.y.atan2(d.x));
    let pose = Isometry3::from_parts(Translation3::from(p), grasp_orientation(yaw));
    Ok(Grasp { pose, pixel, depth, plane_z, source, yaw, width: (b2 - a2).xy().norm(), length: d.xy().norm() })
}

/// Difference between two undirected angles, radians in [0, pi/2].
pub fn half_turn_error(a: f64, b: f64) -> f64 {
    fold_half_turn(a - b).abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_marker_wins_then_the_parallax_height_then_the_board() {
        assert_eq!(grasp_plane(Some(-0.1), Some(0.05), -0.2, 0.015), (-0.1, DepthSource::Marker));
        let (z, s) = grasp_plane(None, Some(0.05), -0.2, 0.015);
        assert!((z + 0.15).abs() < 1e-12 && s == DepthSource::Parallax && s.name() == "parallax");
        for h in [None, Some(f64::NAN), Some(-0.01)] {
            let (z, s) = grasp_plane(None, h, -0.2, 0.015);
            assert!((z + 0.185).abs() < 1e-12 && s == DepthSource::Board, "{h:?}");
        }
    }

    fn cam_looking_down(x: f64, y: f64, z: f64) -> Isometry3<f64> {
        // optical x = base +y, optical y = base +x, optical z = base -z (Pincer's start view)
        let r = Matrix3::from_columns(&[Vector3::y(), Vector3::x(), -Vector3::z()]);
        Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)))
    }

    const K: Pinhole = Pinhole { fx: 428.9, fy: 428.9, cx: 319.5, cy: 199.5, width: 640, height: 400 };

    #[test]
    fn pinhole_back_projection_on_the_plane() {
        let cam = cam_looking_down(0.6, -0.3, 0.2);
        // a point 0.3 m below the camera, 5 cm along base y: pixel u = cx + f * 0.05 / 0.3
        let u = K.cx + K.fx * 0.05 / 0.3;
        let z = depth_on_plane(&K, &cam, u, K.cy, -0.1).unwrap();
        assert!((z - 0.3).abs() < 1e-12);
        let p = to_base(&K, &cam, u, K.cy, z);
        assert!((p - Vector3::new(0.6, -0.25, -0.1)).norm() < 1e-12, "{p:?}");
        // a plane above the camera is never met
        assert!(depth_on_plane(&K, &cam, u, K.cy, 0.5).is_err());
    }

    #[test]
    fn grasp_yaw_and_width_from_the_rectangle() {
        let cam = cam_looking_down(0.6, -0.3, 0.2);
        let z = 0.3;
        let px_per_m = K.fx / z;
        // long side along image u (= base y): yaw 90 deg; 60 x 30 mm object
        let rect = contour::RotRect { center: (K.cx, K.cy), long: 0.06 * px_per_m, short: 0.03 * px_per_m, angle: 0.0 };
        let g = grasp(&K, &cam, (K.cx, K.cy), &rect, -0.1, DepthSource::Board).unwrap();
        assert!((half_turn_error(g.yaw, FRAC_PI_2)).to_degrees() < 1e-6, "yaw {}", g.yaw.to_degrees());
        assert!((g.width - 0.03).abs() < 1e-9 && (g.length - 0.06).abs() < 1e-9);
        assert!((g.pose.translation.vector - Vector3::new(0.6, -0.3, -0.1)).norm() < 1e-12);
        // the fingers (gripper y) close across the narrow side: y is along base x here
        let y = g.pose.rotation * Vector3::y();
        assert!(y.x.abs() > 0.999, "{y:?}");
        // rectangle turned 30 deg in the image (toward +v = base +x): long side yaw = 90 - 30 = 60 deg
        let r2 = contour::RotRect { angle: 30f64.to_radians(), ..rect };
        let g2 = grasp(&K, &cam, (K.cx, K.cy), &r2, -0.1, DepthSource::Board).unwrap();
        assert!((half_turn_error(g2.yaw, 60f64.to_radians())).to_degrees() < 1e-6, "yaw {}", g2.yaw.to_degrees());
    }

    #[test]
    fn marker_plane_guard() {
        let cam = cam_looking_down(0.6, -0.3, 0.2);
        let big = [(300.0, 180.0), (360.0, 180.0), (360.0, 240.0), (300.0, 240.0)];
        let small = [(300.0, 180.0), (320.0, 180.0), (320.0, 200.0), (300.0, 200.0)];
        let on_object = Vector3::new(0.0, 0.0, 0.3); // 0.3 m below the camera: z = -0.1 in base
        assert!((marker_plane_z(&cam, &on_object, &big, -0.2, 40.0, 0.2).unwrap() + 0.1).abs() < 1e-12);
        assert_eq!(marker_plane_z(&cam, &on_object, &small, -0.2, 40.0, 0.2), None);
        let below_board = Vector3::new(0.0, 0.0, 0.5);
        assert_eq!(marker_plane_z(&cam, &below_board, &big, -0.2, 40.0, 0.2), None);
    }

    #[test]
    fn folding() {
        assert!((fold_half_turn(PI) - 0.0).abs() < 1e-12);
        assert!((fold_half_turn(-FRAC_PI_2) - FRAC_PI_2).abs() < 1e-12);
        assert!((half_turn_error(179f64.to_radians(), -179f64.to_radians()).to_degrees() - 2.0).abs() < 1e-9);
    }
}
