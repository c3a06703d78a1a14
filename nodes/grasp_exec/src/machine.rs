//! The grasp trial's state machine, behind the small [`Robot`] trait through which it talks to the arm,
//! the gripper, the camera's perception results and the clock: the node (`main.rs`) implements it over DDS,
//! the unit tests below with a scripted robot. Stages: check_reach -> approach -> observe (retrack on a retry,
//! servo for the fallback) -> descend -> close -> lift -> recheck, with release between attempts.
use crate::planning::{choose, Choice, FailedGrasps, GripHeights};
use crate::select::{self, Seen};
use crate::track::{onto_long_axis, Patch, TrackOptions};
use crate::trial::{grip_holds, median, Attempt, Reason, Stage, TrialRecord};
use grasp_planner::{Gripper, Plan, PlannerParams, Scene, P2};
use motion::look_down;
use nalgebra::{Isometry3, Vector3};
use opencv::core::{Mat, Point, Scalar, Vector as CvVector};
use opencv::prelude::*;
use pincer_common::image::{to_mat, Pinhole};
use pincer_common::msg::pincer::{ApproachResult, GripperState, MotionResult, ObjectFocus, ObjectObservation};
use pincer_common::msg::Image;
use projection::parallax::{outline_height, Axis};
use projection::DepthSource;
use std::path::PathBuf;

/// What the state machine needs of the robot and the perception graph. Every wait is the implementer's,
/// bounded in its (sim) time; None means nothing came in time.
#[allow(async_fn_in_trait)]
pub trait Robot {
    /// the clock, s
    fn now(&self) -> f64;
    /// the hand camera's pose in the base frame now (forward kinematics of the measured joints)
    fn camera(&self) -> Option<Isometry3<f64>>;
    /// the camera's intrinsics (camera_info)
    fn intrinsics(&self) -> Option<Pinhole>;
    /// the first frame stamped at `from` (sim s) or later that has what is asked for: with `source`, that
    /// node's grasp pixel when the object is seen; with `want_image`, the image
    async fn frame(&self, from: f64, source: Option<&str>, want_image: bool) -> Option<Frame>;
    /// whether `source` (grasp_point or tool_id) answered any frame stamped at or after `t`
    fn answered_since(&self, source: &str, t: f64) -> bool;
    /// a motion goal (a pose of `tip`), its result (a failed one when no result came)
    async fn motion(&self, tip: &str, pose: &Isometry3<f64>, straight: bool, speed: f64, check_only: bool) -> MotionResult;
    /// commands the gripper and waits until the fingers stop; the state then, or why there is none (the
    /// command has no reader, or no state came)
    async fn gripper(&self, opening: f64, force_limit: f64) -> Result<GripperState, String>;
    /// the first gripper state stamped at or after `t`, waiting up to `timeout` s
    async fn gripper_after(&self, t: f64, timeout: f64) -> Option<GripperState>;
    /// the magnitude of the force the wrist carries (N) in the first wrench stamped at or after `t`, waiting
    /// up to `timeout` s; None when none came (a robot without the sensor)
    async fn wrist_force_after(&self, t: f64, timeout: f64) -> Option<f64>;
    /// an approach told the object's height (NaN: unknown)
    async fn approach(&self, object_height: f64) -> Option<ApproachResult>;
    /// Asks contour to report object `id` of /pincer/objects as the observation (ObjectFocus::ID_NONE: the largest).
    async fn focus(&self, id: u32);
    /// cancels the motion and approach goals in flight: (an approach was cancelled, a motion was)
    fn cancel_goals(&self) -> (bool, bool);
    /// waits until the arm stands still, up to `timeout` s; false when it did not
    async fn wait_still(&self, timeout: f64) -> bool;
    /// a stage transition (the action's feedback)
    fn event(&self, trial: &str, attempt: u32, stage: Stage, message: String);
    /// the record as of this stage (what a cancel reports)
    fn snapshot(&self, rec: &TrialRecord);
    /// a plan for inspection (the debug image draws it); `clear_plan` empties the last one
    async fn publish_plan(&self, trial: &str, attempt: u32, f: &Frame, pl: &Plan, z: f64, chosen: Option<usize>, height: (f64, f64));
    async fn clear_plan(&self, trial: &str);
    fn log(&self, msg: String);
}

/// The trial settings in force, shared by the state machine and its robot. The node replaces them between
/// trials when its run-time parameters change; a trial reads them as they were at its start.
pub type SharedConfig = pincer_common::config::Shared<TrialConfig>;

/// The trial's settings (grasp_exec's parameters; `config/grasp_exec.yaml` documents each).
#[derive(Debug, Clone)]
pub struct TrialConfig {
    pub board_z: f64,
    pub plane_h: f64,
    pub tcp_h: f64,
    pub heights: GripHeights,
    pub approach_h: f64,
    pub descend_speed: f64,
    pub force_fraction: f64,
    pub grip_force: f64,
    /// after a grip that held at the close and lost the object in the lift, the next attempt closes with this
    /// many times the force, up to the gripper's maximum (1: always grip_force)
    pub regrip_force_step: f64,
    pub closed_gap: f64,
    /// the least load the wrist must gain in the lift (the held object's weight, N)
    pub min_load: f64,
    /// the least overlap (IoU) of the object's outlines seen from the pre-grasp and after the lift, at the same
    /// camera pose, that means it stayed on the board (0: not checked)
    pub unmoved_iou: f64,
    pub open_gap: f64,
    pub settle: f64,
    pub observe_frames: usize,
    pub frame_timeout: f64,
    pub no_object_frames: usize,
    pub approach_timeout: f64,
    /// the approach node sends a step (feedback) at least this often; silence this long means it is gone
    pub approach_silence: f64,
    /// the grasp source answers some frame at least this often; silence this long means it is gone
    pub source_silence: f64,
    pub motion_timeout: f64,
    pub close_timeout: f64,
    pub trial_timeout: f64,
    pub max_attempts: u32,
    pub default_source: String,
    pub policy: String,
    pub result_dir: PathBuf,
    pub gripper: Gripper,
    pub planner: PlannerParams,
    pub parallax_shift: f64,
    pub max_object_height: f64,
    pub track: TrackOptions,
    /// where a placed object is put down: (x, y) in the base frame, beside the board: the centre of a row of
    /// `drop_slots` spots `drop_spacing` apart along x, used in turn (centre first) so objects are not piled up
    pub drop_zone: (f64, f64),
    pub drop_slots: u32,
    pub drop_spacing: f64,
    /// after letting go the hand rises straight to this far above the board before it turns back to the board
    pub place_rise: f64,
    /// the jaws open this far above the height the object was gripped at, m
    pub place_clearance: f64,
}

/// The state machine over a robot.
pub struct Machine<R: Robot> {
    pub robot: R,
    cfg: SharedConfig,
    /// the first node of this trial that stopped answering (motion, approach, the gripper's state), if any
    lost: std::sync::Mutex<Option<String>>,
    /// objects put down so far: the next place goes to the next drop spot
    places: std::sync::atomic::AtomicU32,
    /// the sim time the trial in flight began at (a source's silence counts from it at the earliest)
    started: std::sync::Mutex<f64>,
    /// the earliest stamp of the next frame while nothing moved since the last one: that frame's stamp +
    /// settle (None: the arm or the gripper moved, the next frame is taken settle after now)
    next_frame: std::sync::Mutex<Option<f64>>,
}

impl<R: Robot> Machine<R> {
    /// The machine with the settings `cfg` (which the caller may `set` between trials).
    pub fn new(robot: R, cfg: SharedConfig) -> Self {
        let started = std::sync::Mutex::new(f64::NEG_INFINITY);
        let next_frame = std::sync::Mutex::new(None);
        Machine { robot, cfg, lost: std::sync::Mutex::new(None), places: std::sync::atomic::AtomicU32::new(0), started, next_frame }
    }
    /// The settings in force.
    pub fn cfg(&self) -> std::sync::Arc<TrialConfig> {
        self.cfg.get()
    }
    fn mark_lost(&self, what: String) {
        let mut l = self.lost.lock().unwrap_or_else(|e| e.into_inner());
        if l.is_none() {
            self.robot.log(format!("node lost: {what}"));
            *l = Some(what);
        }
    }
    fn lost(&self) -> Option<String> {
        self.lost.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
    fn event(&self, trial: &str, attempt: u32, stage: Stage, message: String) {
        self.robot.event(trial, attempt, stage, message)
    }
    /// The next frame with what is asked for, stamped at least settle after the arm or the gripper last moved
    /// (settle after now) or, while nothing moved, settle after the last frame's stamp: frames in a row are
    /// then the same frames of sim time at any real-time factor, however late their results come in.
    async fn frame(&self, source: Option<&str>, want_image: bool) -> Option<Frame> {
        let (now, settle) = (self.robot.now(), self.cfg().settle);
        // a clock that went back (a simulator started again) leaves a stamp ahead of it: counted from now
        let from = self.moved().filter(|&t| t <= now + settle).unwrap_or(now + settle);
        let f = self.robot.frame(from, source, want_image).await;
        if let Some(f) = &f {
            *self.next_frame.lock().unwrap_or_else(|e| e.into_inner()) = Some(f.obs.header.stamp.to_sec() + settle);
        }
        f
    }
    /// Takes the next frame's earliest stamp (None after a movement): the caller's frame sets it anew.
    fn moved(&self) -> Option<f64> {
        self.next_frame.lock().unwrap_or_else(|e| e.into_inner()).take()
    }
    /// The arm or the gripper moved (or may have), or contour was asked for another object: the next frame is
    /// taken settle after now.
    fn moving(&self) {
        *self.next_frame.lock().unwrap_or_else(|e| e.into_inner()) = None;
    }
    /// Asks contour to report object `id`; it does so in the frames after it hears of it (settle after now).
    async fn focus(&self, id: u32) {
        self.robot.focus(id).await;
        self.moving();
    }
    async fn motion(&self, tip: &str, pose: &Isometry3<f64>, straight: bool, speed: f64, check_only: bool) -> MotionResult {
        let r = self.robot.motion(tip, pose, straight, speed, check_only).await;
        self.moving();
        if r.outcome == MotionResult::OUTCOME_LOST {
            self.mark_lost(r.message.clone());
        }
        r
    }
    async fn gripper(&self, opening: f64, force_limit: f64) -> Option<GripperState> {
        let r = self.robot.gripper(opening, force_limit).await.map_err(|e| self.mark_lost(e)).ok();
        self.moving();
        r
    }
    async fn approach(&self, object_height: f64) -> Option<ApproachResult> {
        let r = self.robot.approach(object_height).await;
        self.moving();
        match &r {
            None => {
                let c = self.cfg();
                self.mark_lost(format!(
                    "the approach node stopped answering (no step for {:.0} s, or no result within {:.0} s)",
                    c.approach_silence, c.approach_timeout
                ))
            }
            Some(ar) if ar.outcome == ApproachResult::OUTCOME_NODE_LOST => self.mark_lost(format!("approach: {}", ar.message)),
            Some(_) => {}
        }
        r
    }
    fn camera(&self) -> Option<Isometry3<f64>> {
        self.robot.camera()
    }
    fn intrinsics(&self) -> Option<Pinhole> {
        self.robot.intrinsics()
    }
    #[allow(clippy::too_many_arguments)]
    async fn publish_plan(&self, trial: &str, attempt: u32, f: &Frame, pl: &Plan, z: f64, chosen: Option<usize>, height: (f64, f64)) {
        self.robot.publish_plan(trial, attempt, f, pl, z, chosen, height).await
    }

    /// The object's height above the board from motion parallax, with its one-sigma uncertainty: the camera
    /// moves `parallax_shift` m along its image u, or v for a long outline lying along u ([`Axis::across`]) (height and
    /// orientation kept), towards the object (and, when no top edge matched and that move could have carried
    /// it across the principal point, away from it: [`projection::parallax::parallax_directions`]), and the top's edge (see [`far_edge_match_along`]) is triangulated from the two views
    /// with their FK poses. Returns the estimate (None when unmeasured: no shift asked, the move failed, the
    /// object left the view or touches an edge, or the height falls outside [-1 cm, max_object_height]) and
    /// the newest frame.
    async fn parallax(&self, first: &Frame, k: &Pinhole, cam: &Isometry3<f64>) -> (Option<(f64, f64)>, Frame) {
        let c = self.cfg();
        let none = |f: Frame| (None, f);
        let same = |f: &Frame| Frame {
            obs: f.obs.clone(),
            pixel: f.pixel,
            tool: f.tool.clone(),
            image: None,
            hull: f.hull.clone(),
            others: f.others.clone(),
            objects: f.objects.clone(),
            observed_id: f.observed_id,
        };
        // the observed object alone or the focused one of several, not one cut by an edge
        let ok = |f: &Frame| has_object(&f.obs) && matches!(f.obs.status, ObjectObservation::STATUS_OK | ObjectObservation::STATUS_SEVERAL_BLOBS);
        if c.parallax_shift <= 0.0 || !ok(first) {
            return none(same(first));
        }
        let outline = |f: &Frame| f.obs.contour.iter().map(|p| (p.x as f64, p.y as f64)).collect::<Vec<_>>();
        let a = outline(first);
        // along u, or across a long outline lying along u (Axis::across)
        let axis = Axis::across(first.obs.rect_angle, first.obs.rect_long, first.obs.rect_short);
        let along = |p: &(f64, f64)| if axis == Axis::U { p.0 } else { p.1 };
        let (centre, c0, f, size, cam_axis) = match axis {
            Axis::U => (first.obs.centroid_u, k.cx, k.fx, k.width as f64, Vector3::x()),
            Axis::V => (first.obs.centroid_v, k.cy, k.fy, k.height as f64, Vector3::y()),
        };
        let (lo, hi) = a.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| (l.min(along(p)), h.max(along(p))));
        // the largest shift of the top's image: an object of max_object_height under a camera looking down
        let max_shift = f * c.parallax_shift / (cam.translation.z - c.board_z - c.max_object_height).max(0.05);
        // towards the centre; then, when no top edge matched and that move could have carried it across the
        // principal point, away from it (parallax_directions)
        let dirs = projection::parallax::parallax_directions(centre, lo, hi, c0, size, max_shift, PARALLAX_VIEW_MARGIN_PX);
        let mut latest = same(first);
        for (n, image_dir) in dirs.iter().enumerate() {
            // the camera's +x (+y) moves the image towards -u (-v)
            let shifted =
                Isometry3::from_parts((cam.translation.vector - cam.rotation * cam_axis * (image_dir * c.parallax_shift)).into(), cam.rotation);
            if self.motion("right_hand_camera_optical", &shifted, false, 0.0, false).await.outcome != MotionResult::OUTCOME_REACHED {
                return none(latest);
            }
            // a frame taken while the arm still settles would pair an image with the wrong pose: the pose before
            // and after the frame must agree within 0.2 mm
            let mut got = None;
            for _ in 0..3 {
                let before = self.camera();
                let Some(f) = self.frame(None, false).await else { return none(latest) };
                let after = self.camera();
                match (before, after) {
                    (Some(p), Some(q)) if (p.translation.vector - q.translation.vector).norm() < 2e-4 => {
                        got = Some((f, q));
                        break;
                    }
                    _ => got = None,
                }
            }
            let Some((after, cam2)) = got else { return none(latest) };
            if !ok(&after) {
                return none(after);
            }
            let (m, h) = outline_height(k, cam, &a, &cam2, &outline(&after), axis, c.board_z, c.max_object_height);
            self.robot.log(format!(
                "parallax: camera moved {:.1} mm along image {axis:?}{}, top edge {} over {} rows: height {}",
                (cam2.translation.vector - cam.translation.vector).norm() * 1e3,
                if n > 0 { " (away from the principal point)" } else { "" },
                m.map(|m| format!("{:.1} px (spread {:.1})", (m.b.0 - m.a.0).hypot(m.b.1 - m.a.1), m.spread)).unwrap_or_else(|| "unmatched".into()),
                m.map(|m| m.rows).unwrap_or(0),
                h.map(|(h, s)| format!("{:.1} +- {:.1} mm", h * 1e3, s * 1e3)).unwrap_or_else(|| "not measured".into())
            ));
            if m.is_some() || n + 1 == dirs.len() {
                return (h.map(|(h, s)| (h.max(0.0), s)), after);
            }
            latest = after;
        }
        none(latest)
    }
}

