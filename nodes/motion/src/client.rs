//! The caller's side of the motion node: a `Motion` action goal, its result within a sim-time bound, and
//! cancel of the goal in flight. Used by grasp_exec and approach.
use pincer_common::action::{ActionCaller, CallError};
use pincer_common::msg::pincer::{Motion, MotionFeedback, MotionGoal, MotionResult};
use pincer_common::PincerNode;

#[derive(Clone)]
pub struct MotionClient(ActionCaller<MotionGoal, MotionResult, MotionFeedback>);

impl MotionClient {
    /// A caller of the motion action `action_name` (e.g. `/pincer/motion`).
    pub fn new(n: &mut PincerNode, action_name: &str) -> anyhow::Result<MotionClient> {
        Ok(MotionClient(n.action_caller(action_name, (Motion::PACKAGE, Motion::NAME))?))
    }

    /// Sends `goal` and waits up to `timeout` s of sim time for motion's result; a goal that got no result
    /// from a running server comes back as `failed`; one that got no answer or no result in time (the node is
    /// not running, died, or restarts) as `lost`, with the reason in the message.
    pub async fn request(&self, goal: MotionGoal, timeout: f64) -> MotionResult {
        match self.0.call(goal, timeout, |_| {}).await {
            Ok((_, r)) => r,
            Err(e) => MotionResult {
                outcome: match e {
                    CallError::NoServer | CallError::Timeout => MotionResult::OUTCOME_LOST,
                    _ => MotionResult::OUTCOME_FAILED,
                }
                .into(),
                message: match e {
                    CallError::Timeout => format!("no result from the motion node within {timeout:.1} s"),
                    e => format!("motion: {e}"),
                },
                ..Default::default()
            },
        }
    }

    /// Asks motion to cancel every goal it runs, from any caller, and waits for its answer
    /// (ActionCaller::cancel_all).
    pub async fn cancel_all(&self, timeout_s: f64) -> Option<usize> {
        self.0.cancel_all(timeout_s).await
    }

    /// Cancels the goal in flight, if any (the arm then holds where it is).
    pub fn cancel(&self) -> bool {
        self.0.cancel_active()
    }
}
