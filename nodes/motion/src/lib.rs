//! Motion library: inverse kinematics on a URDF chain (damped least squares, joint limits respected,
//! a reachability verdict with a reason), straight-line Cartesian plans timed for the arm, and helpers for
//! camera viewpoints. No DDS here but in `client` (the callers' side of the node); `main.rs` is the motion
//! node around it.
pub mod client;
pub mod ik;
pub mod plan;
pub use client::MotionClient;
pub use ik::{look_down, Chain, IkError, IkOptions, IkSolution};
pub use plan::{plan_joint, plan_line, Plan, PlanError, PlanOptions};

pincer_common::node_config! {
    /// The motion node's parameters (`config/motion.yaml`).
    pub struct MotionConfig {
        /// the robot description
        urdf: String = "urdf/baxter_right_arm.urdf".into(),
        /// the frame goals are given in
        base_frame: String = "base".into(),
        /// the tip a goal without one moves: right_gripper or right_hand_camera_optical
        default_tip: String = "right_gripper".into(),
        /// straight lines: one IK waypoint per this much tip travel, m
        waypoint_spacing_m: f64 = 0.01,
        /// m/s (a goal may ask for less, or up to 4x more)
        max_tip_speed: f64 = 0.25,
        /// rad/s, every joint
        max_joint_speed: f64 = 1.5,
        /// rad between waypoints; more means the IK changed branch: refused
        max_joint_step: f64 = 0.25,
        /// shortest move, s
        min_duration_s: f64 = 0.15,
        /// IK position tolerance, m
        position_tol_m: f64 = 5e-4,
        /// IK orientation tolerance, rad
        orientation_tol_rad: f64 = 3e-3,
        /// reached: every joint this close to the plan's last point, rad
        arrive_tol_rad: f64 = 3e-3,
        /// failed: not there this long after the plan's duration, sim s
        arrive_timeout_s: f64 = 3.0,
    }
}

impl MotionConfig {
    /// Parameters fixed at start-up: the robot and its base frame. The others may be set while the node runs and
    /// apply from the next goal.
    pub const READ_ONLY: [&'static str; 2] = ["urdf", "base_frame"];
}

impl pincer_common::config::Validate for MotionConfig {
    fn validate(&self) -> Result<(), String> {
        pincer_common::config::one_of("default_tip", &self.default_tip, &["right_gripper", "right_hand_camera_optical"])?;
        pincer_common::config::positive(&[
            ("waypoint_spacing_m", self.waypoint_spacing_m),
            ("max_tip_speed", self.max_tip_speed),
            ("max_joint_speed", self.max_joint_speed),
            ("max_joint_step", self.max_joint_step),
            ("min_duration_s", self.min_duration_s),
            ("position_tol_m", self.position_tol_m),
            ("orientation_tol_rad", self.orientation_tol_rad),
            ("arrive_tol_rad", self.arrive_tol_rad),
            ("arrive_timeout_s", self.arrive_timeout_s),
        ])
    }
}
