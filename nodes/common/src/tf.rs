//! A small tf2-style buffer: static and timed transforms from /tf and /tf_static, looked up between
//! any two frames of the tree at (or nearest to) a time.
use crate::msg::{Quaternion, TFMessage, Time, Transform, TransformStamped, Vector3 as V3};
use nalgebra::{Isometry3, Quaternion as Q, Translation3, UnitQuaternion, Vector3};
use std::collections::{HashMap, VecDeque};
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum TfError {
    #[error("frame '{0}' is not in the tf tree (yet)")]
    UnknownFrame(String),
    #[error("frames '{0}' and '{1}' are not connected in the tf tree")]
    NotConnected(String, String),
    #[error("transform to '{frame}' is {age_s:.3} s away from the requested time (tolerance {tol_s:.3} s)")]
    TooOld { frame: String, age_s: f64, tol_s: f64 },
}

pub fn to_iso(t: &Transform) -> Isometry3<f64> {
    let r = &t.rotation;
    Isometry3::from_parts(
        Translation3::new(t.translation.x, t.translation.y, t.translation.z),
        UnitQuaternion::from_quaternion(Q::new(r.w, r.x, r.y, r.z)),
    )
}

pub fn from_iso(p: &Isometry3<f64>) -> Transform {
    let (t, q) = (p.translation.vector, p.rotation.quaternion());
    Transform { translation: V3 { x: t.x, y: t.y, z: t.z }, rotation: Quaternion { x: q.i, y: q.j, z: q.k, w: q.w } }
}

/// Pose message fields from an isometry.
pub fn to_pose(p: &Isometry3<f64>) -> crate::msg::Pose {
    let t = from_iso(p);
    crate::msg::Pose { position: crate::msg::Point { x: t.translation.x, y: t.translation.y, z: t.translation.z }, orientation: t.rotation }
}

pub fn pose_to_iso(p: &crate::msg::Pose) -> Isometry3<f64> {
    let o = &p.orientation;
    Isometry3::from_parts(Translation3::new(p.position.x, p.position.y, p.position.z), UnitQuaternion::from_quaternion(Q::new(o.w, o.x, o.y, o.z)))
}

struct Edge {
    parent: String,
    is_static: bool,
    history: VecDeque<(i64, Isometry3<f64>)>,
}

/// Transforms keyed by child frame (a tree, as tf2 requires).
pub struct TfBuffer {
    edges: HashMap<String, Edge>,
    /// how much history is kept per dynamic frame, nanoseconds
    pub keep_ns: i64,
}

impl Default for TfBuffer {
    fn default() -> Self {
        TfBuffer { edges: HashMap::new(), keep_ns: 2_000_000_000 }
    }
}

impl TfBuffer {
    pub fn insert(&mut self, t: &TransformStamped, is_static: bool) {
        let e = self.edges.entry(t.child_frame_id.clone()).or_insert_with(|| Edge {
            parent: t.header.frame_id.clone(),
            is_static,
            history: VecDeque::new(),
        });
        e.parent = t.header.frame_id.clone();
        e.is_static = is_static;
        let stamp = t.header.stamp.to_nanos();
        if is_static {
            e.history.clear();
        }
        // keep the history sorted by stamp (messages can arrive slightly out of order)
        let pos = e.history.iter().rposition(|(s, _)| *s <= stamp).map(|p| p + 1).unwrap_or(0);
        if pos > 0 && e.history[pos - 1].0 == stamp {
            e.history[pos - 1].1 = to_iso(&t.transform);
        } else {
            e.history.insert(pos, (stamp, to_iso(&t.transform)));
        }
        if let Some(&(newest, _)) = e.history.back() {
            while e.history.len() > 1 && e.history.front().is_some_and(|(s, _)| newest - s > self.keep_ns) {
                e.history.pop_front();
            }
        }
    }

    /// Forgets every dynamic transform, keeping the static ones: on a jump back in time (a simulator started
    /// again from an earlier time) the history would hold newer stamps than every new transform and evict each
    /// new one as too old, as tf2's buffer would; tf2 clears itself then too.
    pub fn clear_dynamic(&mut self) {
        self.edges.retain(|_, e| e.is_static);
    }

    pub fn insert_msg(&mut self, m: &TFMessage, is_static: bool) {
        for t in &m.transforms {
            self.insert(t, is_static);
        }
    }

    pub fn has_frame(&self, f: &str) -> bool {
        self.edges.contains_key(f) || self.edges.values().any(|e| e.parent == f)
    }

    /// child -> parent transform at `time` (None = latest): interpolated between the two stamps around it,
    /// an error when the nearest stamp is further than `tol_ns` away.
    fn edge_at(&self, child: &str, time: Option<i64>, tol_ns: i64) -> Result<(String, Isometry3<f64>), TfError> {
        let e = self.edges.get(child).ok_or_else(|| TfError::UnknownFrame(child.to_string()))?;
        let h = &e.history;
        let last = h.back().ok_or_else(|| TfError::UnknownFrame(child.to_string()))?;
        let Some(t) = time.filter(|_| !e.is_static) else { return Ok((e.parent.clone(), last.1)) };
        let i = h.partition_point(|(s, _)| *s < t);
        let pose = if i == 0 || i == h.len() {
            let (s, p) = if i == 0 { h[0] } else { *last };
            if (s - t).abs() > tol_ns {
                return Err(TfError::TooOld { frame: child.to_string(), age_s: (t - s) as f64 * 1e-9, tol_s: tol_ns as f64 * 1e-9 });
            }
            p
        } else {
            let ((s0, p0), (s1, p1)) = (h[i - 1], h[i]);
            let a = if s1 > s0 { (t - s0) as f64 / (s1 - s0) as f64 } else { 0.0 };
            let tr = p0.translation.vector.lerp(&p1.translation.vector, a);
            let rot = p0.rotation.slerp(&p1.rotation, a);
            Isometry3::from_parts(Translation3::from(tr), rot)
        };
        Ok((e.parent.clone(), pose))
    }

