//! The trial record (one per trial: outcome, attempts with their reasons, stage times) and the grasp checks.
use serde::Serialize;

/// Stages of the state machine, in the order a first attempt runs them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    CheckReach,
    Approach,
    Observe,
    Retrack,
    Descend,
    Close,
    Lift,
    Recheck,
    Release,
    Servo,
    Place,
    Cancel,
    Done,
}

impl Stage {
    /// The Trial feedback's STAGE_* constant of this stage.
    pub fn name(self) -> &'static str {
        use pincer_common::msg::pincer::TrialFeedback as F;
        match self {
            Stage::CheckReach => F::STAGE_CHECK_REACH,
            Stage::Approach => F::STAGE_APPROACH,
            Stage::Observe => F::STAGE_OBSERVE,
            Stage::Retrack => F::STAGE_RETRACK,
            Stage::Descend => F::STAGE_DESCEND,
            Stage::Close => F::STAGE_CLOSE,
            Stage::Lift => F::STAGE_LIFT,
            Stage::Recheck => F::STAGE_RECHECK,
            Stage::Release => F::STAGE_RELEASE,
            Stage::Servo => F::STAGE_SERVO,
            Stage::Place => F::STAGE_PLACE,
            Stage::Cancel => F::STAGE_CANCEL,
            Stage::Done => F::STAGE_DONE,
        }
    }
}

/// How a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    Grasped,
    NoObject,
    NoGrasp,
    OutOfReach,
    AttemptsExhausted,
    Timeout,
    Cancelled,
    Error,
    NodeLost,
}

impl Reason {
    /// The TrialResult.REASON_* constant of this reason.
    pub fn name(self) -> &'static str {
        use pincer_common::msg::pincer::TrialResult as R;
        match self {
            Reason::Grasped => R::REASON_GRASPED,
            Reason::NoObject => R::REASON_NO_OBJECT,
            Reason::NoGrasp => R::REASON_NO_GRASP,
            Reason::OutOfReach => R::REASON_OUT_OF_REACH,
            Reason::AttemptsExhausted => R::REASON_ATTEMPTS_EXHAUSTED,
            Reason::Timeout => R::REASON_TIMEOUT,
            Reason::Cancelled => R::REASON_CANCELLED,
            Reason::Error => R::REASON_ERROR,
            Reason::NodeLost => R::REASON_NODE_LOST,
        }
    }
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct Attempt {
    pub attempt: u32,
    pub pixel_source: String,
    /// ok, no_force, dropped, not_lifted, lift_blocked, unreachable, no_target, timeout
    pub outcome: String,
    pub message: String,
    pub position: [f64; 3],
    pub yaw: f64,
    pub force_closed: f64,
    pub force_lifted: f64,
    /// the planned grasp: the object's extent between the jaws (m) and its rank in the plan (1 = best)
    pub width: f64,
    pub grasp_rank: usize,
}

