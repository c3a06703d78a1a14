//! Pincer's shared library: ROS plumbing ([`ros`], [`params`], [`action`]), message twins ([`msg`]), image and camera
//! conversion ([`image`]) and URDF kinematics ([`kinematics`]). Everything but [`ros`] works without DDS.
pub mod action;
pub mod clock;
pub mod config;
pub mod image;
pub mod kinematics;
pub mod linalg;
pub mod msg;
pub mod names;
pub mod pair;
pub mod params;
pub mod rate;
pub mod ros;
pub mod scene;
pub mod stats;
pub mod tf;

pub use ros::{NodeArgs, PincerNode};