/// Pixels an outline keeps from the image border in a parallax view (contour reports one that touches it as cut).
const PARALLAX_VIEW_MARGIN_PX: f64 = 10.0;

/// One camera frame's view of the object: observation, the chosen source's grasp pixel, the image.
#[derive(Debug, Clone)]
pub struct Frame {
    pub obs: ObjectObservation,
    pub pixel: Option<(f64, f64)>,
    pub tool: Option<String>,
    pub image: Option<Image>,
    pub hull: Vec<(f64, f64)>,
    /// the outlines (pixels) of the other objects in the same frame: the fingers must land clear of them
    pub others: Vec<Vec<(f64, f64)>>,
    /// every object of the frame (contour's /pincer/objects), and the id of the one `obs` describes (0: none)
    pub objects: Vec<Seen>,
    pub observed_id: u32,
}

pub fn has_object(o: &ObjectObservation) -> bool {
    matches!(o.status, ObjectObservation::STATUS_OK | ObjectObservation::STATUS_SEVERAL_BLOBS | ObjectObservation::STATUS_TOUCHES_EDGE)
        && o.area_px > 0.0
}

fn rect_of(o: &ObjectObservation) -> contour::RotRect {
    contour::RotRect { center: (o.rect_center_u, o.rect_center_v), long: o.rect_long, short: o.rect_short, angle: o.rect_angle }
}

/// The object's outline filled: where the grasp patch's keypoints may come from (the tracker grows it).
fn object_mask(o: &ObjectObservation, w: i32, h: i32) -> opencv::Result<Mat> {
    let mut m = Mat::new_rows_cols_with_default(h, w, opencv::core::CV_8UC1, Scalar::all(0.0))?;
    let pts: CvVector<Point> = o.contour.iter().map(|p| Point::new(p.x as i32, p.y as i32)).collect();
    if pts.len() >= 3 {
        let mut polys = CvVector::<CvVector<Point>>::new();
        polys.push(pts);
        opencv::imgproc::fill_poly_def(&mut m, &polys, Scalar::all(255.0))?;
    }
    Ok(m)
}

/// The observed object's outline in the next frame and the camera's pose then (None: no object seen, or no pose).
async fn view_of_object<R: Robot>(ctx: &Machine<R>) -> Option<(ObjectObservation, Isometry3<f64>)> {
    let f = ctx.frame(None, false).await?;
    let cam = ctx.robot.camera()?;
    has_object(&f.obs).then_some((f.obs, cam))
}

/// The IoU of the object's outline seen `now` with its outline `before` (the pre-grasp view), when the camera
/// is back at that pose (within 5 mm and 2 deg); else why the two views do not compare.
fn same_view_iou<R: Robot>(
    ctx: &Machine<R>,
    before: &Option<(ObjectObservation, Isometry3<f64>)>,
    now: &Option<(ObjectObservation, Isometry3<f64>)>,
) -> Result<f64, String> {
    let (b, cam_b) = before.as_ref().ok_or("no object seen from the pre-grasp")?;
    let (now, cam_n) = now.as_ref().ok_or("no object seen after the lift")?;
    let d = cam_n.inverse() * cam_b;
    if d.translation.vector.norm() > 0.005 || d.rotation.angle() > 2f64.to_radians() {
        return Err(format!(
            "the camera {:.1} mm and {:.1} deg from the pre-grasp view",
            d.translation.vector.norm() * 1e3,
            d.rotation.angle().to_degrees()
        ));
    }
    let k = ctx.robot.intrinsics().ok_or("no camera_info")?;
    match outline_iou(b, now, k.width as i32, k.height as i32) {
        Ok(Some(iou)) => Ok(iou),
        Ok(None) => Err("empty outlines".into()),
        Err(e) => Err(format!("outline overlap: {e}")),
    }
}

/// Intersection over union of two observations' filled outlines in a `w` x `h` image (None: both empty).
fn outline_iou(a: &ObjectObservation, b: &ObjectObservation, w: i32, h: i32) -> opencv::Result<Option<f64>> {
    let (ma, mb) = (object_mask(a, w, h)?, object_mask(b, w, h)?);
    let (mut both, mut any) = (Mat::default(), Mat::default());
    opencv::core::bitwise_and(&ma, &mb, &mut both, &opencv::core::no_array())?;
    opencv::core::bitwise_or(&ma, &mb, &mut any, &opencv::core::no_array())?;
    let union = opencv::core::count_non_zero(&any)?;
    Ok((union > 0).then(|| opencv::core::count_non_zero(&both).unwrap_or(0) as f64 / union as f64))
}

/// The yaw equivalent to `yaw` modulo pi nearest `reference` (a parallel gripper is symmetric; this keeps the
/// wrist from turning half a circle).
fn nearest_equivalent(yaw: f64, reference: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let mut y = yaw;
    while y - reference > pi / 2.0 {
        y -= pi
    }
    while y - reference < -pi / 2.0 {
        y += pi
    }
    y
}

pub struct Target {
    position: Vector3<f64>,
    yaw: f64,
    width: f64,
    center: P2,
    angle: f64,
    centroid: P2,
    rank: usize,
}

/// Why an observation gave no target: try again (no frame, no pixel), or end the trial.
enum NoTarget {
    Retry(String),
    NoGrasp(String),
    Exhausted(String),
}

/// Image pixels onto the horizontal plane `plane_z` of the base frame (x, y); None when a ray misses it.
fn on_plane(k: &Pinhole, cam: &Isometry3<f64>, px: impl Iterator<Item = (f64, f64)>, plane_z: f64) -> Option<Vec<P2>> {
    px.map(|(u, v)| {
        projection::depth_on_plane(k, cam, u, v, plane_z).ok().map(|z| {
            let p = projection::to_base(k, cam, u, v, z);
            [p.x, p.y]
        })
    })
    .collect()
}

/// The planner's view of one frame: the object's outline and the board hull on their planes, the priors.
#[allow(clippy::too_many_arguments)]
fn plan_frame(
    k: &Pinhole,
    cam: &Isometry3<f64>,
    f: &Frame,
    object_z: f64,
    board_z: f64,
    priors: &[(f64, f64)],
    gripper: &Gripper,
    params: &PlannerParams,
) -> Result<Plan, String> {
    let outline: Vec<(f64, f64)> = f.obs.contour.iter().map(|q| (q.x as f64, q.y as f64)).collect();
    plan_outline(k, cam, &outline, &f.others, &f.hull, object_z, board_z, priors, gripper, params)
}

/// The planner on one outline (pixels) with `others` as the fingers' obstacles, inside the board's `hull`.
#[allow(clippy::too_many_arguments)]
fn plan_outline(
    k: &Pinhole,
    cam: &Isometry3<f64>,
    outline: &[(f64, f64)],
    others: &[Vec<(f64, f64)>],
    hull: &[(f64, f64)],
    object_z: f64,
    board_z: f64,
    priors: &[(f64, f64)],
    gripper: &Gripper,
    params: &PlannerParams,
) -> Result<Plan, String> {
    let object = on_plane(k, cam, outline.iter().copied(), object_z).ok_or("the outline does not project onto the board")?;
    // the hull is clipped by the image border: only a hull that lies inside the image bounds the fingers
    let (w, h) = (k.width as f64, k.height as f64);
    let clipped = hull.iter().any(|&(u, v)| u <= 1.0 || v <= 1.0 || u >= w - 2.0 || v >= h - 2.0);
    let workspace = if hull.len() >= 3 && !clipped { on_plane(k, cam, hull.iter().copied(), board_z) } else { None };
    let priors = on_plane(k, cam, priors.iter().copied(), object_z).unwrap_or_default();
    // the other objects' outlines on the board plane (their heights are not measured)
    let obstacles = others.iter().filter_map(|o| on_plane(k, cam, o.iter().copied(), board_z)).collect();
    grasp_planner::plan(&Scene { object, obstacles, workspace, priors }, gripper, params).map_err(|e| e.to_string())
}

/// Whether an outline (pixels of the view from `cam`, on the plane `plane_z`) stays wholly in the image of the
/// same camera lowered (or raised) to height `z`, looking straight down with its yaw.
fn stays_in_view(k: &Pinhole, cam: &Isometry3<f64>, outline: &[(f64, f64)], plane_z: f64, z: f64) -> bool {
    let Some(world) = on_plane(k, cam, outline.iter().copied(), plane_z) else { return false };
    let x = cam.rotation * Vector3::x();
    let there = look_down(Vector3::new(cam.translation.x, cam.translation.y, z), x.y.atan2(x.x));
    let (w, h) = (k.width as f64, k.height as f64);
    !world.is_empty()
        && world.iter().all(|p| {
            let q = there.inverse_transform_point(&nalgebra::Point3::new(p[0], p[1], plane_z));
            k.project([q.x, q.y, q.z]).is_some_and(|(u, v)| u >= 0.0 && v >= 0.0 && u <= w - 1.0 && v <= h - 1.0)
        })
}

/// In a view of several objects: ranks them easiest first ([`select::rank`], each planned with the others as
/// obstacles), asks contour to report the first and returns the first frame that does. Every object without a
/// grasp: `no_grasp`, with each one's reason.
async fn select_target<R: Robot>(
    ctx: &Machine<R>,
    rec: &mut TrialRecord,
    first: &Frame,
    k: &Pinhole,
    cam: &Isometry3<f64>,
    pick_last: &[P2],
) -> Result<Frame, (Reason, String)> {
    let c = ctx.cfg();
    let objects = &first.objects;
    let z = c.board_z + c.plane_h;
    let outlines: Vec<Option<Vec<P2>>> =
        if pick_last.is_empty() { vec![] } else { objects.iter().map(|o| on_plane(k, cam, o.contour.iter().copied(), z)).collect() };
    let last = select::picked_last(&outlines, pick_last, c.gripper.open_gap);
    let ranked = select::rank(objects, &last, |i| {
        let others: Vec<Vec<(f64, f64)>> = objects.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, o)| o.contour.clone()).collect();
        plan_outline(k, cam, &objects[i].contour, &others, &first.hull, z, c.board_z, &[], &c.gripper, &c.planner)
    });
    let order = select::summary(&ranked);
    rec.notes.push(format!("{} objects in view, easiest first: {order}", objects.len()));
    ctx.robot.log(format!("trial {}: {} objects in view, easiest first: {order}", rec.trial_id, objects.len()));
    let Some(best) = ranked.first().filter(|r| r.graspable()) else {
        return Err((Reason::NoGrasp, format!("none of the {} objects in view has a grasp: {order}", objects.len())));
    };
    ctx.focus(best.id).await;
    for _ in 0..c.no_object_frames {
        match ctx.frame(None, false).await {
            None => {
                ctx.mark_lost(format!("no camera frames within {:.0} s (camera_ingest, contour)", c.settle + c.frame_timeout));
                return Err((Reason::NodeLost, "no camera frames".into()));
            }
            Some(f) if f.observed_id == best.id && has_object(&f.obs) => return Ok(f),
            Some(_) => {}
        }
    }
    Err((Reason::NoObject, format!("contour did not report the chosen object {} in {} frames", best.id, c.no_object_frames)))
}

/// Before a retry's approach in a view of several objects: the focus goes to the object nearest where the
/// target was last seen (`at`, board plane), which may have a new id after it was pushed.
async fn refocus<R: Robot>(ctx: &Machine<R>, rec: &mut TrialRecord, at: P2) {
    let c = ctx.cfg();
    let (Some(f), Some(k), Some(cam)) = (ctx.frame(None, false).await, ctx.intrinsics(), ctx.camera()) else { return };
    if f.objects.len() < 2 {
        return;
    }
    let points: Vec<Option<P2>> =
        f.objects.iter().map(|o| on_plane(&k, &cam, std::iter::once(o.centroid), c.board_z + c.plane_h).map(|p| p[0])).collect();
    if let Some(i) = select::nearest(&points, at) {
        let id = f.objects[i].id;
        if id != f.observed_id {
            rec.notes.push(format!("retry: the target is now object {id} (nearest where it was last seen)"));
            ctx.focus(id).await;
        }
    }
}

