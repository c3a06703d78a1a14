//! The caller's side of the motion node: send a `MotionGoal`, wait (sim time) for the `MotionResult` with its id.
//! Used by grasp_exec and approach. Results go to every subscriber, so each client numbers its goals from its
//! process id x 65536 (apart from other clients') and keeps only the answers to goals it is waiting for.
use futures::StreamExt;
use pincer_common::msg::pincer::{MotionGoal, MotionResult};
use pincer_common::ros::{qos, SimClock};
use pincer_common::PincerNode;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

pub struct MotionClient {
    goals: ros2_client::Publisher<MotionGoal>,
    /// goals waiting for an answer: None until motion's result arrives
    answers: Arc<Mutex<HashMap<u32, Option<MotionResult>>>>,
    next_id: Mutex<u32>,
    clock: SimClock,
}

impl MotionClient {
    /// Publishes goals on `goal_topic` and listens on `result_topic` (a task on the node's runtime).
    pub fn new(n: &mut PincerNode, goal_topic: &str, result_topic: &str) -> anyhow::Result<MotionClient> {
        let results = n.subscribe::<MotionResult>(result_topic, MotionResult::TYPE, &qos::reliable(20))?;
        let goals = n.publisher::<MotionGoal>(goal_topic, MotionGoal::TYPE, &qos::reliable(20))?;
        let answers: Arc<Mutex<HashMap<u32, Option<MotionResult>>>> = Arc::default();
        let a = answers.clone();
        tokio::spawn(async move {
            let s = results.async_stream();
            futures::pin_mut!(s);
            while let Some(m) = s.next().await {
                if let Ok((m, _)) = m {
                    if let Some(slot) = a.lock().unwrap().get_mut(&m.id) {
                        *slot = Some(m);
                    }
                }
            }
        });
        Ok(MotionClient { goals, answers, next_id: Mutex::new(std::process::id().wrapping_mul(65_536)), clock: n.clock.clone() })
    }

    /// Sends `goal` under a fresh id (the goal's own id is replaced) and waits up to `timeout` s of sim time for
    /// motion's answer. None when none came (or the goal could not be published).
    pub async fn request(&self, mut goal: MotionGoal, timeout: f64) -> Option<MotionResult> {
        let id = {
            let mut n = self.next_id.lock().unwrap();
            *n = n.wrapping_add(1);
            *n
        };
        goal.id = id;
        self.answers.lock().unwrap().insert(id, None);
        let answer = if self.goals.async_publish(goal).await.is_err() {
            None
        } else {
            let t0 = self.clock.now().to_sec();
            loop {
                if let Some(r) = self.answers.lock().unwrap().get_mut(&id).and_then(Option::take) {
                    break Some(r);
                }
                if self.clock.now().to_sec() - t0 > timeout {
                    break None;
                }
                tokio::time::sleep(std::time::Duration::from_millis(5)).await;
            }
        };
        self.answers.lock().unwrap().remove(&id);
        answer
    }
}
