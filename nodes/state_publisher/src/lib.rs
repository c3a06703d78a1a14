//! state_publisher's library: the TF messages for a robot at a joint state (no DDS here).
use nalgebra::Isometry3;
use pincer_common::kinematics::{JointKind, Robot};
use pincer_common::msg::{Header, Quaternion, Time, Transform, TransformStamped, Vector3};
use std::collections::HashMap;

pincer_common::node_config! {
    /// The state_publisher node's parameters (`config/state_publisher.yaml`).
    pub struct StatePublisherConfig {
        /// the robot description
        urdf_path: String = "urdf/baxter_right_arm.urdf".into(),
        /// the robot's base in the world frame, m (the simulator's base_xyz)
        base_xyz: [f64; 3] = [0.0, 0.0, 0.93],
    }
}

impl pincer_common::config::Validate for StatePublisherConfig {
    fn validate(&self) -> Result<(), String> {
        if self.base_xyz.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(format!("base_xyz must be finite, got {:?}", self.base_xyz))
        }
    }
}

pub fn to_transform(iso: &Isometry3<f64>) -> Transform {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Transform { translation: Vector3 { x: t.x, y: t.y, z: t.z }, rotation: Quaternion { x: q.i, y: q.j, z: q.k, w: q.w } }
}

fn stamped(stamp: &Time, parent: &str, child: &str, iso: &Isometry3<f64>) -> TransformStamped {
    TransformStamped { header: Header { stamp: stamp.clone(), frame_id: parent.into() }, child_frame_id: child.into(), transform: to_transform(iso) }
}

/// /tf_static: `world -> root` plus every fixed joint.
pub fn static_transforms(robot: &Robot, world_to_base: &Isometry3<f64>, stamp: &Time) -> Vec<TransformStamped> {
    let none = HashMap::new();
    let mut v = vec![stamped(stamp, "world", &robot.root, world_to_base)];
    v.extend(
        robot.joints.iter().filter(|j| j.kind == JointKind::Fixed).map(|j| stamped(stamp, &j.parent, &j.child, &robot.joint_transform(j, &none))),
    );
    v
}

/// /tf for the movable joints (mimic joints included) at joint positions `q`.
pub fn moving_transforms(robot: &Robot, q: &HashMap<String, f64>, stamp: &Time) -> Vec<TransformStamped> {
    robot.joints.iter().filter(|j| j.kind != JointKind::Fixed).map(|j| stamped(stamp, &j.parent, &j.child, &robot.joint_transform(j, q))).collect()
}