/// After a cancel: the motion and approach goals in flight are cancelled (the arm holds where it is), the
/// gripper opens and the arm is waited for until it stands still. What was done, for the result message.
pub async fn safe_stop<R: Robot>(ctx: &Machine<R>) -> String {
    let (had_approach, had_motion) = ctx.robot.cancel_goals();
    let g = ctx.gripper(ctx.cfg().open_gap, 0.0).await;
    let still = ctx.robot.wait_still(ctx.cfg().motion_timeout).await;
    ctx.moving();
    format!(
        "{}{}gripper {}, arm {}",
        if had_approach { "approach cancelled, " } else { "" },
        if had_motion { "motion cancelled, " } else { "" },
        match g {
            Some(g) if !g.moving => format!("open at {:.1} mm", g.position * 1000.0),
            Some(_) => "still moving".into(),
            None => "state unknown".into(),
        },
        if still { "still" } else { "still moving" }
    )
}

/// Times stages into the record.
struct Stages {
    current: Option<(Stage, f64)>,
    /// the grasp that holds the object: TCP height and hand yaw (what the place stage puts down)
    held: Option<(f64, f64)>,
    /// the grasp of the attempt under way: TCP height and hand yaw
    grip: Option<(f64, f64)>,
    /// the wrist's force at the last pre-grasp, jaws open and empty, arm at rest (None: no wrench sensor)
    tare: Option<f64>,
    /// the camera's pose when the trial began: the place stage returns to it, so that the next trial sees the board
    start_cam: Option<Isometry3<f64>>,
    /// the force the jaws close with: grip_force, raised by regrip_force_step after each drop in the lift
    grip_force: f64,
}
impl Stages {
    async fn enter<R: Robot>(&mut self, ctx: &Machine<R>, rec: &mut TrialRecord, attempt: u32, stage: Stage, msg: String) {
        self.close(ctx, rec);
        self.current = Some((stage, ctx.robot.now()));
        ctx.event(&rec.trial_id, attempt, stage, msg);
        ctx.robot.snapshot(rec);
    }
    fn close<R: Robot>(&mut self, ctx: &Machine<R>, rec: &mut TrialRecord) {
        if let Some((s, t)) = self.current.take() {
            rec.stages.push((s.name().into(), ctx.robot.now() - t));
        }
    }
}

/// The state machine of one trial; returns the reason it ended and a message. Attempts go into `rec`.
/// A trial that lost a node it needs ends at once with `node_lost` (naming the node and the stage), after
/// `safe_stop`; unless it had grasped already.
/// With `place`, a grasped object is then carried to the drop zone and put down there ([`place`]).
/// `pick_last`: points on the board of objects to choose only when no other object with a grasp is in view.
pub async fn run_trial<R: Robot>(
    ctx: &Machine<R>,
    rec: &mut TrialRecord,
    source: &str,
    max_attempts: u32,
    place: bool,
    pick_last: &[P2],
) -> (Reason, String) {
    *ctx.lost.lock().unwrap_or_else(|e| e.into_inner()) = None;
    *ctx.started.lock().unwrap_or_else(|e| e.into_inner()) = ctx.robot.now();
    let mut st = Stages { current: None, held: None, grip: None, tare: None, start_cam: ctx.camera(), grip_force: ctx.cfg().grip_force };
    // a trial starts with no object chosen: the choice is check_reach's, and it ends with the trial
    ctx.focus(ObjectFocus::ID_NONE).await;
    let (reason, mut msg) = trial_body(ctx, rec, source, max_attempts, &mut st, pick_last).await;
    ctx.focus(ObjectFocus::ID_NONE).await;
    if place && reason == Reason::Grasped {
        let attempt = rec.attempts.len() as u32;
        let (placed, note) = place_held(ctx, rec, attempt, &mut st).await;
        rec.placed = Some(placed);
        msg = format!("{msg}; {note}");
    } else if place && ctx.lost().is_none() && !rec.attempts.is_empty() {
        // a pick of a series that failed also ends where the trial began, so the next one sees the board
        back_to_start(ctx, rec, &st).await;
    }
    let stage = st.current.map(|(s, _)| s.name()).unwrap_or("");
    let r = match ctx.lost() {
        Some(lost) if reason != Reason::Grasped => {
            let stopped = safe_stop(ctx).await;
            (Reason::NodeLost, format!("{lost} (stage {stage}); {stopped}"))
        }
        _ => (reason, msg),
    };
    st.close(ctx, rec);
    r
}

async fn trial_body<R: Robot>(
    ctx: &Machine<R>,
    rec: &mut TrialRecord,
    source: &str,
    max_attempts: u32,
    st: &mut Stages,
    pick_last: &[P2],
) -> (Reason, String) {
    let c = ctx.cfg();
    // ---- check_reach: is there an object, and can the camera and the gripper get to it
    st.enter(ctx, rec, 0, Stage::CheckReach, String::new()).await;
    // a new trial has no plan yet: an empty one clears the last trial's from the debug image
    ctx.robot.clear_plan(&rec.trial_id).await;
    ctx.gripper(c.open_gap, 0.0).await;
    let mut seen = None;
    let mut last_status = String::new();
    for _ in 0..c.no_object_frames {
        match ctx.frame(None, false).await {
            None => {
                ctx.mark_lost(format!("no camera frames within {:.0} s (camera_ingest, contour)", c.settle + c.frame_timeout));
                return (Reason::NodeLost, "no camera frames".into());
            }
            Some(f) if has_object(&f.obs) => {
                seen = Some(f);
                break;
            }
            Some(f) => last_status = f.obs.status_text,
        }
    }
    let Some(mut first) = seen else {
        return (Reason::NoObject, format!("no object on the board in {} frames (contour: {last_status})", c.no_object_frames));
    };
    let (Some(k), Some(cam)) = (ctx.intrinsics(), ctx.camera()) else {
        return (Reason::Error, "no calibrated camera_info or joint states".into());
    };
    let several = first.objects.len() > 1;
    if several {
        match select_target(ctx, rec, &first, &k, &cam, pick_last).await {
            Ok(f) => first = f,
            Err(r) => return r,
        }
    }
    let plane = c.board_z + c.plane_h;
    let Ok(g0) = projection::grasp(&k, &cam, (first.obs.centroid_u, first.obs.centroid_v), &rect_of(&first.obs), plane, DepthSource::Board) else {
        return (Reason::Error, "the object's centroid does not project onto the board".into());
    };
    let o = g0.pose.translation.vector;
    let view = look_down(Vector3::new(o.x, o.y, c.board_z + c.approach_h), std::f64::consts::FRAC_PI_2);
    let r = ctx.motion("right_hand_camera_optical", &view, false, 0.0, true).await;
    if r.outcome != MotionResult::OUTCOME_REACHABLE {
        return (Reason::OutOfReach, format!("the camera cannot look down on the object at ({:.3}, {:.3}): {}", o.x, o.y, r.message));
    }
    let grasp = look_down(Vector3::new(o.x, o.y, c.board_z + c.tcp_h), g0.yaw);
    let r = ctx.motion("right_gripper", &grasp, false, 0.0, true).await;
    if r.outcome != MotionResult::OUTCOME_REACHABLE {
        return (Reason::OutOfReach, format!("the gripper cannot reach the object at ({:.3}, {:.3}): {}", o.x, o.y, r.message));
    }
    // the object's height from a sideways camera move, then: can any grasp fit it at all (no margin)?
    let (est, latest) = ctx.parallax(&first, &k, &cam).await;
    let height = est.map(|e| e.0);
    rec.object_height = height.unwrap_or(f64::NAN);
    rec.object_height_sigma = est.map(|e| e.1).unwrap_or(f64::NAN);
    let object_z = c.board_z + height.unwrap_or(c.plane_h);
    // the gripper's heights for this object: the grasp, the pre-grasp above it, the lift's end
    let (grasp_h, pre_h, lift_h) = c.heights.for_object(height);
    if matches!(latest.obs.status, ObjectObservation::STATUS_OK | ObjectObservation::STATUS_SEVERAL_BLOBS) {
        if let Some(cam) = ctx.camera() {
            let loose = Gripper { margin: 0.0, ..c.gripper };
            match plan_frame(&k, &cam, &latest, object_z, c.board_z, &[], &loose, &c.planner) {
                Ok(pl) if pl.grasps.is_empty() => {
                    ctx.publish_plan(&rec.trial_id, 0, &latest, &pl, object_z, None, (rec.object_height, rec.object_height_sigma)).await;
                    return (Reason::NoGrasp, pl.summary());
                }
                Ok(_) => {}
                Err(e) => return (Reason::Error, format!("grasp planner: {e}")),
            }
        }
    }

    // the approach goes down to approach height where the camera is: an object off the centre of a wide view can
    // leave the image on the way, and among several the focus must follow one object; then the camera goes to
    // the approach view over the object first, as on a retry
    let outline: Vec<(f64, f64)> = first.obs.contour.iter().map(|q| (q.x as f64, q.y as f64)).collect();
    let over_first = several || !stays_in_view(&k, &cam, &outline, plane, c.board_z + c.approach_h);
    // the grasp patch is cut from the observed view only when a retry needs it (SIFT on the whole frame takes
    // about 0.5 s, and a first attempt that holds the object never uses it)
    let mut patch: Option<Patch> = None;
    let mut view: Option<PatchView> = None;
    let mut last_seen = o;
    let mut failed = FailedGrasps::default();
    let mut tried: Option<(P2, P2, f64)> = None;
    for attempt in 1..=max_attempts + 1 {
        // the previous attempt's grasp failed (a success returns): remembered where the object lay
        if let Some((centroid, center, angle)) = tried.take() {
            failed.record(centroid, center, angle);
        }
        if let Some(lost) = ctx.lost() {
            return (Reason::NodeLost, lost);
        }
        let fallback = attempt > max_attempts;
        // ---- approach: the learned policy centres the camera over the object (again after a failure)
        st.enter(ctx, rec, attempt, Stage::Approach, String::new()).await;
        if attempt > 1 || over_first {
            // back to the view the policy was trained for (camera yaw 90 deg, approach height) over where the
            // object was last seen: the grasp turned the hand, and the policy's steps assume that view
            let v = look_down(Vector3::new(last_seen.x, last_seen.y, c.board_z + c.approach_h), std::f64::consts::FRAC_PI_2);
            let r = ctx.motion("right_hand_camera_optical", &v, false, 0.0, false).await;
            if r.outcome != MotionResult::OUTCOME_REACHED {
                // refused (no IK solution there) is out of reach; moved and did not arrive is a timeout
                let reason = if r.outcome == MotionResult::OUTCOME_UNREACHABLE { Reason::OutOfReach } else { Reason::Timeout };
                return (reason, format!("could not return to the approach view: {} ({})", r.outcome, r.message));
            }
            refocus(ctx, rec, [last_seen.x, last_seen.y]).await;
        }
        let Some(ar) = ctx.approach(rec.object_height).await else {
            return (Reason::Timeout, format!("no approach result within {:.0} s", c.approach_timeout));
        };
        match ar.outcome.as_str() {
            ApproachResult::OUTCOME_ALIGNED | ApproachResult::OUTCOME_HOVER | ApproachResult::OUTCOME_BUDGET => {}
            ApproachResult::OUTCOME_LOST | ApproachResult::OUTCOME_LEFT_VIEW => {
                return (Reason::NoObject, format!("approach {}: {}", ar.outcome, ar.message))
            }
            ApproachResult::OUTCOME_UNREACHABLE => return (Reason::OutOfReach, format!("approach: {}", ar.message)),
            _ => return (Reason::Timeout, format!("approach {}: {}", ar.outcome, ar.message)),
        }
        let mut a = Attempt { attempt, ..Default::default() };
        if let Some(v) = view.take().filter(|_| !fallback) {
            match Patch::capture(&v.image, &v.mask, v.pixel, &c.track) {
                Ok(pt) => {
                    a.note(format!("grasp patch from attempt {}'s view: {} SIFT keypoints", v.attempt, pt.keypoints()));
                    patch = Some(pt)
                }
                Err(e) => a.note(format!("no grasp patch from attempt {}'s view: {e}", v.attempt)),
            }
        }
        // ---- observe (and on retries re-track the grasp patch; the fallback servos on the optical axis)
        let stage = if fallback {
            Stage::Servo
        } else if patch.is_some() {
            Stage::Retrack
        } else {
            Stage::Observe
        };
        st.enter(ctx, rec, attempt, stage, String::new()).await;
        let target = match observe(ctx, source, stage, (&patch, &mut view), &mut a, rec, object_z, c.board_z + grasp_h, &mut failed).await {
            Ok(t) => t,
            Err(NoTarget::Retry(msg)) => {
                a.outcome = "no_target".into();
                a.note(msg);
                rec.attempts.push(a);
                continue;
            }
            Err(NoTarget::NoGrasp(msg)) => {
                a.outcome = "no_grasp".into();
                a.note(&msg);
                rec.attempts.push(a);
                return (Reason::NoGrasp, msg);
            }
            Err(NoTarget::Exhausted(msg)) => {
                a.outcome = "exhausted".into();
                a.note(&msg);
                rec.attempts.push(a);
                return (Reason::AttemptsExhausted, msg);
            }
        };
        tried = Some((target.centroid, target.center, target.angle));
        a.width = target.width;
        a.grasp_rank = target.rank + 1;
        a.position = [target.position.x, target.position.y, target.position.z];
        last_seen = target.position;
        a.yaw = target.yaw;
        rec.used_fallback = fallback;
        // ---- descend: open, pre-grasp above the target, straight down
        st.enter(
            ctx,
            rec,
            attempt,
            Stage::Descend,
            format!(
                "to ({:.3}, {:.3}) yaw {:.1} deg, width {:.1} mm",
                target.position.x,
                target.position.y,
                target.yaw.to_degrees(),
                target.width * 1e3
            ),
        )
        .await;
        ctx.gripper(c.open_gap, 0.0).await;
        let cam_yaw = ctx
            .camera()
            .map(|t| {
                let x = t.rotation * Vector3::x();
                x.y.atan2(x.x)
            })
            .unwrap_or(0.0);
        // the gripper's x (the jaw line's normal) along the object's long side; the hand yaw nearest the camera's
        let yaw = nearest_equivalent(target.yaw, cam_yaw - std::f64::consts::FRAC_PI_2);
        let pre = look_down(Vector3::new(target.position.x, target.position.y, c.board_z + pre_h), yaw);
        let down = look_down(target.position, yaw);
        let r = ctx.motion("right_gripper", &pre, false, 0.0, false).await;
        if r.outcome != MotionResult::OUTCOME_REACHED {
            let o = if r.outcome == MotionResult::OUTCOME_UNREACHABLE { "unreachable" } else { "timeout" };
            fail_attempt(ctx, rec, st, a, o, format!("pre-grasp: {}", r.message), None).await;
            continue;
        }
        // the wrist's load with open, empty jaws and the arm at rest: what the lift must add to
        st.tare = ctx.robot.wrist_force_after(ctx.robot.now() + c.settle, c.close_timeout).await;
        // the object as seen from here: the lift ends at this pose (GripHeights::for_object), where an object
        // that did not rise with the hand is seen again as it is now
        let before = if c.unmoved_iou > 0.0 { view_of_object(ctx).await } else { None };
        st.grip = Some((target.position.z, yaw));
        let r = ctx.motion("right_gripper", &down, true, c.descend_speed, false).await;
        if r.outcome != MotionResult::OUTCOME_REACHED {
            let o = if r.outcome == MotionResult::OUTCOME_UNREACHABLE { "unreachable" } else { "timeout" };
            if let Some(end) = fail_attempt(ctx, rec, st, a, o, format!("descent: {}", r.message), Some(&pre)).await {
                return end;
            }
            continue;
        }
        // ---- close: the force must exceed force_fraction of the maximum
        st.enter(ctx, rec, attempt, Stage::Close, String::new()).await;
        let Some(gs) = ctx.gripper(0.0, st.grip_force).await else { return (Reason::Timeout, "no gripper state".into()) };
        a.force_closed = gs.force;
        let closed_at = gs.position;
        if !grip_holds(gs.force, gs.max_force, gs.position, c.closed_gap, c.force_fraction) {
            let note = format!("closed to {:.1} mm with {:.1} N (need > {:.1} N)", gs.position * 1e3, gs.force, c.force_fraction * gs.max_force);
            if let Some(end) = fail_attempt(ctx, rec, st, a, "no_force", note, Some(&pre)).await {
                return end;
            }
            continue;
        }
        // ---- lift, then check the force again
        st.enter(ctx, rec, attempt, Stage::Lift, format!("{:.1} N", gs.force)).await;
        let up = look_down(Vector3::new(target.position.x, target.position.y, c.board_z + lift_h), yaw);
        let r = ctx.motion("right_gripper", &up, true, c.descend_speed, false).await;
        if r.outcome != MotionResult::OUTCOME_REACHED {
            // a grip that keeps the hand from rising is not a grasp (a finger pressing the object down)
            if let Some(end) = fail_attempt(ctx, rec, st, a, "lift_blocked", format!("lift: {} ({})", r.outcome, r.message), Some(&pre)).await {
                return end;
            }
            continue;
        }
        st.enter(ctx, rec, attempt, Stage::Recheck, r.outcome.clone()).await;
        let t_check = ctx.robot.now() + c.settle;
        let gs = ctx.robot.gripper_after(t_check, c.close_timeout).await;
        let Some(gs) = gs else { return (Reason::Timeout, "no gripper state after the lift".into()) };
        a.force_lifted = gs.force;
        // the fingers can squeeze something that did not rise (an edge of the object left on the board): the
        // wrist must carry the object's weight
        let load = load_over_tare(ctx, st, t_check).await;
        let load_note = match load {
            Some(l) => format!("wrist load {:+.3} N", l),
            None => "no wrist wrench: load not checked".into(),
        };
        let holds = grip_holds(gs.force, gs.max_force, gs.position, c.closed_gap, c.force_fraction);
        if let Some(l) = load.filter(|&l| holds && l < c.min_load) {
            let note = format!(
                "the jaws hold {:.1} N at {:.1} mm but the wrist carries {:+.3} N more than before the descent (need {:.3} N): nothing rose with the hand",
                gs.force,
                gs.position * 1e3,
                l,
                c.min_load
            );
            if let Some(end) = fail_attempt(ctx, rec, st, a, "not_lifted", note, Some(&pre)).await {
                return end;
            }
            continue;
        }
        // the fingers can also load the wrist without lifting (dragging up the side of a tall object): an object
        // seen after the lift as it was seen from the same pose before the descent stayed on the board
        let now_view = if holds && before.is_some() { view_of_object(ctx).await } else { None };
        // None: the check is off
        let overlap = (c.unmoved_iou > 0.0).then(|| same_view_iou(ctx, &before, &now_view));
        if let Some(&Ok(iou)) = overlap.as_ref().filter(|o| o.as_ref().is_ok_and(|&iou| iou >= c.unmoved_iou)) {
            let note = format!(
                "the jaws hold {:.1} N at {:.1} mm ({load_note}), but the object is seen where it lay: its outline overlaps the one seen from the pre-grasp, the same camera pose, by IoU {iou:.2} (a lifted object is nearer the camera; need < {:.2}): it did not rise with the hand",
                gs.force,
                gs.position * 1e3,
                c.unmoved_iou
            );
            if let Some(end) = fail_attempt(ctx, rec, st, a, "not_lifted", note, Some(&pre)).await {
                return end;
            }
            continue;
        }
        if holds {
            let seen = match overlap {
                None => String::new(),
                Some(Ok(iou)) => format!(", outline IoU with the pre-grasp view {iou:.2}"),
                Some(Err(why)) => format!(", pre-grasp view not compared: {why}"),
            };
            a.outcome = "ok".into();
            a.note(format!("holding with {:.1} N at {:.1} mm (closed at {:.1} mm), {load_note}{seen}", gs.force, gs.position * 1e3, closed_at * 1e3));
            rec.attempts.push(a);
            st.held = st.grip;
            return (Reason::Grasped, format!("attempt {attempt}{}", if fallback { " (visual-servo fallback)" } else { "" }));
        }
        // held at the close, lost in the lift: the object slid out of the jaws (too heavy or too slippery for
        // the force): the next grip closes harder, up to the gripper's maximum
        let mut note = format!("force {:.1} N after the lift", gs.force);
        let harder = (st.grip_force * c.regrip_force_step).min(gs.max_force);
        if harder > st.grip_force {
            note.push_str(&format!("; the next grip closes with {harder:.0} N (was {:.0} N)", st.grip_force));
            st.grip_force = harder;
        }
        if let Some(end) = fail_attempt(ctx, rec, st, a, "dropped", note, Some(&pre)).await {
            return end;
        }
    }
    (Reason::AttemptsExhausted, format!("{max_attempts} attempts and the visual-servo fallback failed"))
}