    /// Chain from `frame` up to the root: (frame names, pose of `frame` in each ancestor).
    fn to_root(&self, frame: &str, time: Option<i64>, tol_ns: i64) -> Result<Vec<(String, Isometry3<f64>)>, TfError> {
        let mut out = vec![(frame.to_string(), Isometry3::identity())];
        let mut cur = frame.to_string();
        let mut acc = Isometry3::identity();
        while self.edges.contains_key(&cur) {
            let (parent, p) = self.edge_at(&cur, time, tol_ns)?;
            acc = p * acc;
            out.push((parent.clone(), acc));
            cur = parent;
            if out.len() > 256 {
                break;
            }
        }
        Ok(out)
    }

    /// Pose of `source` in `target` (maps points in `source` to `target`) at `time` (None = latest).
    pub fn lookup(&self, target: &str, source: &str, time: Option<&Time>, tol_s: f64) -> Result<Isometry3<f64>, TfError> {
        for f in [target, source] {
            if !self.has_frame(f) {
                return Err(TfError::UnknownFrame(f.to_string()));
            }
        }
        let t = time.map(|t| t.to_nanos());
        let tol = (tol_s * 1e9) as i64;
        let a = self.to_root(source, t, tol)?;
        let b = self.to_root(target, t, tol)?;
        for (fa, pa) in &a {
            if let Some((_, pb)) = b.iter().find(|(fb, _)| fb == fa) {
                return Ok(pb.inverse() * pa);
            }
        }
        Err(TfError::NotConnected(target.to_string(), source.to_string()))
    }
}

/// Position as a nalgebra vector.
pub fn v3(p: &crate::msg::Point) -> Vector3<f64> {
    Vector3::new(p.x, p.y, p.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::Header;

    fn ts(parent: &str, child: &str, sec: f64, x: f64, yaw: f64) -> TransformStamped {
        let iso = Isometry3::from_parts(Translation3::new(x, 0.0, 0.0), UnitQuaternion::from_euler_angles(0.0, 0.0, yaw));
        TransformStamped {
            header: Header { stamp: Time::from_nanos((sec * 1e9) as i64), frame_id: parent.into() },
            child_frame_id: child.into(),
            transform: from_iso(&iso),
        }
    }

    #[test]
    fn chains_interpolates_and_reports_errors() {
        let mut b = TfBuffer::default();
        b.insert(&ts("world", "base", 0.0, 1.0, 0.0), true);
        b.insert(&ts("base", "arm", 1.0, 0.0, 0.0), false);
        b.insert(&ts("base", "arm", 2.0, 0.2, 0.0), false);
        b.insert(&ts("arm", "cam", 0.0, 0.1, std::f64::consts::FRAC_PI_2), true);
        let t = Time::from_nanos(1_500_000_000);
        let p = b.lookup("world", "cam", Some(&t), 0.1).unwrap();
        assert!((p.translation.vector - Vector3::new(1.2, 0.0, 0.0)).norm() < 1e-12, "{p:?}");
        // inverse direction and a sibling lookup
        let q = b.lookup("cam", "world", Some(&t), 0.1).unwrap();
        assert!((q * p).translation.vector.norm() < 1e-12);
        let latest = b.lookup("base", "cam", None, 0.0).unwrap();
        assert!((latest.translation.vector.x - 0.3).abs() < 1e-12);
        assert!(matches!(b.lookup("world", "nope", None, 0.1), Err(TfError::UnknownFrame(_))));
        let late = Time::from_nanos(5_000_000_000);
        assert!(matches!(b.lookup("world", "cam", Some(&late), 0.5), Err(TfError::TooOld { .. })));
        b.insert(&ts("other_root", "x", 0.0, 0.0, 0.0), true);
        assert!(matches!(b.lookup("world", "x", None, 0.1), Err(TfError::NotConnected(..))));
    }

    #[test]
    fn after_a_jump_back_in_time_only_a_cleared_buffer_takes_the_new_transforms() {
        let mut b = TfBuffer::default();
        b.insert(&ts("world", "base", 0.0, 1.0, 0.0), true);
        b.insert(&ts("base", "arm", 100.0, 0.5, 0.0), false);
        // a simulator started again from 0: its transforms are older than the buffer's newest by far
        b.insert(&ts("base", "arm", 1.0, 0.2, 0.0), false);
        let t = Time::from_nanos(1_000_000_000);
        assert!(b.lookup("world", "arm", Some(&t), 0.1).is_err(), "the new transform was evicted as too old");
        b.clear_dynamic();
        assert!(b.has_frame("base"), "static transforms stay");
        b.insert(&ts("base", "arm", 1.0, 0.2, 0.0), false);
        let p = b.lookup("world", "arm", Some(&t), 0.1).unwrap();
        assert!((p.translation.vector.x - 1.2).abs() < 1e-12, "{p:?}");
    }
}
