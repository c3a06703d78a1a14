//! grasp_exec's parameters (`config/grasp_exec.yaml`): one typed struct, and the trial settings built from it.
use crate::machine::TrialConfig;
use crate::planning::GripHeights;
use crate::track::TrackOptions;
use grasp_planner::{Gripper, PlannerParams};
use std::path::PathBuf;

pincer_common::node_config! {
    /// The grasp_exec node's parameters. Units: m, rad, s (sim time), N.
    pub struct GraspExecConfig {
        /// the robot description
        urdf: String = "urdf/baxter_right_arm.urdf".into(),
        /// the board's top in the base frame (config/scene.yaml)
        board_plane_z: f64 = pincer_common::scene::Scene::defaults().board_plane_z,
        /// the grasp pixel is back-projected onto the board plane raised by this
        grasp_height: f64 = 0.015,
        /// right_gripper above the board at the grasp: fingertips 1 mm above it
        tcp_grasp_height: f64 = 0.011,
        /// TCP above the board before the straight descent, for a flat object
        pregrasp_height: f64 = 0.10,
        /// TCP above the board after the lift, for a flat object (a tall one: as far above its grasp)
        lift_height: f64 = 0.10,
        /// finger length above the TCP, to the palm
        finger_above_tcp_m: f64 = 0.08,
        /// fingertips below the TCP
        fingertip_below_tcp_m: f64 = 0.01,
        /// palm and fingertips keep this from the object's top (its parallax height)
        top_clearance_m: f64 = 0.015,
        /// camera height of the approach (reach check)
        approach_height: f64 = 0.35,
        /// m/s for the descent and the lift
        descend_speed: f64 = 0.12,
        /// the grip holds when force > this x the gripper's max force
        force_fraction: f64 = 0.1,
        /// the jaws close with this force limit, N
        grip_force_n: f64 = 20.0,
        /// after a grip that held at the close and lost the object in the lift, the next attempt closes with
        /// this many times the force, up to the gripper's maximum (1: always grip_force_n), in [1, 4]
        regrip_force_step: f64 = 1.5,
        /// the fingers closed further than this gap closed on nothing
        closed_gap_m: f64 = 0.0011,
        /// after the lift the wrist must carry at least this much more force than before the descent (the
        /// held object's weight, N): less, and nothing rose with the hand whatever the fingers feel
        min_load_n: f64 = 0.02,
        /// ... and the object's outline seen after the lift must overlap its outline seen from the pre-grasp (the
        /// same camera pose) by less than this IoU: an object that rose with the hand is nearer the camera and
        /// seen larger, one that stayed on the board is seen as before (0: this check is off)
        lift_unmoved_iou: f64 = 0.8,
        /// the gripper's opening when fully open (config/scene.yaml)
        open_gap_m: f64 = pincer_common::scene::Scene::defaults().open_gap_m,
        /// frames and forces are read this long after the arm stopped; frames in a row this far apart (their stamps)
        settle_s: f64 = 0.25,
        /// grasp pixel: median over this many frames
        observe_frames: u32 = 3,
        /// longest wait for a frame
        frame_timeout_s: f64 = 3.0,
        /// an empty board for this many frames ends the trial: no_object
        no_object_frames: u32 = 3,
        /// longest approach
        approach_timeout_s: f64 = 60.0,
        /// no approach step (feedback) for this long: the approach node is lost
        approach_silence_s: f64 = 25.0,
        /// no answer from the grasp source (grasp_point or tool_id) to any frame for this long, when a frame wait
        /// for it ends empty: the source node is lost (not running, or hung); a restarted one answers well within it.
        /// Counted from the trial's start at the earliest.
        source_silence_s: f64 = 10.0,
        /// longest motion goal
        motion_timeout_s: f64 = 15.0,
        /// longest close of the jaws
        close_timeout_s: f64 = 3.0,
        /// longest trial
        trial_timeout_s: f64 = 240.0,
        /// attempts before the visual-servo fallback, 1..20 (a goal may ask for fewer or more)
        max_attempts: u32 = 5,
        /// grasp_point or tool_id (a Trial goal may choose)
        default_grasp_source: String = "grasp_point".into(),
        /// the approach node's policy: lspi or q
        approach_policy: String = "lspi".into(),
        /// <trial_id>.json per trial
        result_dir: String = "out/trial/results".into(),
        /// SIFT grasp patch: window half side around the grasp pixel, px
        track_half_window_px: u32 = 160,
        /// SIFT matches needed to re-find the patch
        track_min_inliers: u32 = 4,
        /// SIFT contrast threshold, in (0, 1)
        track_contrast: f64 = 0.005,
        /// clearance the object must leave beside each open finger (the grasp's position error)
        grasp_margin_m: f64 = Gripper::default().margin,
        /// finger extent across the jaw line
        finger_width_m: f64 = Gripper::default().finger_width,
        /// finger extent along the jaw line
        finger_thickness_m: f64 = Gripper::default().finger_thickness,
        /// contact normals within this of the jaw line, degrees
        friction_cone_deg: f64 = Gripper::default().friction_cone_deg,
        /// sideways camera move at check_reach that measures the object's height, in [0, 0.1] (0 = off)
        parallax_shift_m: f64 = 0.06,
        /// a parallax height above this (or below -1 cm) is not trusted
        max_object_height: f64 = 0.20,
        /// where a trial with place puts the object down (x, y in the base frame; config/scene.yaml): the centre
        /// of a row of drop spots along x
        drop_zone_xy: [f64; 2] = pincer_common::scene::Scene::defaults().drop_zone_xy,
        /// spots in the row, used in turn (centre first) so that placed objects do not pile up
        drop_slots: u32 = 5,
        /// spacing of the spots
        drop_spacing_m: f64 = 0.07,
        /// the jaws open this far above the height the object was gripped at (it drops the rest)
        place_clearance_m: f64 = 0.03,
        /// after letting go the hand rises straight to this far above the board before it returns to the start view
        place_rise_m: f64 = 0.30,
    }
}