/// The place stage: the held object carried at lift height to the drop zone beside the board, lowered to
/// `place_clearance` above the height it was gripped at, the jaws opened (placed: the force falls to the
/// no-grip level), the hand raised again. (placed, what happened).
async fn place_held<R: Robot>(ctx: &Machine<R>, rec: &mut TrialRecord, attempt: u32, st: &mut Stages) -> (bool, String) {
    let c = ctx.cfg();
    let Some((tcp_z, yaw)) = st.held else { return (false, "place: no grasp held".into()) };
    let n = ctx.places.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let (x, y) = drop_spot(c.drop_zone, c.drop_slots, c.drop_spacing, n);
    st.enter(ctx, rec, attempt, Stage::Place, format!("to the drop zone ({x:.3}, {y:.3})")).await;
    let lift_z = tcp_z.max(c.board_z + c.heights.lift);
    // a straight line at lift height; where the wrist would have to turn over on the way (an IK branch change),
    // the same grip turned half a turn (a parallel gripper's equivalent), then a joint move
    let mut tried = vec![];
    let mut chosen = None;
    for (yaw, straight) in [(yaw, true), (yaw + std::f64::consts::PI, true), (yaw, false)] {
        let above = look_down(Vector3::new(x, y, lift_z), yaw);
        let r = ctx.motion("right_gripper", &above, straight, 0.0, false).await;
        if r.outcome == MotionResult::OUTCOME_REACHED {
            chosen = Some((yaw, above));
            break;
        }
        tried.push(format!("{} ({})", r.outcome, r.message));
        if r.outcome != MotionResult::OUTCOME_UNREACHABLE {
            break; // it moved and failed: no other way is tried from an unknown pose
        }
    }
    let Some((yaw, _)) = chosen else { return (false, format!("place: the drop zone: {}", tried.join("; "))) };
    let down = look_down(Vector3::new(x, y, tcp_z + c.place_clearance), yaw);
    let r = ctx.motion("right_gripper", &down, true, c.descend_speed, false).await;
    if r.outcome != MotionResult::OUTCOME_REACHED {
        // blocked on the way down (something under the drop zone): the object is let go from here
        rec.notes.push(format!("place: lowering {} ({}), released from there", r.outcome, r.message));
    }
    let g = ctx.gripper(c.open_gap, 0.0).await;
    let t = ctx.robot.now() + c.settle;
    let after = ctx.robot.gripper_after(t, c.close_timeout).await.or(g);
    // straight up well clear of the objects on the board, then back to the view the trial began with (a joint
    // move from lift height swept objects off the board): the next pick starts from a view of the board
    let clear = look_down(Vector3::new(x, y, lift_z.max(c.board_z + c.place_rise)), yaw);
    let _ = ctx.motion("right_gripper", &clear, true, 0.0, false).await;
    // the force falls when the jaws open; what stays in them (wedged) still weighs on the wrist, read above the
    // drop spot with the arm at rest, before the move back
    let stays = load_in_open_jaws(ctx, st).await;
    if let Some(cam) = st.start_cam {
        let r = ctx.motion("right_hand_camera_optical", &cam, false, 0.0, false).await;
        if r.outcome != MotionResult::OUTCOME_REACHED {
            rec.notes.push(format!("place: back to the start view: {} ({})", r.outcome, r.message));
        }
    }
    match after {
        _ if stays.is_some() => {
            (false, format!("place: the object stayed in the open jaws (the wrist carries {:+.3} N more than empty)", stays.unwrap_or(f64::NAN)))
        }
        Some(gs) if gs.force <= c.force_fraction * gs.max_force => {
            (true, format!("placed at ({x:.3}, {y:.3}): force {:.1} N after opening", gs.force))
        }
        Some(gs) => (false, format!("place: the force stayed at {:.1} N after opening", gs.force)),
        None => (false, "place: no gripper state after opening".into()),
    }
}

/// After a failed pick: the camera straight up to at least the approach height, then to the start view.
async fn back_to_start<R: Robot>(ctx: &Machine<R>, rec: &mut TrialRecord, st: &Stages) {
    let c = ctx.cfg();
    let (Some(now), Some(start)) = (ctx.camera(), st.start_cam) else { return };
    let mut up = now;
    up.translation.vector.z = now.translation.vector.z.max(c.board_z + c.approach_h);
    let _ = ctx.motion("right_hand_camera_optical", &up, true, 0.0, false).await;
    let r = ctx.motion("right_hand_camera_optical", &start, false, 0.0, false).await;
    rec.notes.push(format!("after the failed pick, back to the start view: {}", r.outcome));
}

/// The n-th drop spot: the row's centre, then one spacing either side, then two, ... (in turn).
pub fn drop_spot(centre: (f64, f64), slots: u32, spacing: f64, n: u32) -> (f64, f64) {
    let k = (n % slots.max(1)) as i64;
    let offset = if k % 2 == 1 { (k + 1) / 2 } else { -(k / 2) };
    (centre.0 + offset as f64 * spacing, centre.1)
}

/// Ends a failed attempt: its outcome and note, the jaws opened and the hand back at the pre-grasp pose (when
/// the descent had begun), the attempt recorded. When the hand got back there and the wrist still carries a load,
/// the object may have risen with the open jaws: [`close_on_raised`] closes on it, and a grasp is returned.
async fn fail_attempt<R: Robot>(
    ctx: &Machine<R>,
    rec: &mut TrialRecord,
    st: &mut Stages,
    mut a: Attempt,
    outcome: &str,
    note: String,
    pre: Option<&Isometry3<f64>>,
) -> Option<(Reason, String)> {
    a.outcome = outcome.into();
    a.note(note);
    // a lost node ends the trial (run_trial's safe stop): no release moves sent to it
    if let (Some(pre), None) = (pre, ctx.lost()) {
        // a hand that did not get back up may be pressing on something: its load says nothing of the jaws
        if release(ctx, rec, a.attempt, st, pre).await {
            if let Some(load) = load_in_open_jaws(ctx, st).await {
                if let Some(end) = close_on_raised(ctx, rec, st, &mut a, load).await {
                    rec.attempts.push(a);
                    return Some(end);
                }
                release(ctx, rec, a.attempt, st, pre).await;
            }
        }
    }
    rec.attempts.push(a);
    None
}

/// The jaws open and the hand back to the pre-grasp: whether it got there.
async fn release<R: Robot>(ctx: &Machine<R>, rec: &mut TrialRecord, attempt: u32, st: &mut Stages, pre: &Isometry3<f64>) -> bool {
    st.enter(ctx, rec, attempt, Stage::Release, String::new()).await;
    ctx.gripper(ctx.cfg().open_gap, 0.0).await;
    ctx.motion("right_gripper", pre, true, 0.0, false).await.outcome == MotionResult::OUTCOME_REACHED
}

