//! Motion library: inverse kinematics on a URDF chain (damped least squares, joint limits respected,
//! a reachability verdict with a reason) and helpers for camera viewpoints. No DDS here.
pub mod ik;
pub use ik::{look_down, Chain, IkError, IkOptions, IkSolution};