impl pincer_common::config::Validate for GraspExecConfig {
    fn validate(&self) -> Result<(), String> {
        use pincer_common::config::{non_negative, one_of, positive};
        one_of("default_grasp_source", &self.default_grasp_source, &["grasp_point", "tool_id"])?;
        one_of("approach_policy", &self.approach_policy, &["lspi", "q"])?;
        if !(1..=20).contains(&self.max_attempts) {
            return Err(format!("max_attempts must be 1..20, got {}", self.max_attempts));
        }
        if !(self.parallax_shift_m >= 0.0 && self.parallax_shift_m <= 0.1) {
            return Err(format!("parallax_shift_m must be in [0, 0.1], got {}", self.parallax_shift_m));
        }
        if !(1.0..=4.0).contains(&self.regrip_force_step) {
            return Err(format!("regrip_force_step must be in [1, 4], got {}", self.regrip_force_step));
        }
        if !(0.0..=1.0).contains(&self.lift_unmoved_iou) {
            return Err(format!("lift_unmoved_iou must be in [0, 1], got {}", self.lift_unmoved_iou));
        }
        if !(self.track_contrast > 0.0 && self.track_contrast < 1.0) {
            return Err(format!("track_contrast must be in (0, 1), got {}", self.track_contrast));
        }
        if self.observe_frames < 1 || self.no_object_frames < 1 {
            return Err("observe_frames and no_object_frames must be >= 1".into());
        }
        if !self.board_plane_z.is_finite() {
            return Err(format!("board_plane_z must be finite, got {}", self.board_plane_z));
        }
        non_negative(&[
            ("grasp_height", self.grasp_height),
            ("settle_s", self.settle_s),
            ("top_clearance_m", self.top_clearance_m),
            ("place_clearance_m", self.place_clearance_m),
            ("drop_spacing_m", self.drop_spacing_m),
            ("place_rise_m", self.place_rise_m),
        ])?;
        if self.drop_slots < 1 {
            return Err("drop_slots must be >= 1".into());
        }
        if !self.drop_zone_xy.iter().all(|v| v.is_finite()) {
            return Err(format!("drop_zone_xy must be finite, got {:?}", self.drop_zone_xy));
        }
        positive(&[
            ("grip_force_n", self.grip_force_n),
            ("tcp_grasp_height", self.tcp_grasp_height),
            ("pregrasp_height", self.pregrasp_height),
            ("lift_height", self.lift_height),
            ("approach_height", self.approach_height),
            ("descend_speed", self.descend_speed),
            ("force_fraction", self.force_fraction),
            ("closed_gap_m", self.closed_gap_m),
            ("min_load_n", self.min_load_n),
            ("open_gap_m", self.open_gap_m),
            ("frame_timeout_s", self.frame_timeout_s),
            ("approach_timeout_s", self.approach_timeout_s),
            ("approach_silence_s", self.approach_silence_s),
            ("source_silence_s", self.source_silence_s),
            ("motion_timeout_s", self.motion_timeout_s),
            ("close_timeout_s", self.close_timeout_s),
            ("trial_timeout_s", self.trial_timeout_s),
            ("max_object_height", self.max_object_height),
        ])
    }
}