/// The force the wrist carries over its tare (`Stages::tare`) in the first wrench stamped at or after `t`; None
/// without a tare or without a wrench in time.
async fn load_over_tare<R: Robot>(ctx: &Machine<R>, st: &Stages, t: f64) -> Option<f64> {
    ctx.robot.wrist_force_after(t, ctx.cfg().close_timeout).await.zip(st.tare).map(|(l, tare)| l - tare)
}

/// With the jaws open and the arm come to rest: the load the wrist carries over its tare at the pre-grasp when it
/// is at least `min_load` (something hangs in or on the open jaws), else None (also without a wrench sensor).
/// The wrench's magnitude does not depend on the hand's pose, so the tare holds anywhere the hand points down.
async fn load_in_open_jaws<R: Robot>(ctx: &Machine<R>, st: &Stages) -> Option<f64> {
    let c = ctx.cfg();
    // without a tare there is no wrench sensor to wait for
    st.tare?;
    load_over_tare(ctx, st, ctx.robot.now() + c.settle).await.filter(|&l| l >= c.min_load)
}

/// The jaws opened, the hand rose to the pre-grasp and the wrist still carries `load`: the object may have risen
/// wedged in the open jaws. The jaws close on it: a grip that holds with the load still on the wrist is the
/// trial's grasp (the object is off the board, held), returned; otherwise (nothing between the jaws: something
/// else weighs on the hand) None, the attempt's note says so and the caller opens the jaws again.
async fn close_on_raised<R: Robot>(ctx: &Machine<R>, rec: &mut TrialRecord, st: &mut Stages, a: &mut Attempt, load: f64) -> Option<(Reason, String)> {
    let c = ctx.cfg();
    let attempt = a.attempt;
    let what = format!("after the release the wrist still carries {load:+.3} N");
    st.enter(ctx, rec, attempt, Stage::Close, what.clone()).await;
    a.note(format!("{what}: closing on what may have risen in the open jaws"));
    let closed = ctx.gripper(0.0, st.grip_force).await;
    let closed_force = closed.as_ref().map(|g| g.force);
    st.enter(ctx, rec, attempt, Stage::Recheck, String::new()).await;
    let t = ctx.robot.now() + c.settle;
    let gs = ctx.robot.gripper_after(t, c.close_timeout).await.or(closed);
    let held = load_over_tare(ctx, st, t).await;
    match gs {
        Some(g) if grip_holds(g.force, g.max_force, g.position, c.closed_gap, c.force_fraction) && held.is_some_and(|l| l >= c.min_load) => {
            (a.force_closed, a.force_lifted) = (closed_force.unwrap_or(g.force), g.force);
            a.outcome = "ok".into();
            a.note(format!("holding with {:.1} N at {:.1} mm, wrist load {:+.3} N", g.force, g.position * 1e3, held.unwrap_or(f64::NAN)));
            st.held = st.grip;
            Some((Reason::Grasped, format!("attempt {attempt} (closed on the object that rose in the open jaws)")))
        }
        g => {
            let grip = match g {
                Some(g) => format!("{:.1} N at {:.1} mm", g.force, g.position * 1e3),
                None => "no gripper state".into(),
            };
            a.note(format!("nothing held ({grip}); released again"));
            None
        }
    }
}

/// What the grasp patch is cut from when a retry needs it: the observed frame, the object's mask in it and the
/// grasp pixel.
struct PatchView {
    attempt: u32,
    image: Mat,
    mask: Mat,
    pixel: (f64, f64),
}

/// The grasp target of one attempt. Observe: the source's grasp pixel over `observe_frames` frames (median),
/// and the view kept for the grasp patch. Retrack: the patch found again by SIFT (the source's pixel when SIFT
/// fails). Servo: the pixel on the optical axis (the approach has just centred the object there). The outline is
/// planned on the plane `object_z`; the target's TCP goes to `grasp_z`.
async fn observe<R: Robot>(
    ctx: &Machine<R>,
    source: &str,
    stage: Stage,
    (patch, view): (&Option<Patch>, &mut Option<PatchView>),
    a: &mut Attempt,
    rec: &mut TrialRecord,
    object_z: f64,
    grasp_z: f64,
    failed: &mut FailedGrasps,
) -> Result<Target, NoTarget> {
    let c = ctx.cfg();
    let want_image = stage != Stage::Servo;
    let mut frames = vec![];
    for _ in 0..c.observe_frames * 3 {
        // the fallback servos on the centroid: it needs no classifier's answer
        let Some(f) = ctx.frame(if stage == Stage::Servo { None } else { Some(source) }, want_image).await else {
            // a source that answered no frame at all for source_silence s is not running (launch starts tool_id
            // only when named) or hung: the trial ends node_lost naming it instead of spending its attempts
            if stage != Stage::Servo && !ctx.robot.answered_since(source, ctx.robot.now() - c.source_silence) {
                // (a source started with the trial, still loading its model, gets source_silence s from the start)
                let started = *ctx.started.lock().unwrap_or_else(|e| e.into_inner());
                if ctx.robot.now() - started < c.source_silence {
                    continue;
                }
                let hint = if source == "tool_id" { " (launch starts tool_id only when named in --nodes)" } else { "" };
                ctx.mark_lost(format!("{source}: no answer to any frame for {:.0} s: the node is not running or hung{hint}", c.source_silence));
            }
            return Err(NoTarget::Retry(format!("no frame with a {source} answer within {:.0} s", c.frame_timeout)));
        };
        if has_object(&f.obs) && (f.pixel.is_some() || stage == Stage::Servo) {
            frames.push(f);
        }
        if frames.len() >= c.observe_frames {
            break;
        }
    }
    let Some(last) = frames.last() else { return Err(NoTarget::Retry(format!("no {source} grasp pixel in {} frames", c.observe_frames * 3))) };
    let (Some(k), Some(cam)) = (ctx.intrinsics(), ctx.camera()) else {
        return Err(NoTarget::Retry("no calibrated camera_info or joint states".into()));
    };
    if let Some(t) = frames.iter().rev().find_map(|f| f.tool.clone()) {
        rec.tool = t;
    }
    let mut pixel = match stage {
        Stage::Servo => {
            a.pixel_source = "servo".into();
            (k.cx, k.cy)
        }
        _ => {
            a.pixel_source = source.into();
            let us: Vec<f64> = frames.iter().filter_map(|f| f.pixel.map(|p| p.0)).collect();
            let vs: Vec<f64> = frames.iter().filter_map(|f| f.pixel.map(|p| p.1)).collect();
            (median(&us), median(&vs))
        }
    };
    if let Some(img) = last.image.as_ref().and_then(|i| to_mat(i).ok()) {
        let mask = object_mask(&last.obs, img.cols(), img.rows()).unwrap_or_default();
        match (stage, patch.as_ref()) {
            (Stage::Retrack, Some(pt)) => match pt.locate_on(&img, &Mat::default(), &mask) {
                // the tracked patch must land on the object as it is now
                Ok(l) if mask.at_2d::<u8>(l.pixel.1 as i32, l.pixel.0 as i32).map(|v| *v > 0).unwrap_or(false) => {
                    a.pixel_source = "sift".into();
                    pixel = onto_long_axis(l.pixel, &rect_of(&last.obs));
                    a.note(format!("patch re-tracked: {} of {} candidate matches agree ({} distinctive), moved to ({:.0}, {:.0}) px ({:.0}, {:.0} on the long axis), turned {:.1} deg",
                        l.inliers, l.candidates, l.distinctive, l.pixel.0, l.pixel.1, pixel.0, pixel.1, l.angle.to_degrees()));
                }
                Ok(l) => a.note(format!("SIFT match off the object at ({:.0}, {:.0}); using {source}", l.pixel.0, l.pixel.1)),
                Err(e) => a.note(format!("SIFT: {e}; using {source}")),
            },
            (Stage::Observe, _) => *view = Some(PatchView { attempt: a.attempt, image: img, mask, pixel }),
            _ => {}
        }
    }
    // the planner: grasps over the object's outline on the plane of its top, the source's (or SIFT's) pixel as the prior
    let pl = plan_frame(&k, &cam, last, object_z, c.board_z, &[pixel], &c.gripper, &c.planner).map_err(NoTarget::Retry)?;
    let failed_here = failed.for_object(pl.centroid, c.planner.distinct_dist / 2.0);
    let n_failed = failed_here.len();
    let choice = choose(&pl, failed_here, &c.planner);
    let chosen = if let Choice::Grasp(_, rank) = choice { Some(rank) } else { None };
    ctx.publish_plan(&rec.trial_id, a.attempt, last, &pl, object_z, chosen, (rec.object_height, rec.object_height_sigma)).await;
    let (g, rank) = match choice {
        Choice::Grasp(g, rank) => (g, rank),
        Choice::NoGrasp => return Err(NoTarget::NoGrasp(pl.summary())),
        Choice::Exhausted => {
            return Err(NoTarget::Exhausted(format!(
                "all {} distinct grasps failed on the object where it lies ({} failed)",
                pl.grasps.len(),
                n_failed
            )))
        }
    };
    a.note(format!("planner: {}; took {}", pl.summary(), g.reason));
    Ok(Target {
        position: Vector3::new(g.center[0], g.center[1], grasp_z),
        yaw: g.gripper_yaw(),
        width: g.width,
        center: g.center,
        angle: g.angle,
        centroid: pl.centroid,
        rank,
    })
}

#[cfg(test)]
mod tests {
    //! The state machine against a scripted robot: a camera 0.35 m above the board looking straight down at
    //! an outline drawn in pixels, motion that arrives (or refuses), a gripper whose forces the test sets.
    use super::*;
    use pincer_common::msg::pincer::{ApproachResult as AR, MotionResult as MR};
    use pincer_common::msg::{Header, Point32, Time};
    use std::cell::{Cell, RefCell};

    const BOARD_Z: f64 = -0.196;

    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Call {
        /// a motion, gripper or approach goal, or a new focus
        Moved,
        /// a frame asked for from `from`, at `now`, stamped `stamp`
        Frame { from: f64, now: f64, stamp: f64 },
    }

    struct Fake {
        t: Cell<f64>,
        k: Option<Pinhole>,
        cam: Isometry3<f64>,
        /// what every frame shows; None: the camera sends nothing
        obs: Option<ObjectObservation>,
        pixel: Option<(f64, f64)>,
        check_reachable: bool,
        approach: Option<&'static str>,
        /// per close: (force after closing, force after the lift), the last repeated
        forces: Vec<(f64, f64)>,
        /// the jaws' opening after the lift (the object slid out, or settled in them); None: where they closed
        lifted_at: Option<f64>,
        /// the wrist's force with empty jaws, and what a held object adds (None: no wrench sensor)
        wrist: Option<(f64, f64)>,
        /// after the first close the object stays wedged in the jaws, open or shut: its weight on the wrist
        stuck: bool,
        /// the closed fingers slide up the object's side in the lift: the wrist feels their drag, the object stays
        drags: bool,
        lift_blocked: bool,
        /// camera moves (not straight lines) are refused as unreachable
        camera_moves_refused: bool,
        closes: Cell<usize>,
        /// every descent's (x, y, yaw) and the stages in order
        descents: RefCell<Vec<(f64, f64, f64)>>,
        stages: RefCell<Vec<(u32, Stage)>>,
        gripper_at: Cell<f64>,
        cancelled: Cell<bool>,
        /// the motion node dies at the first descent: that goal and every later one get no result
        motion_dies: Cell<bool>,
        /// from the first close on, nothing reads the gripper's commands (its driver went away)
        gripper_unread: Cell<bool>,
        /// other objects' outlines in every frame (pixels)
        others: Vec<Vec<(f64, f64)>>,
        /// a view of several objects (ids 1, 2, ...; empty: `obs` alone) and the one contour is asked to report
        scene: Vec<ObjectObservation>,
        focused: Cell<u32>,
        focus_log: RefCell<Vec<u32>>,
        /// every motion that moved (tip, pose), in order
        moves: RefCell<Vec<(String, Isometry3<f64>)>>,
        /// the grasp source (grasp_point, tool_id) answers nothing at all: it is not running
        source_dead: bool,
        /// the next this many frame waits for the source get nothing, though it answered a moment ago (a restart)
        source_misses: Cell<u32>,
        /// the source answers its first frame at this sim time (it started with the trial and loads its model)
        source_from: f64,
        /// the clock runs on this far after each frame before its results are read (a simulator ahead of the graph)
        frame_lag: f64,
        /// the frame requests and the movements (motion, gripper, approach goals), in order
        calls: RefCell<Vec<Call>>,
        /// the force limit of every close, in order
        close_forces: RefCell<Vec<f64>>,
    }

    /// A box of `long` x `short` m centred `du` m along image u from the image centre, long side along u.
    fn box_obs(k: &Pinhole, long: f64, short: f64, du: f64) -> ObjectObservation {
        let px = |m: f64| m * k.fx / 0.35;
        let (hu, hv, cu) = (px(long) / 2.0, px(short) / 2.0, k.cx + px(du));
        let mut contour = vec![];
        let corners = [(-hu, -hv), (hu, -hv), (hu, hv), (-hu, hv)];
        for i in 0..4 {
            let (a, b) = (corners[i], corners[(i + 1) % 4]);
            for s in 0..20 {
                let f = s as f64 / 20.0;
                contour.push(Point32 { x: (cu + a.0 + f * (b.0 - a.0)) as f32, y: (k.cy + a.1 + f * (b.1 - a.1)) as f32, z: 0.0 });
            }
        }
        ObjectObservation {
            status: ObjectObservation::STATUS_OK,
            status_text: "ok".into(),
            blob_count: 1,
            area_px: 4.0 * hu * hv,
            centroid_u: cu,
            centroid_v: k.cy,
            rect_center_u: cu,
            rect_center_v: k.cy,
            rect_long: 2.0 * hu,
            rect_short: 2.0 * hv,
            rect_angle: 0.0,
            contour,
            ..Default::default()
        }
    }

