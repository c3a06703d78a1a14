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
