//! Forward kinematics from a URDF (urdf-rs + nalgebra), like robot_state_publisher.
use anyhow::{anyhow, bail, Context as _, Result};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use std::collections::HashMap;
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointKind {
    Fixed,
    Revolute,
    Continuous,
    Prismatic,
}

#[derive(Debug, Clone)]
pub struct Joint {
    pub name: String,
    pub parent: String,
    pub child: String,
    pub kind: JointKind,
    pub origin: Isometry3<f64>,
    pub axis: Unit<Vector3<f64>>,
    pub lower: f64,
    pub upper: f64,
    pub velocity: f64,
    /// (joint it follows, multiplier, offset)
    pub mimic: Option<(String, f64, f64)>,
}

/// A kinematic tree: links, joints, and for each link the joint that carries it.
#[derive(Debug, Clone)]
pub struct Robot {
    pub name: String,
    pub root: String,
    pub joints: Vec<Joint>,
    parent_joint: HashMap<String, usize>,
}

fn origin(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let t = Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]);
    // URDF rpy: fixed axes x, y, z, i.e. R = Rz(yaw) Ry(pitch) Rx(roll), nalgebra's euler convention
    Isometry3::from_parts(t, UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]))
}

impl Robot {
    pub fn from_file(path: &Path) -> Result<Robot> {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read URDF {}", path.display()))?;
        Robot::from_str(&text).with_context(|| format!("in URDF {}", path.display()))
    }