impl Attempt {
    /// Appends to the attempt's message (what re-tracking found, then how the grasp went).
    pub fn note(&mut self, msg: impl AsRef<str>) {
        if !self.message.is_empty() {
            self.message.push_str("; ")
        }
        self.message.push_str(msg.as_ref());
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct TrialRecord {
    pub trial_id: String,
    pub success: bool,
    pub reason: Reason,
    pub message: String,
    pub attempts: Vec<Attempt>,
    pub used_fallback: bool,
    /// (stage, sim seconds) in the order they ran; a stage that ran several times appears several times
    pub stages: Vec<(String, f64)>,
    pub sim_seconds: f64,
    pub grasp_source: String,
    pub tool: String,
    /// the object's height above the board from motion parallax at check_reach and its one-sigma
    /// uncertainty, m (NaN: not measured)
    pub object_height: f64,
    pub object_height_sigma: f64,
    /// after a grasp with place asked for: whether the object was put down in the drop zone (None: not asked)
    pub placed: Option<bool>,
    /// what happened outside any attempt (the place stage's detours)
    pub notes: Vec<String>,
}

impl TrialRecord {
    pub fn new(trial_id: &str, grasp_source: &str) -> Self {
        TrialRecord {
            trial_id: trial_id.into(),
            success: false,
            reason: Reason::Error,
            message: String::new(),
            attempts: vec![],
            used_fallback: false,
            stages: vec![],
            sim_seconds: 0.0,
            grasp_source: grasp_source.into(),
            tool: String::new(),
            object_height: f64::NAN,
            object_height_sigma: f64::NAN,
            placed: None,
            notes: vec![],
        }
    }
    /// Total sim seconds spent in each stage name, in first-run order.
    pub fn stage_totals(&self) -> Vec<(String, f64)> {
        let mut out: Vec<(String, f64)> = vec![];
        for (n, s) in &self.stages {
            match out.iter_mut().find(|(m, _)| m == n) {
                Some(e) => e.1 += s,
                None => out.push((n.clone(), *s)),
            }
        }
        out
    }
}

/// The Baxter project's force test: the grip holds when the force exceeds `fraction` of the gripper's maximum
/// and the fingers are not closed on nothing (opening above `closed_gap`).
pub fn grip_holds(force: f64, max_force: f64, opening: f64, closed_gap: f64, fraction: f64) -> bool {
    max_force > 0.0 && force > fraction * max_force && opening > closed_gap
}

pub use pincer_common::stats::median;

/// The longest trial id a goal may carry: the record's file name is the id and ".json" (255 bytes at most).
pub const MAX_TRIAL_ID_LEN: usize = 200;

/// A goal's trial id names the record file in result_dir: it must be a plain file name, so a goal cannot write
/// outside result_dir or fail to write its record. Empty is allowed (the goal gets a numbered id).
pub fn check_trial_id(id: &str) -> Result<(), String> {
    if id.len() > MAX_TRIAL_ID_LEN {
        return Err(format!("trial_id is {} bytes long, at most {MAX_TRIAL_ID_LEN}", id.len()));
    }
    if id.starts_with('.') || id.chars().any(|c| c == '/' || c == '\\' || c.is_control()) {
        return Err(format!("trial_id '{}' is not a plain file name (no '/', '\\', control characters or leading '.')", id.escape_debug()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grip_needs_force_above_ten_percent_and_an_object_between_the_fingers() {
        assert!(grip_holds(4.5, 40.0, 0.03, 0.0011, 0.1));
        assert!(!grip_holds(3.9, 40.0, 0.03, 0.0011, 0.1));
        assert!(!grip_holds(40.0, 40.0, 0.001, 0.0011, 0.1), "closed on nothing");
        assert!(!grip_holds(10.0, 0.0, 0.03, 0.0011, 0.1), "no max force known");
    }

    #[test]
    fn a_trial_id_must_be_a_plain_file_name() {
        for ok in ["", "box_s4", "tool_screwdriver_medium_s2_kill_motion", "t 1", "Würfel-2.v3"] {
            assert_eq!(check_trial_id(ok), Ok(()), "{ok}");
        }
        for bad in ["../../etc/x", "a/b", "/abs", ".hidden", "..", "tab\there", "back\\slash"] {
            let e = check_trial_id(bad).unwrap_err();
            assert!(e.contains("not a plain file name"), "{bad}: {e}");
        }
        assert!(check_trial_id(&"x".repeat(MAX_TRIAL_ID_LEN + 1)).unwrap_err().contains("at most 200"));
        assert_eq!(check_trial_id(&"x".repeat(MAX_TRIAL_ID_LEN)), Ok(()));
    }

    #[test]
    fn stage_totals_and_median() {
        let mut r = TrialRecord::new("t", "grasp_point");
        r.stages = vec![("approach".into(), 3.0), ("descend".into(), 1.0), ("approach".into(), 2.0)];
        assert_eq!(r.stage_totals(), vec![("approach".to_string(), 5.0), ("descend".to_string(), 1.0)]);
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
    }

    #[test]
    fn record_serialises_with_snake_case_reasons() {
        let mut r = TrialRecord::new("t1", "tool_id");
        r.reason = Reason::OutOfReach;
        let j = serde_json::to_string(&r).unwrap();
        assert!(j.contains("\"reason\":\"out_of_reach\""), "{j}");
    }

    #[test]
    fn stage_and_reason_names_are_the_action_constants_and_serde_agrees() {
        for s in [Stage::CheckReach, Stage::Approach, Stage::Retrack, Stage::Cancel, Stage::Done] {
            assert_eq!(serde_json::to_value(s).unwrap(), serde_json::Value::String(s.name().into()));
        }
        for r in [Reason::Grasped, Reason::NoGrasp, Reason::AttemptsExhausted, Reason::Cancelled, Reason::Error] {
            assert_eq!(serde_json::to_value(r).unwrap(), serde_json::Value::String(r.name().into()));
        }
    }
}