impl GraspExecConfig {
    /// Parameters fixed at start-up: the robot, where records go, and the scene's values that several nodes share
    /// (config/scene.yaml). The others may be set while the node runs and apply from the next trial.
    pub const READ_ONLY: [&'static str; 4] = ["urdf", "result_dir", "board_plane_z", "open_gap_m"];

    /// The trial's settings after the grasp planner's own check of the gripper (a plan of a small box).
    pub fn checked_trial_config(&self) -> Result<TrialConfig, String> {
        let cfg = self.trial_config();
        grasp_planner::plan(
            &grasp_planner::Scene { object: grasp_planner::shapes::rect([0.0, 0.0], 0.02, 0.01, 0.0), ..Default::default() },
            &cfg.gripper,
            &cfg.planner,
        )
        .map_err(|e| format!("grasp planner settings: {e}"))?;
        Ok(cfg)
    }

    /// The trial's settings. The gripper's own checks are the grasp planner's (`checked_trial_config`).
    pub fn trial_config(&self) -> TrialConfig {
        TrialConfig {
            board_z: self.board_plane_z,
            plane_h: self.grasp_height,
            tcp_h: self.tcp_grasp_height,
            heights: GripHeights {
                grasp: self.tcp_grasp_height,
                pregrasp: self.pregrasp_height,
                lift: self.lift_height,
                finger_above_tcp: self.finger_above_tcp_m,
                tip_below_tcp: self.fingertip_below_tcp_m,
                clearance: self.top_clearance_m,
            },
            approach_h: self.approach_height,
            descend_speed: self.descend_speed,
            force_fraction: self.force_fraction,
            grip_force: self.grip_force_n,
            regrip_force_step: self.regrip_force_step,
            closed_gap: self.closed_gap_m,
            min_load: self.min_load_n,
            unmoved_iou: self.lift_unmoved_iou,
            open_gap: self.open_gap_m,
            settle: self.settle_s,
            observe_frames: self.observe_frames as usize,
            frame_timeout: self.frame_timeout_s,
            no_object_frames: self.no_object_frames as usize,
            approach_timeout: self.approach_timeout_s,
            approach_silence: self.approach_silence_s,
            source_silence: self.source_silence_s,
            motion_timeout: self.motion_timeout_s,
            close_timeout: self.close_timeout_s,
            trial_timeout: self.trial_timeout_s,
            max_attempts: self.max_attempts,
            default_source: self.default_grasp_source.clone(),
            policy: self.approach_policy.clone(),
            result_dir: PathBuf::from(&self.result_dir),
            gripper: Gripper {
                open_gap: self.open_gap_m,
                margin: self.grasp_margin_m,
                finger_width: self.finger_width_m,
                finger_thickness: self.finger_thickness_m,
                friction_cone_deg: self.friction_cone_deg,
            },
            planner: PlannerParams::default(),
            parallax_shift: self.parallax_shift_m,
            max_object_height: self.max_object_height,
            track: TrackOptions {
                half_window: self.track_half_window_px.min(i32::MAX as u32) as i32,
                min_inliers: self.track_min_inliers as usize,
                contrast: self.track_contrast,
                ..TrackOptions::default()
            },
            drop_zone: (self.drop_zone_xy[0], self.drop_zone_xy[1]),
            drop_slots: self.drop_slots.max(1),
            drop_spacing: self.drop_spacing_m,
            place_rise: self.place_rise_m,
            place_clearance: self.place_clearance_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pincer_common::params::Params;

    #[test]
    fn the_yaml_file_sets_only_declared_parameters_and_reads_back() {
        let mut p = Params::new(&GraspExecConfig::defaults());
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/grasp_exec.yaml");
        let unknown = p.load_file_known(&path, "grasp_exec").unwrap();
        assert!(unknown.iter().all(|k| k == "use_sim_time"), "{unknown:?}");
        let c = GraspExecConfig::from_params(&p).unwrap();
        assert_eq!(c.trial_config().max_attempts, c.max_attempts);
    }

    #[test]
    fn bad_values_are_refused_with_the_parameter_named() {
        for (set, name) in
            [("max_attempts:=0", "max_attempts"), ("approach_policy:=greedy", "approach_policy"), ("descend_speed:=-1.0", "descend_speed")]
        {
            let mut p = Params::new(&GraspExecConfig::defaults());
            p.apply_override(set).unwrap();
            let e = GraspExecConfig::from_params(&p).unwrap_err().to_string();
            assert!(e.contains(name), "{set}: {e}");
        }
    }

    #[test]
    fn read_only_names_are_parameters_and_the_run_time_check_runs_the_planners() {
        let defaults = GraspExecConfig::defaults();
        for k in GraspExecConfig::READ_ONLY {
            assert!(defaults.iter().any(|(d, _)| *d == k), "{k} is not a parameter");
        }
        let mut p = Params::new(&defaults);
        assert!(GraspExecConfig::from_params(&p).unwrap().checked_trial_config().is_ok());
        // the struct's own checks pass; the planner's gripper check refuses a cone of 90 degrees
        p.apply_override("friction_cone_deg:=90.0").unwrap();
        let e = GraspExecConfig::from_params(&p).unwrap().checked_trial_config().unwrap_err();
        assert!(e.contains("friction_cone_deg"), "{e}");
    }
}