    impl Fake {
        /// A box of `long` x `short` m at the image centre, long side along image u.
        fn with_box(long: f64, short: f64) -> Fake {
            let k = Pinhole { fx: 410.0, fy: 410.0, cx: 320.0, cy: 200.0, width: 640, height: 400 };
            let obs = box_obs(&k, long, short, 0.0);
            Fake {
                t: Cell::new(0.0),
                k: Some(k),
                cam: look_down(Vector3::new(0.58, -0.30, BOARD_Z + 0.35), std::f64::consts::FRAC_PI_2),
                obs: Some(obs),
                pixel: Some((k.cx, k.cy)),
                check_reachable: true,
                approach: Some(AR::OUTCOME_ALIGNED),
                forces: vec![(10.0, 10.0)],
                lifted_at: None,
                wrist: Some((9.0, 0.5)),
                stuck: false,
                drags: false,
                lift_blocked: false,
                camera_moves_refused: false,
                closes: Cell::new(0),
                descents: RefCell::default(),
                stages: RefCell::default(),
                gripper_at: Cell::new(0.056),
                cancelled: Cell::new(false),
                motion_dies: Cell::new(false),
                gripper_unread: Cell::new(false),
                others: vec![],
                scene: vec![],
                focused: Cell::new(0),
                focus_log: RefCell::default(),
                moves: RefCell::default(),
                source_dead: false,
                source_misses: Cell::new(0),
                source_from: f64::NEG_INFINITY,
                frame_lag: 0.0,
                calls: RefCell::default(),
                close_forces: RefCell::default(),
            }
        }