    pub fn from_str(text: &str) -> Result<Robot> {
        let r = urdf_rs::read_from_string(text).map_err(|e| anyhow!("URDF parse error: {e}"))?;
        let mut joints = Vec::new();
        let mut parent_joint = HashMap::new();
        for j in &r.joints {
            let kind = match j.joint_type {
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                ref other => bail!("joint {}: type {other:?} not supported", j.name),
            };
            let a = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
            if a.norm() < 1e-9 && kind != JointKind::Fixed {
                bail!("joint {} has a zero axis", j.name);
            }
            let axis = if a.norm() < 1e-9 { Vector3::z_axis() } else { Unit::new_normalize(a) };
            if parent_joint.insert(j.child.link.clone(), joints.len()).is_some() {
                bail!("link {} has two parent joints", j.child.link);
            }
            joints.push(Joint {
                name: j.name.clone(),
                parent: j.parent.link.clone(),
                child: j.child.link.clone(),
                kind,
                origin: origin(&j.origin),
                axis,
                lower: j.limit.lower,
                upper: j.limit.upper,
                velocity: j.limit.velocity,
                mimic: j.mimic.as_ref().map(|m| (m.joint.clone(), m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0))),
            });
        }
        let roots: Vec<_> = r.links.iter().filter(|l| !parent_joint.contains_key(&l.name)).map(|l| l.name.clone()).collect();
        if roots.len() != 1 {
            bail!("URDF must have exactly one root link, found {roots:?}");
        }
        Ok(Robot { name: r.name, root: roots[0].clone(), joints, parent_joint })
    }

    pub fn joint(&self, name: &str) -> Option<&Joint> {
        self.joints.iter().find(|j| j.name == name)
    }

    /// Movable joints (not fixed, not mimic) in URDF order.
    pub fn active_joints(&self) -> Vec<&Joint> {
        self.joints.iter().filter(|j| j.kind != JointKind::Fixed && j.mimic.is_none()).collect()
    }

    pub fn has_link(&self, link: &str) -> bool {
        link == self.root || self.parent_joint.contains_key(link)
    }

    fn joint_value(&self, j: &Joint, q: &HashMap<String, f64>) -> f64 {
        match &j.mimic {
            Some((src, m, o)) => q.get(src).copied().unwrap_or(0.0) * m + o,
            None => q.get(&j.name).copied().unwrap_or(0.0),
        }
    }

    /// Transform from the parent link to the child link of joint `j` at position `q`.
    pub fn joint_transform(&self, j: &Joint, q: &HashMap<String, f64>) -> Isometry3<f64> {
        let v = self.joint_value(j, q);
        let motion = match j.kind {
            JointKind::Fixed => Isometry3::identity(),
            JointKind::Revolute | JointKind::Continuous => {
                Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&j.axis, v))
            }
            JointKind::Prismatic => Isometry3::from_parts(Translation3::from(j.axis.into_inner() * v), UnitQuaternion::identity()),
        };
        j.origin * motion
    }

    /// Pose of `link` in the root frame; joints missing from `q` are at zero.
    pub fn link_pose(&self, link: &str, q: &HashMap<String, f64>) -> Result<Isometry3<f64>> {
        let mut t = Isometry3::identity();
        let mut cur = link.to_string();
        let mut guard = 0;
        while cur != self.root {
            let &ji = self.parent_joint.get(&cur).ok_or_else(|| anyhow!("unknown link '{link}'"))?;
            let j = &self.joints[ji];
            t = self.joint_transform(j, q) * t;
            cur = j.parent.clone();
            guard += 1;
            if guard > 1000 {
                bail!("kinematic loop at {link}");
            }
        }
        Ok(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot() -> Robot {
        Robot::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../urdf/baxter_right_arm.urdf")).unwrap()
    }

    #[test]
    fn baxter_chain_and_limits() {
        let r = robot();
        assert_eq!(r.root, "base");
        let names: Vec<_> = r.active_joints().iter().map(|j| j.name.clone()).collect();
        assert_eq!(&names[..7], &["right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2"]);
        let e1 = r.joint("right_e1").unwrap();
        assert!((e1.lower + 0.05).abs() < 1e-9 && (e1.upper - 2.618).abs() < 1e-9);
        // 55 mm total stroke: two fingers of 27.5 mm
        let f = r.joint("right_gripper_l_finger_joint").unwrap();
        assert!((f.upper - f.lower - 0.0275).abs() < 1e-9);
        assert!(r.joint("right_gripper_r_finger_joint").unwrap().mimic.is_some());
    }

    #[test]
    fn zero_pose_offsets_match_baxter() {
        // s0 sits 0.055695 m along the arm mount's x axis, which is yawed -45 degrees at (0.024645, -0.219645, 0.118588)
        let r = robot();
        let q = HashMap::new();
        let s0 = r.link_pose("right_upper_shoulder", &q).unwrap().translation.vector;
        let c = std::f64::consts::FRAC_1_SQRT_2 * 0.055695;
        let want = Vector3::new(0.024645 + c, -0.219645 - c, 0.118588 + 0.011038);
        assert!((s0 - want).norm() < 1e-4, "s0 at {s0:?}");
        // the gripper point is 0.11 m along the hand's z axis
        let hand = r.link_pose("right_hand", &q).unwrap();
        let g = r.link_pose("right_gripper", &q).unwrap();
        let local = hand.inverse() * g;
        assert!((local.translation.vector - Vector3::new(0.0, 0.0, 0.11)).norm() < 1e-9);
    }

    #[test]
    fn mimic_finger_follows() {
        let r = robot();
        let mut q = HashMap::new();
        q.insert("right_gripper_l_finger_joint".to_string(), 0.01);
        let l = r.link_pose("right_gripper_l_finger", &q).unwrap();
        let rr = r.link_pose("right_gripper_r_finger", &q).unwrap();
        let hand = r.link_pose("right_hand", &q).unwrap();
        let (l, rr) = ((hand.inverse() * l).translation.vector, (hand.inverse() * rr).translation.vector);
        assert!((l.y - 0.01).abs() < 1e-9 && (rr.y + 0.01).abs() < 1e-9);
    }

    #[test]
    fn bad_urdf_is_an_error() {
        assert!(Robot::from_str("<robot name='x'><link name='a'/><link name='b'/></robot>").is_err());
        assert!(Robot::from_str("not xml").is_err());
    }
}
