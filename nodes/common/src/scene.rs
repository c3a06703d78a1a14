//! Scene values shared by several nodes, from their one source, `config/scene.yaml` (compiled in as the
//! defaults; at run time the same file, passed by launch as a params file, or an override, can change them).
use serde::Deserialize;

/// The committed config/scene.yaml.
pub const SCENE_YAML: &str = include_str!("../../../config/scene.yaml");

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Scene {
    /// the workspace board's colour, RGB 0..1
    pub board_rgb: [f64; 3],
    /// the board's top surface in the base frame, m
    pub board_plane_z: f64,
    /// the board's centre and size in the base frame, m
    pub board_center_xy: [f64; 2],
    pub board_size_xy: [f64; 2],
    /// the gripper fully open, m
    pub open_gap_m: f64,
    /// where a pick puts the object down, beside the board (x, y in the base frame), m
    pub drop_zone_xy: [f64; 2],
    /// the hand camera's frame rate in sim time, Hz
    pub camera_hz: f64,
}

#[derive(Deserialize)]
struct Doc {
    #[serde(rename = "/**")]
    all: Section,
}

#[derive(Deserialize)]
struct Section {
    #[serde(rename = "ros__parameters")]
    params: Scene,
}

impl Scene {
    /// The values of the committed config/scene.yaml (a test checks that it parses).
    pub fn defaults() -> Scene {
        serde_yaml::from_str::<Doc>(SCENE_YAML).map(|d| d.all.params).unwrap_or_else(|e| panic!("config/scene.yaml: {e}"))
    }
}

/// OpenCV hue (0..180) of an RGB colour (0..1 each), and its saturation and value (0..255).
pub fn opencv_hsv(rgb: [f64; 3]) -> (f64, f64, f64) {
    let [r, g, b] = rgb.map(|c| c.clamp(0.0, 1.0));
    let (max, min) = (r.max(g).max(b), r.min(g).min(b));
    let d = max - min;
    let h = if d <= 0.0 {
        0.0
    } else if max == r {
        60.0 * ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    (h / 2.0, if max > 0.0 { 255.0 * d / max } else { 0.0 }, 255.0 * max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_committed_scene_file_parses_and_hues_match_opencv() {
        let s = Scene::defaults();
        assert!(s.board_rgb.iter().all(|c| (0.0..=1.0).contains(c)));
        // the geometry: a board below the base, in front of it, and a gripper that opens
        assert!(s.board_plane_z < 0.0 && s.board_center_xy[0] > 0.0 && s.board_size_xy.iter().all(|d| *d > 0.1), "{s:?}");
        assert!(s.open_gap_m > 0.02 && s.open_gap_m < 0.2, "{s:?}");
        // OpenCV's own conversion of the same colours
        use opencv::core::{Mat, Vec3b};
        use opencv::prelude::*;
        for rgb in [s.board_rgb, [0.15, 0.60, 0.20], [0.9, 0.1, 0.15], [0.5, 0.5, 0.5]] {
            let px = opencv::core::Scalar::new((rgb[2] * 255.0).round(), (rgb[1] * 255.0).round(), (rgb[0] * 255.0).round(), 0.0);
            let m = Mat::new_rows_cols_with_default(1, 1, opencv::core::CV_8UC3, px).unwrap();
            let mut hsv = Mat::default();
            opencv::imgproc::cvt_color_def(&m, &mut hsv, opencv::imgproc::COLOR_BGR2HSV).unwrap();
            let o = *hsv.at_2d::<Vec3b>(0, 0).unwrap();
            let (h, sat, v) = opencv_hsv(rgb);
            assert!((h - o[0] as f64).abs() <= 1.0 || (h - o[0] as f64).abs() >= 179.0, "{rgb:?}: {h} vs {}", o[0]);
            assert!((sat - o[1] as f64).abs() <= 2.0 && (v - o[2] as f64).abs() <= 1.0, "{rgb:?}");
        }
    }
}