        /// Boxes (long, short, offset along u, m) side by side, largest first as contour orders them.
        fn with_boxes(boxes: &[(f64, f64, f64)]) -> Fake {
            let mut f = Fake::with_box(boxes[0].0, boxes[0].1);
            let k = f.k.unwrap();
            f.scene = boxes.iter().map(|&(l, s, du)| box_obs(&k, l, s, du)).collect();
            f.scene.sort_by(|a, b| b.area_px.total_cmp(&a.area_px));
            for o in &mut f.scene {
                o.status = ObjectObservation::STATUS_SEVERAL_BLOBS;
                o.blob_count = boxes.len() as u32;
            }
            f
        }
        /// the object in the closed jaws, lifted with the hand
        fn holding(&self) -> bool {
            let closed_on_it = self.gripper_at.get() < 0.05 && self.gripper_at.get() > 0.001 && self.force(true) > 0.0;
            closed_on_it && self.lifted_at.is_none() && !self.drags
        }
        /// `o` as the camera sees it: held in the jaws, nearer the camera, twice as large about the image centre
        fn seen(&self, mut o: ObjectObservation) -> ObjectObservation {
            if self.holding() {
                let k = self.k.unwrap();
                for p in &mut o.contour {
                    (p.x, p.y) = ((2.0 * (p.x as f64 - k.cx) + k.cx) as f32, (2.0 * (p.y as f64 - k.cy) + k.cy) as f32);
                }
                o.area_px *= 4.0;
            }
            o
        }
        fn tick(&self, dt: f64) {
            self.t.set(self.t.get() + dt);
        }
        /// what the scripted camera shows next (ticking the clock as the wait would)
        fn scripted_frame(&self, source: Option<&str>) -> Option<Frame> {
            if source.is_some() && self.t.get() < self.source_from && !self.source_dead {
                // the wait runs out before the source's first answer, or the first answer ends it
                self.tick(3.25);
                if self.t.get() < self.source_from {
                    return None;
                }
            }
            if source.is_some() && (self.source_dead || self.source_misses.get() > 0) {
                // the wait runs out: settle + frame_timeout
                self.source_misses.set(self.source_misses.get().saturating_sub(1));
                self.tick(3.25);
                return None;
            }
            self.tick(0.1);
            if !self.scene.is_empty() {
                // contour's view of several objects: the focused one (else the largest) is the observation
                let i = (self.focused.get() as usize).saturating_sub(1).min(self.scene.len() - 1);
                let obs = self.seen(self.scene[i].clone());
                let outline = |o: &ObjectObservation| o.contour.iter().map(|q| (q.x as f64, q.y as f64)).collect::<Vec<_>>();
                let objects = self
                    .scene
                    .iter()
                    .enumerate()
                    .map(|(j, o)| Seen { id: j as u32 + 1, status: 0, centroid: (o.centroid_u, o.centroid_v), area: o.area_px, contour: outline(o) })
                    .collect();
                let others = self.scene.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, o)| outline(o)).collect();
                let pixel = source.map(|_| (obs.centroid_u, obs.centroid_v));
                return Some(Frame { obs, pixel, tool: None, image: None::<Image>, hull: vec![], others, objects, observed_id: i as u32 + 1 });
            }
            let obs = self.seen(self.obs.clone()?);
            let pixel = if source.is_some() && has_object(&obs) { self.pixel } else { None };
            Some(Frame { obs, pixel, tool: None, image: None::<Image>, hull: vec![], others: self.others.clone(), objects: vec![], observed_id: 0 })
        }
        fn scripted_motion(&self, tip: &str, pose: &Isometry3<f64>, straight: bool, _speed: f64, check_only: bool) -> MotionResult {
            self.tick(0.5);
            let dead = self.motion_dies.get() && (!self.descents.borrow().is_empty() || (straight && pose.translation.z < BOARD_Z + 0.05));
            if dead {
                self.descents.borrow_mut().push((f64::NAN, f64::NAN, f64::NAN));
                return MotionResult {
                    outcome: MR::OUTCOME_LOST.into(),
                    message: "no result from the motion node within 15.0 s".into(),
                    ..Default::default()
                };
            }
            if !check_only {
                self.moves.borrow_mut().push((tip.to_string(), *pose));
            }
            let outcome = if check_only {
                if self.check_reachable {
                    MR::OUTCOME_REACHABLE
                } else {
                    MR::OUTCOME_UNREACHABLE
                }
            } else if tip == "right_gripper" && straight && pose.translation.z < BOARD_Z + 0.05 {
                let x = pose.rotation * Vector3::x();
                self.descents.borrow_mut().push((pose.translation.x, pose.translation.y, x.y.atan2(x.x)));
                MR::OUTCOME_REACHED
            } else if tip == "right_hand_camera_optical" && !straight && self.camera_moves_refused {
                MR::OUTCOME_UNREACHABLE
            } else if tip == "right_gripper" && straight && self.lift_blocked && self.closes.get() > 0 && self.gripper_at.get() < 0.05 {
                MR::OUTCOME_FAILED
            } else {
                MR::OUTCOME_REACHED
            };
            MotionResult { outcome: outcome.into(), message: format!("scripted {outcome}"), ..Default::default() }
        }
        fn scripted_gripper(&self, opening: f64, force_limit: f64) -> Result<GripperState, String> {
            self.tick(0.3);
            if self.gripper_unread.get() && (opening == 0.0 || self.closes.get() > 0) {
                self.closes.set(self.closes.get() + 1);
                return Err("nothing subscribes to the gripper's commands".into());
            }
            if opening > 0.0 {
                self.gripper_at.set(opening);
                return Ok(self.state(0.0));
            }
            self.close_forces.borrow_mut().push(force_limit);
            self.closes.set(self.closes.get() + 1);
            let f = self.force(false);
            // on nothing the jaws shut; on the object they stop at its width
            self.gripper_at.set(if f > 0.0 { 0.02 } else { 0.0005 });
            Ok(self.state(f))
        }
        fn force(&self, after_lift: bool) -> f64 {
            let i = self.closes.get().saturating_sub(1).min(self.forces.len() - 1);
            if after_lift {
                self.forces[i].1
            } else {
                self.forces[i].0
            }
        }
        fn state(&self, force: f64) -> GripperState {
            GripperState {
                header: Header { stamp: Time::from_nanos((self.t.get() * 1e9) as i64), frame_id: String::new() },
                position: self.gripper_at.get(),
                max_position: 0.056,
                force,
                max_force: 40.0,
                force_limit: 20.0,
                moving: false,
                gripping: force > 0.0,
            }
        }
    }

    impl Robot for Fake {
        fn now(&self) -> f64 {
            self.t.get()
        }
        fn camera(&self) -> Option<Isometry3<f64>> {
            Some(self.cam)
        }
        fn intrinsics(&self) -> Option<Pinhole> {
            self.k
        }
        async fn frame(&self, from: f64, source: Option<&str>, _want_image: bool) -> Option<Frame> {
            let now = self.t.get();
            let mut f = self.scripted_frame(source);
            if let Some(f) = &mut f {
                f.obs.header.stamp = Time::from_nanos((self.t.get() * 1e9) as i64);
                self.calls.borrow_mut().push(Call::Frame { from, now, stamp: self.t.get() });
                self.tick(self.frame_lag);
            }
            f
        }
        fn answered_since(&self, _source: &str, t: f64) -> bool {
            !self.source_dead && self.t.get() >= self.source_from.max(t)
        }
        async fn focus(&self, id: u32) {
            self.calls.borrow_mut().push(Call::Moved);
            self.focused.set(id);
            self.focus_log.borrow_mut().push(id);
        }
        async fn motion(&self, tip: &str, pose: &Isometry3<f64>, straight: bool, speed: f64, check_only: bool) -> MotionResult {
            self.calls.borrow_mut().push(Call::Moved);
            self.scripted_motion(tip, pose, straight, speed, check_only)
        }
        async fn gripper(&self, opening: f64, force_limit: f64) -> Result<GripperState, String> {
            self.calls.borrow_mut().push(Call::Moved);
            self.scripted_gripper(opening, force_limit)
        }
        async fn gripper_after(&self, t: f64, _timeout: f64) -> Option<GripperState> {
            self.t.set(self.t.get().max(t));
            if let Some(p) = self.lifted_at.filter(|_| self.gripper_at.get() < 0.05) {
                self.gripper_at.set(p);
            }
            // open jaws hold nothing
            Some(self.state(if self.gripper_at.get() >= 0.05 { 0.0 } else { self.force(true) }))
        }
        async fn wrist_force_after(&self, t: f64, _timeout: f64) -> Option<f64> {
            self.t.set(self.t.get().max(t));
            // the object rose with the hand when the jaws closed on it and the lift was not blocked
            let dragged = self.drags && self.gripper_at.get() < 0.05 && self.closes.get() > 0;
            let wedged = self.stuck && self.closes.get() > 0;
            self.wrist.map(|(empty, weight)| empty + if self.holding() || wedged || dragged { weight } else { 0.0 })
        }
        async fn approach(&self, _object_height: f64) -> Option<ApproachResult> {
            self.calls.borrow_mut().push(Call::Moved);
            self.tick(2.0);
            self.approach.map(|o| AR { outcome: o.into(), message: format!("scripted {o}"), ..Default::default() })
        }
        fn cancel_goals(&self) -> (bool, bool) {
            self.cancelled.set(true);
            (false, true)
        }
        async fn wait_still(&self, _timeout: f64) -> bool {
            true
        }
        fn event(&self, _trial: &str, attempt: u32, stage: Stage, _message: String) {
            self.stages.borrow_mut().push((attempt, stage));
        }
        fn snapshot(&self, _rec: &TrialRecord) {}
        async fn publish_plan(&self, _: &str, _: u32, _: &Frame, _: &Plan, _: f64, _: Option<usize>, _: (f64, f64)) {}
        async fn clear_plan(&self, _trial: &str) {}
        fn log(&self, _msg: String) {}
    }

    fn cfg() -> TrialConfig {
        let gripper = Gripper::default();
        TrialConfig {
            board_z: BOARD_Z,
            plane_h: 0.015,
            tcp_h: 0.011,
            heights: GripHeights { grasp: 0.011, pregrasp: 0.10, lift: 0.10, finger_above_tcp: 0.08, tip_below_tcp: 0.01, clearance: 0.015 },
            approach_h: 0.35,
            descend_speed: 0.12,
            force_fraction: 0.1,
            grip_force: 20.0,
            regrip_force_step: 1.5,
            closed_gap: 0.0011,
            min_load: 0.02,
            unmoved_iou: 0.8,
            open_gap: gripper.open_gap,
            settle: 0.25,
            observe_frames: 3,
            frame_timeout: 3.0,
            no_object_frames: 3,
            approach_timeout: 60.0,
            approach_silence: 25.0,
            source_silence: 10.0,
            motion_timeout: 15.0,
            close_timeout: 3.0,
            trial_timeout: 240.0,
            max_attempts: 5,
            default_source: "grasp_point".into(),
            policy: "lspi".into(),
            result_dir: PathBuf::from("/tmp"),
            gripper,
            planner: PlannerParams::default(),
            parallax_shift: 0.0,
            max_object_height: 0.2,
            track: TrackOptions::default(),
            drop_zone: (0.58, -0.65),
            drop_slots: 5,
            drop_spacing: 0.07,
            place_clearance: 0.03,
            place_rise: 0.30,
        }
    }

    fn run_placing(robot: Fake, max_attempts: u32, place: bool) -> (Reason, String, TrialRecord, Fake) {
        run_with(robot, cfg(), max_attempts, place)
    }

    fn run_with(robot: Fake, cfg: TrialConfig, max_attempts: u32, place: bool) -> (Reason, String, TrialRecord, Fake) {
        let m = Machine::new(robot, SharedConfig::new(cfg));
        let mut rec = TrialRecord::new("t", "grasp_point");
        let (reason, msg) = futures::executor::block_on(run_trial(&m, &mut rec, "grasp_point", max_attempts, place, &[]));
        (reason, msg, rec, m.robot)
    }

    fn run(robot: Fake, max_attempts: u32) -> (Reason, String, TrialRecord, Fake) {
        run_placing(robot, max_attempts, false)
    }

    #[test]
    fn a_placed_object_is_carried_to_the_drop_zone_and_let_go_there() {
        let (reason, msg, rec, robot) = run_placing(Fake::with_box(0.06, 0.024), 5, true);
        assert_eq!(reason, Reason::Grasped, "{msg}");
        assert_eq!(rec.placed, Some(true), "{msg}");
        let stages: Vec<Stage> = robot.stages.borrow().iter().map(|s| s.1).collect();
        assert_eq!(&stages[stages.len() - 2..], &[Stage::Recheck, Stage::Place], "{stages:?}");
        // the last low straight move is the lowering at the drop zone, at the grasp's height + the clearance
        let d = *robot.descents.borrow().last().unwrap();
        assert!((d.0 - 0.58).abs() < 1e-9 && (d.1 + 0.65).abs() < 1e-9, "{d:?}");
        assert!(robot.gripper_at.get() >= 0.05, "the jaws are open at the end");
        assert!(msg.contains("placed at (0.580, -0.650)"), "{msg}");
        // the drop spots in turn: centre, +1, -1, +2, -2, centre again
        let xs: Vec<f64> = (0..6).map(|n| (drop_spot((0.58, -0.65), 5, 0.07, n).0 * 100.0).round() / 100.0).collect();
        assert_eq!(xs, vec![0.58, 0.65, 0.51, 0.72, 0.44, 0.58]);
        // without place the trial ends holding the object
        let (_, _, rec, robot) = run(Fake::with_box(0.06, 0.024), 5);
        assert_eq!(rec.placed, None);
        assert!(robot.gripper_at.get() < 0.05);
    }

    #[test]
    fn other_objects_beside_the_jaw_line_turn_the_grasp_away_from_them() {
        // a box 60 x 24 mm: alone, the jaws close across its 24 mm side (the jaw line along image v); with
        // objects 2 mm beyond both long sides, the fingers cannot land there
        let (_, _, rec, _) = run(Fake::with_box(0.06, 0.024), 5);
        let alone = rec.attempts[0].width;
        let mut robot = Fake::with_box(0.06, 0.024);
        let k = robot.k.unwrap();
        let px = |m: f64| m * k.fx / 0.35;
        let (hu, hv) = (px(0.06) / 2.0, px(0.024) / 2.0);
        let slab = |v0: f64, v1: f64| vec![(k.cx - hu, v0), (k.cx + hu, v0), (k.cx + hu, v1), (k.cx - hu, v1)];
        let gap = px(0.002);
        robot.others = vec![slab(k.cy - hv - gap - px(0.03), k.cy - hv - gap), slab(k.cy + hv + gap, k.cy + hv + gap + px(0.03))];
        let (reason, msg, rec, _) = run(robot, 5);
        // no finger fits beside the long sides: either the jaws close along the length, or no grasp fits
        match reason {
            Reason::Grasped => assert!(rec.attempts[0].width > alone + 0.02, "{} vs {alone}: {msg}", rec.attempts[0].width),
            Reason::NoGrasp => {}
            r => panic!("{r:?}: {msg}"),
        }
    }

    #[test]
    fn of_several_objects_the_easiest_is_chosen_and_the_grasp_goes_to_it() {
        // the largest blob (a block wider than the jaws) has no grasp; of the two boxes the one farther from
        // the block is free of it; the trial must not end at the block
        let (reason, msg, rec, robot) = run(Fake::with_boxes(&[(0.10, 0.09, -0.09), (0.06, 0.024, 0.12), (0.05, 0.024, 0.0)]), 5);
        assert_eq!(reason, Reason::Grasped, "{msg}");
        let order = rec.notes.iter().find(|n| n.contains("easiest first")).expect("the order is noted");
        assert!(order.contains("1 (no grasp"), "{order}");
        let log = robot.focus_log.borrow().clone();
        let chosen = *log.iter().find(|&&id| id != ObjectFocus::ID_NONE).expect("an object was focused");
        assert_ne!(chosen, 1, "{order}");
        assert_eq!(robot.focused.get(), ObjectFocus::ID_NONE, "the focus ends with the trial");
        // the descent went to the chosen box (its centroid on the board plane), not to the largest blob
        let o = &robot.scene[chosen as usize - 1];
        let at = on_plane(&robot.k.unwrap(), &robot.cam, std::iter::once((o.centroid_u, o.centroid_v)), BOARD_Z + 0.01).unwrap()[0];
        let d = robot.descents.borrow()[0];
        assert!((d.0 - at[0]).hypot(d.1 - at[1]) < 0.02, "descent {d:?}, chosen box at {at:?}");
    }

    #[test]
    fn frames_in_a_row_are_asked_for_settle_after_the_last_ones_stamp_however_late_its_results_come() {
        // a simulator ahead of the graph: each frame's results are read 0.3 s of sim time after its stamp; with
        // two objects in view, the focus on the chosen one counts as a move
        for (scene, mut robot) in
            [("one box", Fake::with_box(0.12, 0.03)), ("two boxes", Fake::with_boxes(&[(0.06, 0.024, -0.08), (0.05, 0.024, 0.08)]))]
        {
            robot.frame_lag = 0.3;
            frames_in_a_row_follow_stamps(scene, robot);
        }
    }

    fn frames_in_a_row_follow_stamps(scene: &str, robot: Fake) {
        let (reason, msg, _, robot) = run(robot, 5);
        assert_eq!(reason, Reason::Grasped, "{scene}: {msg}");
        let settle = cfg().settle;
        let (mut in_a_row, mut after_moving) = (0, 0);
        for w in robot.calls.borrow().windows(2) {
            match (w[0], w[1]) {
                (Call::Frame { stamp, .. }, Call::Frame { from, now, .. }) => {
                    in_a_row += 1;
                    assert!((from - (stamp + settle)).abs() < 1e-9, "{scene}: a frame asked from {from} s after one stamped {stamp} s");
                    assert!(from < now + settle - 0.2, "{scene}: from {from} s at {now} s: counted from now, not from the last stamp");
                }
                (Call::Moved, Call::Frame { from, now, .. }) => {
                    after_moving += 1;
                    assert!((from - (now + settle)).abs() < 1e-9, "{scene}: the first frame after a move asked from {from} s at {now} s");
                }
                _ => {}
            }
        }
        // observe's frames follow each other; every stage's first frame follows a move
        assert!(in_a_row >= 2 && after_moving >= 3, "{scene}: {in_a_row} frames after a frame, {after_moving} after a move");
    }

    #[test]
    fn an_outline_near_the_edge_of_a_high_view_leaves_the_image_when_the_camera_goes_down() {
        let k = Pinhole { fx: 410.0, fy: 410.0, cx: 320.0, cy: 200.0, width: 640, height: 400 };
        let high = look_down(Vector3::new(0.58, -0.30, BOARD_Z + 0.55), std::f64::consts::FRAC_PI_2);
        let square = |u: f64, v: f64| vec![(u - 10.0, v - 10.0), (u + 10.0, v - 10.0), (u + 10.0, v + 10.0), (u - 10.0, v + 10.0)];
        let low = BOARD_Z + 0.35;
        assert!(stays_in_view(&k, &high, &square(330.0, 210.0), BOARD_Z, low));
        // 250 px right of the centre at 0.55 m is 393 px at 0.35 m: beyond the 320 px half-width
        assert!(!stays_in_view(&k, &high, &square(570.0, 200.0), BOARD_Z, low));
        // going up brings it in
        assert!(stays_in_view(&k, &look_down(Vector3::new(0.58, -0.30, low), 0.0), &square(600.0, 200.0), BOARD_Z, BOARD_Z + 0.55));
    }

    #[test]
    fn an_object_asked_to_be_picked_last_is_passed_over_while_another_has_a_grasp() {
        let robot = Fake::with_boxes(&[(0.06, 0.024, -0.08), (0.05, 0.024, 0.08)]);
        let at = |i: usize| {
            let o = &robot.scene[i];
            on_plane(&robot.k.unwrap(), &robot.cam, std::iter::once((o.centroid_u, o.centroid_v)), BOARD_Z).unwrap()[0]
        };
        let (first, second) = (at(0), at(1));
        let pick = |last: Vec<P2>, robot: Fake| {
            let m = Machine::new(robot, SharedConfig::new(cfg()));
            let mut rec = TrialRecord::new("t", "grasp_point");
            let (reason, msg) = futures::executor::block_on(run_trial(&m, &mut rec, "grasp_point", 5, false, &last));
            assert_eq!(reason, Reason::Grasped, "{msg}");
            let d = m.robot.descents.borrow()[0];
            [d.0, d.1]
        };
        let dist = |a: P2, b: P2| (a[0] - b[0]).hypot(a[1] - b[1]);
        // with the first-ranked object asked for last, the grasp goes to the other
        let free = pick(vec![], robot);
        let (chosen, other) = if dist(free, first) < dist(free, second) { (first, second) } else { (second, first) };
        let d = pick(vec![chosen], Fake::with_boxes(&[(0.06, 0.024, -0.08), (0.05, 0.024, 0.08)]));
        assert!(dist(d, other) < 0.02, "descent {d:?}, the other object at {other:?}");
    }

    #[test]
    fn when_no_object_in_view_has_a_grasp_the_trial_is_no_grasp_naming_each() {
        let (reason, msg, _, robot) = run(Fake::with_boxes(&[(0.10, 0.09, -0.07), (0.09, 0.09, 0.07)]), 5);
        assert_eq!(reason, Reason::NoGrasp, "{msg}");
        assert!(msg.contains("none of the 2 objects") && msg.contains("1 (no grasp") && msg.contains("2 (no grasp"), "{msg}");
        assert!(robot.descents.borrow().is_empty());
    }

    #[test]
    fn a_box_is_grasped_on_the_first_attempt_through_every_stage_in_order() {
        let (reason, msg, rec, robot) = run(Fake::with_box(0.06, 0.024), 5);
        assert_eq!(reason, Reason::Grasped, "{msg}");
        assert_eq!(rec.attempts.len(), 1);
        assert_eq!(rec.attempts[0].outcome, "ok");
        assert!(rec.attempts[0].width > 0.02 && rec.attempts[0].width < 0.03, "jaws across the 24 mm side: {}", rec.attempts[0].width);
        let stages: Vec<Stage> = robot.stages.borrow().iter().map(|s| s.1).collect();
        use Stage::*;
        assert_eq!(stages, vec![CheckReach, Approach, Observe, Descend, Close, Lift, Recheck]);
        assert_eq!(rec.stage_totals().len(), 7);
        // the descent went to the box's centre (the board plane under the image centre)
        let (x, y, _) = robot.descents.borrow()[0];
        assert!((x - 0.58).abs() < 0.005 && (y + 0.30).abs() < 0.005, "({x}, {y})");
    }

    #[test]
    fn no_object_no_frames_no_camera_model_and_out_of_reach_end_with_their_reasons() {
        let mut r = Fake::with_box(0.06, 0.024);
        r.obs.as_mut().unwrap().status = ObjectObservation::STATUS_NO_OBJECT;
        r.obs.as_mut().unwrap().status_text = "no_object".into();
        let (reason, msg, rec, robot) = run(r, 5);
        assert_eq!(reason, Reason::NoObject, "{msg}");
        assert!(msg.contains("no_object") && rec.attempts.is_empty() && robot.descents.borrow().is_empty(), "{msg}");

        // no frames at all: the perception nodes are not publishing
        let mut r = Fake::with_box(0.06, 0.024);
        r.obs = None;
        let (reason, msg, ..) = run(r, 5);
        assert!(reason == Reason::NodeLost && msg.contains("camera_ingest"), "{reason:?} {msg}");

        let mut r = Fake::with_box(0.06, 0.024);
        r.k = None;
        assert_eq!(run(r, 5).0, Reason::Error);

        let mut r = Fake::with_box(0.06, 0.024);
        r.check_reachable = false;
        let (reason, msg, ..) = run(r, 5);
        assert!(reason == Reason::OutOfReach && msg.contains("cannot look down"), "{reason:?} {msg}");
    }

    #[test]
    fn approach_outcomes_map_to_the_trial_reasons() {
        for (outcome, want) in [
            (Some(AR::OUTCOME_LOST), Reason::NoObject),
            (Some(AR::OUTCOME_LEFT_VIEW), Reason::NoObject),
            (Some(AR::OUTCOME_UNREACHABLE), Reason::OutOfReach),
            (Some(AR::OUTCOME_TIMEOUT), Reason::Timeout),
            (Some(AR::OUTCOME_NODE_LOST), Reason::NodeLost),
            (None, Reason::NodeLost),
            (Some(AR::OUTCOME_BUDGET), Reason::Grasped),
            (Some(AR::OUTCOME_HOVER), Reason::Grasped),
        ] {
            let mut r = Fake::with_box(0.06, 0.024);
            r.approach = outcome;
            let (reason, msg, ..) = run(r, 5);
            assert_eq!(reason, want, "approach {outcome:?}: {msg}");
        }
    }

    #[test]
    fn an_object_wider_than_the_jaws_every_way_is_no_grasp_before_any_descent() {
        let (reason, msg, rec, robot) = run(Fake::with_box(0.12, 0.11), 5);
        assert_eq!(reason, Reason::NoGrasp, "{msg}");
        assert!(robot.descents.borrow().is_empty() && rec.attempts.is_empty());
        assert_eq!(robot.stages.borrow().iter().map(|s| s.1).collect::<Vec<_>>(), vec![Stage::CheckReach]);
    }

    #[test]
    fn a_failed_close_is_retried_with_a_distinct_grasp() {
        let mut r = Fake::with_box(0.06, 0.024);
        r.forces = vec![(0.0, 0.0), (10.0, 10.0)];
        let (reason, msg, rec, robot) = run(r, 5);
        assert_eq!(reason, Reason::Grasped, "{msg}");
        assert_eq!(rec.attempts.iter().map(|a| a.outcome.as_str()).collect::<Vec<_>>(), vec!["no_force", "ok"]);
        let d = robot.descents.borrow();
        let (a, b) = (d[0], d[1]);
        let moved = (a.0 - b.0).hypot(a.1 - b.1);
        let mut turned = (a.2 - b.2).abs() % std::f64::consts::PI;
        turned = turned.min(std::f64::consts::PI - turned);
        assert!(moved >= 0.01 || turned.to_degrees() >= 20.0, "second grasp {moved} m and {} deg from the first", turned.to_degrees());
        // the failed attempt released before the next approach
        let stages: Vec<(u32, Stage)> = robot.stages.borrow().clone();
        assert!(stages.contains(&(1, Stage::Release)) && stages.contains(&(2, Stage::Approach)), "{stages:?}");
    }

    #[test]
    fn a_drop_in_the_lift_makes_the_next_grip_harder_up_to_the_gripper_maximum() {
        let mut r = Fake::with_box(0.06, 0.024);
        // held at the close, lost in the lift twice; the third grip holds
        r.forces = vec![(10.0, 0.0), (10.0, 0.0), (10.0, 10.0)];
        let (reason, msg, rec, robot) = run(r, 5);
        assert_eq!(reason, Reason::Grasped, "{msg}");
        assert_eq!(*robot.close_forces.borrow(), vec![20.0, 30.0, 40.0], "1.5x per drop, the gripper's 40 N at most");
        assert!(rec.attempts[0].message.contains("the next grip closes with 30 N (was 20 N)"), "{}", rec.attempts[0].message);
        // a failure that is not a drop leaves the force as it was
        let mut r = Fake::with_box(0.06, 0.024);
        r.forces = vec![(0.0, 0.0), (10.0, 10.0)];
        let (_, _, _, robot) = run(r, 5);
        assert_eq!(*robot.close_forces.borrow(), vec![20.0, 20.0]);
    }

    #[test]
    fn drops_and_blocked_lifts_fail_the_attempt_and_every_failure_ends_exhausted() {
        let mut r = Fake::with_box(0.06, 0.024);
        r.forces = vec![(10.0, 0.0)];
        let (reason, msg, rec, _) = run(r, 3);
        assert_eq!(reason, Reason::AttemptsExhausted, "{msg}");
        assert!(!rec.attempts.is_empty() && rec.attempts.iter().all(|a| a.outcome == "dropped" || a.outcome == "exhausted"), "{:?}", rec.attempts);

        let mut r = Fake::with_box(0.06, 0.024);
        r.lift_blocked = true;
        let (reason, _, rec, robot) = run(r, 2);
        // a blocked lift is not a drop: the grip force stays
        assert!(robot.close_forces.borrow().iter().all(|&f| f == 20.0), "{:?}", robot.close_forces.borrow());
        assert_eq!(reason, Reason::AttemptsExhausted);
        assert_eq!(rec.attempts[0].outcome, "lift_blocked", "{:?}", rec.attempts[0]);
    }

    #[test]
    fn a_grip_the_wrist_does_not_feel_rise_is_not_a_grasp() {
        // the jaws close on in the lift and still squeeze something (force up), but the wrist's load is unchanged
        let mut r = Fake::with_box(0.06, 0.024);
        r.lifted_at = Some(0.005);
        let (reason, msg, rec, _) = run(r, 2);
        assert_eq!(reason, Reason::AttemptsExhausted, "{msg}");
        assert_eq!(rec.attempts[0].outcome, "not_lifted", "{:?}", rec.attempts[0]);
        assert!(rec.attempts[0].message.contains("carries +0.000 N more"), "{}", rec.attempts[0].message);
        // held: the load is the object's weight, in the note
        let (reason, msg, rec, _) = run(Fake::with_box(0.06, 0.024), 2);
        assert_eq!(reason, Reason::Grasped, "{msg}");
        assert!(rec.attempts[0].message.contains("wrist load +0.500 N"), "{}", rec.attempts[0].message);
        // no wrench sensor: the view after the lift alone tells it (the object seen where it lay)
        let mut r = Fake::with_box(0.06, 0.024);
        (r.lifted_at, r.wrist) = (Some(0.005), None);
        let (reason, _, rec, _) = run(r, 2);
        assert_eq!(reason, Reason::AttemptsExhausted);
        assert!(rec.attempts[0].outcome == "not_lifted" && rec.attempts[0].message.contains("load not checked"), "{:?}", rec.attempts[0]);
        // ... and without that check too, the force test alone, and the note says so
        let mut r = Fake::with_box(0.06, 0.024);
        (r.lifted_at, r.wrist) = (Some(0.005), None);
        let (reason, _, rec, _) = run_with(r, TrialConfig { unmoved_iou: 0.0, ..cfg() }, 2, false);
        assert_eq!(reason, Reason::Grasped);
        assert!(rec.attempts[0].message.contains("load not checked"), "{}", rec.attempts[0].message);
    }

    #[test]
    fn fingers_dragging_up_an_object_that_stays_are_not_a_grasp() {
        // the wrist feels the fingers' drag, but after the lift the object is seen as from the pre-grasp
        let mut r = Fake::with_box(0.06, 0.024);
        r.drags = true;
        let (reason, msg, rec, _) = run(r, 2);
        assert_eq!(reason, Reason::AttemptsExhausted, "{msg}");
        let a = &rec.attempts[0];
        assert_eq!(a.outcome, "not_lifted", "{a:?}");
        assert!(a.message.contains("wrist load +0.500 N") && a.message.contains("by IoU 1.00"), "{}", a.message);
        // held, the object is seen nearer the camera: the grasp stands, with the overlap in its note
        let (reason, msg, rec, _) = run(Fake::with_box(0.06, 0.024), 2);
        assert_eq!(reason, Reason::Grasped, "{msg}");
        assert!(rec.attempts[0].message.contains("outline IoU with the pre-grasp view 0.2"), "{}", rec.attempts[0].message);
        // the check off: the drag passes for a grasp (the load alone)
        let mut r = Fake::with_box(0.06, 0.024);
        r.drags = true;
        let (reason, _, _, _) = run_with(r, TrialConfig { unmoved_iou: 0.0, ..cfg() }, 2, false);
        assert_eq!(reason, Reason::Grasped);
    }

    #[test]
    fn an_object_that_rose_in_the_open_jaws_is_closed_on_and_held() {
        // the first close finds no force, but the object comes up wedged in the open jaws: closing on it holds it
        let mut r = Fake::with_box(0.06, 0.024);
        (r.stuck, r.forces) = (true, vec![(0.0, 0.0), (10.0, 10.0)]);
        let (reason, msg, rec, robot) = run(r, 5);
        assert_eq!(reason, Reason::Grasped, "{msg}");
        assert!(msg.contains("rose in the open jaws"), "{msg}");
        assert_eq!(rec.attempts.len(), 1, "{:?}", rec.attempts);
        let a = &rec.attempts[0];
        assert_eq!(a.outcome, "ok");
        assert!(
            a.message.contains("closed to") && a.message.contains("still carries +0.500 N") && a.message.contains("holding with 10.0 N"),
            "{}",
            a.message
        );
        assert_eq!(robot.descents.borrow().len(), 1, "no second descent");
        // closing grips nothing (the load is something else's): released again, and the next attempt follows
        // (whose tare, read with the load on, then leaves nothing to close on)
        let mut r = Fake::with_box(0.06, 0.024);
        (r.stuck, r.forces) = (true, vec![(0.0, 0.0)]);
        let (reason, msg, rec, robot) = run(r, 2);
        assert_eq!(reason, Reason::AttemptsExhausted, "{msg}");
        assert_eq!(rec.attempts[0].outcome, "no_force");
        assert!(rec.attempts[0].message.contains("nothing held (0.0 N"), "{}", rec.attempts[0].message);
        assert_eq!((rec.attempts.len(), robot.closes.get()), (3, 4));
        assert!(robot.gripper_at.get() >= 0.05, "the jaws are left open");
        // a placed object that stays in the open jaws at the drop zone is not placed
        let mut r = Fake::with_box(0.06, 0.024);
        r.stuck = true;
        let (reason, msg, rec, _) = run_placing(r, 5, true);
        assert_eq!((reason, rec.placed), (Reason::Grasped, Some(false)), "{msg}");
        assert!(msg.contains("stayed in the open jaws"), "{msg}");
        // without the wrench sensor nothing is read: a failed close is a failed attempt, as before
        let mut r = Fake::with_box(0.06, 0.024);
        (r.stuck, r.wrist, r.forces) = (true, None, vec![(0.0, 0.0), (10.0, 10.0)]);
        let (reason, _, rec, _) = run(r, 5);
        assert_eq!((reason, rec.attempts[0].outcome.as_str()), (Reason::Grasped, "no_force"));
        assert_eq!(rec.attempts.len(), 2);
    }

    #[test]
    fn a_retry_view_the_arm_cannot_reach_ends_out_of_reach() {
        let mut r = Fake::with_box(0.06, 0.024);
        r.forces = vec![(0.0, 0.0)];
        r.camera_moves_refused = true;
        let (reason, msg, rec, _) = run(r, 3);
        assert!(reason == Reason::OutOfReach && msg.contains("approach view") && msg.contains("unreachable"), "{reason:?} {msg}");
        assert_eq!(rec.attempts.len(), 1, "{:?}", rec.attempts);
    }

    #[test]
    fn a_failed_pick_of_a_series_ends_with_the_camera_back_at_the_start_view() {
        let mut r = Fake::with_box(0.06, 0.024);
        r.forces = vec![(10.0, 0.0)];
        let start = r.cam;
        let (reason, msg, _, robot) = run_placing(r, 2, true);
        assert_eq!(reason, Reason::AttemptsExhausted, "{msg}");
        let moves = robot.moves.borrow();
        let (tip, pose) = moves.last().unwrap();
        assert_eq!(tip, "right_hand_camera_optical");
        assert!((pose.translation.vector - start.translation.vector).norm() < 1e-9, "{pose:?}");
        // without place a failed trial leaves the arm where the release left it
        let mut r = Fake::with_box(0.06, 0.024);
        r.forces = vec![(10.0, 0.0)];
        let (_, _, _, robot) = run(r, 2);
        assert_eq!(robot.moves.borrow().last().unwrap().0, "right_gripper");
    }

    #[test]
    fn after_the_attempts_the_visual_servo_fallback_grasps() {
        let mut r = Fake::with_box(0.06, 0.024);
        r.forces = vec![(0.0, 0.0), (10.0, 10.0)];
        let (reason, msg, rec, robot) = run(r, 1);
        assert_eq!(reason, Reason::Grasped, "{msg}");
        assert!(rec.used_fallback && rec.attempts[1].pixel_source == "servo" && msg.contains("fallback"), "{msg} {:?}", rec.attempts);
        assert!(robot.stages.borrow().contains(&(2, Stage::Servo)));
    }

    #[test]
    fn a_lost_motion_node_ends_the_trial_at_once_with_node_lost_and_the_arm_safe() {
        let r = Fake::with_box(0.06, 0.024);
        r.motion_dies.set(true);
        let (reason, msg, rec, robot) = run(r, 5);
        assert_eq!(reason, Reason::NodeLost, "{msg}");
        assert!(msg.contains("motion node") && msg.contains("stage descend"), "{msg}");
        // no retry against a dead node; the gripper opened and the goals were cancelled
        assert_eq!(rec.attempts.len(), 1, "{:?}", rec.attempts);
        assert!(robot.cancelled.get() && robot.gripper_at.get() > 0.05 && msg.contains("gripper open"), "{msg}");
    }

    #[test]
    fn a_gripper_command_that_nothing_reads_ends_the_trial_with_node_lost_not_a_retry() {
        let r = Fake::with_box(0.06, 0.024);
        r.gripper_unread.set(true);
        let (reason, msg, rec, robot) = run(r, 5);
        assert_eq!(reason, Reason::NodeLost, "{msg}");
        assert!(msg.contains("nothing subscribes to the gripper's commands") && msg.contains("stage close"), "{msg}");
        // the unheard close is not read as a grip on nothing and retried: one close, no second attempt
        let closes = robot.stages.borrow().iter().filter(|s| s.1 == Stage::Close).count();
        assert_eq!(closes, 1, "{:?}", robot.stages.borrow());
        assert!(rec.attempts.len() <= 1, "{:?}", rec.attempts);
        assert!(robot.close_forces.borrow().is_empty() && robot.cancelled.get());
    }

    #[test]
    fn a_grasp_source_that_answers_nothing_ends_the_trial_with_node_lost_naming_it() {
        let mut r = Fake::with_box(0.06, 0.024);
        r.source_dead = true;
        let (reason, msg, rec, robot) = run(r, 5);
        assert_eq!(reason, Reason::NodeLost, "{msg}");
        assert!(msg.contains("grasp_point: no answer to any frame for 10 s") && msg.contains("stage observe"), "{msg}");
        // one attempt, not five and the fallback; nothing was descended on; the arm left safe
        assert_eq!(rec.attempts.len(), 1, "{:?}", rec.attempts);
        assert!(robot.descents.borrow().is_empty() && robot.gripper_at.get() > 0.05 && msg.contains("gripper open"), "{msg}");
    }

    #[test]
    fn a_grasp_source_that_misses_a_wait_but_answered_lately_costs_an_attempt_only() {
        let r = Fake::with_box(0.06, 0.024);
        r.source_misses.set(3);
        let (reason, msg, rec, _) = run(r, 5);
        assert_eq!(reason, Reason::Grasped, "{msg}");
        assert_eq!(rec.attempts[0].outcome, "no_target", "{:?}", rec.attempts);
        assert_eq!(rec.attempts.last().unwrap().outcome, "ok", "{:?}", rec.attempts);
    }

    #[test]
    fn a_grasp_source_that_starts_answering_after_the_trial_began_is_waited_for() {
        let mut r = Fake::with_box(0.06, 0.024);
        // the first observe comes a few seconds into the trial; the source is silent until 8 s in
        r.source_from = r.t.get() + 8.0;
        let (reason, msg, rec, _) = run(r, 5);
        assert_eq!(reason, Reason::Grasped, "{msg}");
        assert_eq!(rec.attempts.len(), 1, "{:?}", rec.attempts);
    }

    #[test]
    fn safe_stop_cancels_the_goals_opens_the_gripper_and_waits_for_the_arm() {
        let r = Fake::with_box(0.06, 0.024);
        r.gripper_at.set(0.0);
        let m = Machine::new(r, SharedConfig::new(cfg()));
        let msg = futures::executor::block_on(safe_stop(&m));
        assert!(m.robot.cancelled.get() && m.robot.gripper_at.get() > 0.05, "{msg}");
        assert!(msg.contains("motion cancelled") && msg.contains("gripper open") && msg.contains("arm still"), "{msg}");
    }
}
