//! ROS 2 actions on ros2-client: one goal at a time per server, feedback from the work, cancel that stops
//! the work and still answers with a result, and a caller that bounds every wait in sim time.
use crate::ros::{PincerNode, SimClock};
use anyhow::{anyhow, Result};
use ros2_client::action::{
    ActionClient, ActionClientQosPolicies, ActionServerQosPolicies, AsyncActionServer, GoalEndStatus, GoalId, GoalStatusEnum, NewGoalHandle,
};
use ros2_client::{ActionTypeName, Message, Name, QosProfile, ServiceMapping};
use std::future::Future;
use std::sync::Arc;

/// rcl's action QoS: services and feedback reliable and volatile, status reliable and transient local.
fn qos_set() -> (QosProfile, QosProfile, QosProfile) {
    let service = crate::ros::qos::reliable(10);
    let feedback = crate::ros::qos::reliable(10);
    let status = crate::ros::qos::latched();
    (service, feedback, status)
}

fn action_name(name: &str) -> Result<Name> {
    let (ns, base) = match name.rsplit_once('/') {
        Some(("", b)) => ("/", b),
        Some((ns, b)) => (ns, b),
        None => ("/", name),
    };
    Name::new(ns, base).map_err(|e| anyhow!("action name {name}: {e:?}"))
}

/// An action's type, e.g. `("pincer_msgs", "Trial")`.
pub type ActionType = (&'static str, &'static str);

impl PincerNode {
    /// An action server on `name` (e.g. `/pincer/trial`).
    pub fn action_server<G, R, F>(&mut self, name: &str, ty: ActionType) -> Result<AsyncActionServer<G, R, F>>
    where
        G: Message + Clone + 'static,
        R: Message + Clone + 'static,
        F: Message + 'static,
    {
        let (service, feedback, status) = qos_set();
        let q = ActionServerQosPolicies {
            goal_service: service.clone(),
            result_service: service.clone(),
            cancel_service: service,
            feedback_publisher: feedback,
            status_publisher: status,
        };
        let resolved = self.resolve(name);
        let name: &str = &resolved;
        let s = self
            .node
            .create_action_server::<G, R, F>(ServiceMapping::Enhanced, &action_name(name)?, &ActionTypeName::new(ty.0, ty.1), q)
            .map_err(|e| anyhow!("action server {name}: {e:?}"))?;
        Ok(AsyncActionServer::new(s))
    }

    /// A caller of the action `name`, bounded in this node's sim time.
    pub fn action_caller<G, R, F>(&mut self, name: &str, ty: ActionType) -> Result<ActionCaller<G, R, F>>
    where
        G: Message + Clone + 'static,
        R: Message + Clone + 'static,
        F: Message + 'static,
    {
        let (service, feedback, status) = qos_set();
        let q = ActionClientQosPolicies {
            goal_service: service.clone(),
            result_service: service.clone(),
            cancel_service: service,
            feedback_subscription: feedback,
            status_subscription: status,
        };
        let resolved = self.resolve(name);
        let name: &str = &resolved;
        let c = self
            .node
            .create_action_client::<G, R, F>(ServiceMapping::Enhanced, &action_name(name)?, &ActionTypeName::new(ty.0, ty.1), q)
            .map_err(|e| anyhow!("action client {name}: {e:?}"))?;
        Ok(ActionCaller { client: Arc::new(c), clock: self.clock.clone(), active: Arc::default(), call: Arc::default(), name: name.to_string() })
    }
}

/// Why an action call gave no result.
#[derive(Debug, Clone, PartialEq)]
pub enum CallError {
    /// the server did not answer the goal request in time (not running, or not discovered yet)
    NoServer,
    /// the server refused the goal (busy, or invalid values)
    Rejected,
    /// accepted, but no result within the caller's bound
    Timeout,
    /// accepted, but neither feedback nor a result for this many seconds (the server is gone)
    Silent(f64),
    /// DDS failed to write or read
    Transport(String),
}

impl CallError {
    /// A DDS error from ros2-client, as its debug text.
    fn transport(e: impl std::fmt::Debug) -> Self {
        CallError::Transport(format!("{e:?}"))
    }
}

impl std::fmt::Display for CallError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CallError::NoServer => write!(f, "the action server did not answer"),
            CallError::Rejected => write!(f, "the action server rejected the goal"),
            CallError::Timeout => write!(f, "no result in time"),
            CallError::Silent(s) => write!(f, "no feedback or result for {s:.0} s"),
            CallError::Transport(e) => write!(f, "DDS: {e}"),
        }
    }
}

/// The client side of one action: `call` sends a goal, hands each feedback to a closure and waits for the
/// result, every wait bounded in sim time; `cancel_active` cancels the goals this caller has in flight.
/// ros2-client's service client gives each response to whichever task reads it, so calls on one caller
/// run one at a time (a mutex); make one caller per concurrent user.
pub struct ActionCaller<G: Message + Clone, R: Message + Clone, F: Message> {
    client: Arc<ActionClient<G, R, F>>,
    clock: SimClock,
    active: Arc<std::sync::Mutex<Goals>>,
    call: Arc<tokio::sync::Mutex<()>>,
    name: String,
}

impl<G: Message + Clone, R: Message + Clone, F: Message> Clone for ActionCaller<G, R, F> {
    fn clone(&self) -> Self {
        ActionCaller {
            client: self.client.clone(),
            clock: self.clock.clone(),
            active: self.active.clone(),
            call: self.call.clone(),
            name: self.name.clone(),
        }
    }
}

/// A caller's goals: those whose call is waiting for the result, and those whose call's future was dropped
/// before the result came (a cancelled trial drops its work, then stops what that work had started).
#[derive(Debug, Default)]
struct Goals {
    running: Vec<GoalId>,
    abandoned: Vec<GoalId>,
}

/// Abandoned goals a caller remembers for `cancel_active`, newest last; older ones are forgotten.
const MAX_ABANDONED: usize = 16;

/// Takes a goal off the running list when its call ends; a call whose future is dropped before its result
/// leaves the goal on the abandoned list, so that `cancel_active` still reaches it. A goal is on the running list
/// from the moment it is sent: a cancel that comes before the server has answered the goal must reach it too.
struct ActiveGuard<A: FnOnce()> {
    goals: Arc<std::sync::Mutex<Goals>>,
    id: GoalId,
    ended: bool,
    /// asks the server for the goal's result, run on drop until the call has asked itself: a server sends a
    /// goal's result only to a request for it, and must not wait for one that a dropped call never sends
    ask_result: Option<A>,
}
impl<A: FnOnce()> ActiveGuard<A> {
    /// Puts `id` on the running list and returns the guard that takes it off again.
    fn start(goals: &Arc<std::sync::Mutex<Goals>>, id: GoalId, ask_result: Option<A>) -> Self {
        goals.lock().unwrap_or_else(|e| e.into_inner()).running.push(id);
        ActiveGuard { goals: goals.clone(), id, ended: false, ask_result }
    }
}
impl<A: FnOnce()> Drop for ActiveGuard<A> {
    fn drop(&mut self) {
        if let Some(ask) = self.ask_result.take() {
            ask();
        }
        let mut g = self.goals.lock().unwrap_or_else(|e| e.into_inner());
        g.running.retain(|x| *x != self.id);
        if !self.ended {
            g.abandoned.push(self.id);
            let extra = g.abandoned.len().saturating_sub(MAX_ABANDONED);
            g.abandoned.drain(..extra);
        }
    }
}

/// Seconds the goal request may go unanswered before the call gives up with `NoServer`.
pub const GOAL_ANSWER_TIMEOUT_S: f64 = 5.0;

impl<G, R, F> ActionCaller<G, R, F>
where
    G: Message + Clone + 'static,
    R: Message + Clone + 'static,
    F: Message + 'static,
{
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Sends `goal` and waits up to `timeout_s` of sim time for the result (plus the goal's answer, up to
    /// `GOAL_ANSWER_TIMEOUT_S`). Dropping the returned future cancels nothing by itself: call
    /// `cancel_active` for that, before or after the drop.
    pub async fn call(&self, goal: G, timeout_s: f64, on_feedback: impl FnMut(F)) -> Result<(GoalStatusEnum, R), CallError> {
        self.call_watched(goal, timeout_s, f64::INFINITY, on_feedback).await
    }

    /// As `call`, and also gives up with `Silent` (cancelling the goal) when neither feedback nor the result
    /// comes for `silence_s` of sim time: for a server that sends feedback as it works, a dead one is noticed
    /// long before the whole call's bound.
    pub async fn call_watched(
        &self,
        goal: G,
        timeout_s: f64,
        silence_s: f64,
        mut on_feedback: impl FnMut(F),
    ) -> Result<(GoalStatusEnum, R), CallError> {
        let _one = self.call.lock().await;
        // the goal is written here, before any wait: its id is known to `cancel_active` from now on
        let (goal_req, goal_id) = self.client.send_goal(goal).map_err(CallError::transport)?;
        let asker = self.client.clone();
        let mut guard = ActiveGuard::start(
            &self.active,
            goal_id,
            Some(move || {
                let _ = asker.request_result(goal_id);
            }),
        );
        let answer = self.clock.timeout(GOAL_ANSWER_TIMEOUT_S, self.client.goal_client().async_receive_response(goal_req)).await;
        let answer = match answer {
            // the goal may still reach the server: cancel it, and (on drop) ask for its result
            None => {
                let _ = self.client.cancel_goal(goal_id);
                return Err(CallError::NoServer);
            }
            Some(Err(e)) => return Err(CallError::transport(e)),
            Some(Ok(a)) => a,
        };
        if !answer.accepted {
            guard.ended = true;
            guard.ask_result = None;
            return Err(CallError::Rejected);
        }
        let result_req = self.client.request_result(goal_id).map_err(CallError::transport)?;
        guard.ask_result = None;
        let client = self.client.clone();
        let clock = self.clock.clone();
        let result = async move {
            use futures::StreamExt;
            let feedback = client.feedback_stream(goal_id);
            futures::pin_mut!(feedback);
            let result = client.result_client().async_receive_response(result_req);
            futures::pin_mut!(result);
            loop {
                let step = async {
                    tokio::select! {
                        r = &mut result => Some(r.map(|r| (r.status, r.result))),
                        Some(f) = feedback.next() => { if let Ok(f) = f { on_feedback(f) }; None },
                    }
                };
                // no silence bound (`call`): no sim-time deadline polled beside every wait
                let next = if silence_s.is_finite() { clock.timeout(silence_s, step).await } else { Some(step.await) };
                match next {
                    None => break None,
                    Some(Some(r)) => break Some(r),
                    Some(None) => {}
                }
            }
        };
        let outcome = self.clock.timeout(timeout_s, result).await;
        guard.ended = true;
        match outcome {
            None => {
                let _ = self.client.cancel_goal(goal_id);
                Err(CallError::Timeout)
            }
            Some(None) => {
                let _ = self.client.cancel_goal(goal_id);
                Err(CallError::Silent(silence_s))
            }
            Some(Some(Err(e))) => Err(CallError::transport(e)),
            Some(Some(Ok(r))) => Ok(r),
        }
    }

    /// Asks the server to cancel every goal it runs, whoever sent it (ROS 2's zero goal id and stamp), and
    /// waits up to `timeout_s` (sim time) for its answer: what a restarted client uses to stop the goals its
    /// dead predecessor left running. The number of goals cancelled, or None when no answer came.
    pub async fn cancel_all(&self, timeout_s: f64) -> Option<usize> {
        let _one = self.call.lock().await;
        let id = self.client.cancel_all_goals().ok()?;
        let poll = async {
            loop {
                match self.client.cancel_client().async_receive_response(id).await {
                    Ok(r) => return r.goals_canceling.len(),
                    // an unreadable answer: wait for the next one, a clock step later
                    Err(_) => self.clock.next_step().await,
                }
            }
        };
        self.clock.timeout(timeout_s, poll).await
    }

    /// Cancels every goal this caller (and its clones) has in flight, and every goal of a call whose future was
    /// dropped before its result; true when there was one.
    pub fn cancel_active(&self) -> bool {
        let goals: Vec<GoalId> = {
            let mut g = self.active.lock().unwrap_or_else(|e| e.into_inner());
            let mut all = std::mem::take(&mut g.abandoned);
            all.extend(g.running.iter().copied());
            all
        };
        for g in &goals {
            let _ = self.client.cancel_goal(*g);
        }
        !goals.is_empty()
    }
}

/// Wall seconds a server waits for a finished goal's result request (a client asks for the result as soon as
/// its goal is accepted, so only a client that is gone makes it wait).
pub const RESULT_REQUEST_WAIT_S: f64 = 10.0;

/// Sends work progress from the goal's work to the server loop, which publishes it as feedback.
pub type FeedbackTx<F> = tokio::sync::mpsc::UnboundedSender<F>;

/// Serves goals of one action one at a time until shutdown; a goal that comes while one runs is rejected
/// (busy). For each goal: `check` accepts (Ok) or rejects it (Err with the reason, logged); an accepted goal
/// runs `work` with a feedback sender; a cancel
/// request for it drops `work`'s future and runs `on_cancel`, whose result is sent with status Canceled.
/// `work` returns whether the goal succeeded and its result.
pub async fn serve<G, R, F, W, WF, C, CF>(
    server: &AsyncActionServer<G, R, F>,
    log: &crate::ros::Logger,
    mut check: impl FnMut(&G) -> std::result::Result<(), String>,
    mut work: W,
    mut on_cancel: C,
) where
    G: Message + Clone + 'static,
    R: Message + Clone + 'static,
    F: Message + 'static,
    W: FnMut(G, FeedbackTx<F>) -> WF,
    WF: Future<Output = (bool, R)>,
    C: FnMut() -> CF,
    CF: Future<Output = R>,
{
    // a goal that came while the server waited for the last goal's result request
    let mut next: Option<NewGoalHandle<G>> = None;
    loop {
        let handle: NewGoalHandle<G> = if let Some(h) = next.take() {
            h
        } else {
            tokio::select! {
                // a goal and a cancel of it that are both waiting: the goal first, or the cancel finds nothing to stop
                biased;
                _ = crate::ros::shutdown_signal() => return,
                h = server.receive_new_goal() => match h {
                    Ok(h) => h,
                    Err(e) => { log.warn(format!("goal request unreadable: {e:?}")); continue }
                },
                // a cancel while idle cancels nothing; answered now, or it would wait and cancel the next goal
                c = server.receive_cancel_request() => {
                    if let Ok(c) = c {
                        let _ = server.respond_to_cancel_requests(&c, std::iter::empty()).await;
                    }
                    continue;
                }
            }
        };
        let Some(goal) = server.get_new_goal(handle.clone()) else { continue };
        if let Err(why) = check(&goal) {
            log.warn(format!("goal refused: {why}"));
            let _ = server.reject_goal(handle).await;
            continue;
        }
        let Ok(accepted) = server.accept_goal(handle).await else { continue };
        let Ok(exec) = server.start_executing_goal(accepted).await else { continue };
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<F>();
        let mut w = Box::pin(work(goal, tx));
        let ended = loop {
            tokio::select! {
                (ok, r) = &mut w => break Some((if ok { GoalEndStatus::Succeeded } else { GoalEndStatus::Aborted }, r)),
                Some(f) = rx.recv() => { let _ = server.publish_feedback(exec.clone(), f).await; }
                h = server.receive_new_goal() => if let Ok(h) = h {
                    log.warn("goal refused: busy with another goal");
                    let _ = server.reject_goal(h).await;
                },
                c = server.receive_cancel_request() => {
                    let Ok(c) = c else { continue };
                    if c.contains_goal(&exec.goal_id()) {
                        let _ = server.respond_to_cancel_requests(&c, std::iter::once(exec.goal_id())).await;
                        break None;
                    }
                    let _ = server.respond_to_cancel_requests(&c, std::iter::empty()).await;
                }
            }
        };
        // the work's future goes before the cancel's clean-up runs: it may hold what the clean-up needs
        drop(w);
        if ended.is_some() {
            // feedback the work sent just before it ended (after a cancel the goal takes no more feedback)
            while let Ok(f) = rx.try_recv() {
                let _ = server.publish_feedback(exec.clone(), f).await;
            }
        }
        let (status, result) = match ended {
            Some(e) => e,
            None => {
                log.info("goal cancelled: stopping");
                (GoalEndStatus::Canceled, on_cancel().await)
            }
        };
        if cdr_size(&result) > MAX_REPLY_BYTES {
            log.warn(format!("the result is {} CDR bytes, over the {MAX_REPLY_BYTES} an rclpy client receives", cdr_size(&result)));
        }
        // a client that vanished never asks for the result: do not wait for it for ever, nor keep a new goal waiting
        let sent = server.send_result_response(exec.clone(), status, result);
        let wait = std::time::Duration::from_secs_f64(RESULT_REQUEST_WAIT_S);
        tokio::select! {
            r = tokio::time::timeout(wait, sent) => if !matches!(r, Ok(Ok(()))) {
                log.warn(format!("the goal's client did not ask for the result within {RESULT_REQUEST_WAIT_S} s"));
            },
            h = server.receive_new_goal() => if let Ok(h) = h {
                log.warn("a new goal came before the last goal's client asked for its result: serving the new goal");
                next = Some(h);
            },
            _ = crate::ros::shutdown_signal() => return,
        }
    }
}

/// The largest action result, in CDR bytes, that `fit_reply` lets through. RustDDS fragments a sample larger
/// than one datagram (1452 bytes) and an rclpy (Fast DDS) client drops a *service reply* that came in
/// fragments (topics are not affected): results of 1159 message bytes arrive, of 1500 do not
/// (docs/graph.md, "Action results"). The budget keeps a margin for the reply's headers.
pub const MAX_REPLY_BYTES: usize = 1200;

/// The CDR (little-endian) size of `m`, as it goes on the wire without the encapsulation header.
pub fn cdr_size<T: serde::Serialize>(m: &T) -> usize {
    cdr_encoding::to_vec::<T, byteorder::LittleEndian>(m).map(|v| v.len()).unwrap_or(usize::MAX)
}

/// Shortens the longest of the strings `strings` picks from `r` (halving it, marked with "...") until `r`
/// fits in `MAX_REPLY_BYTES`. Returns how many strings it cut (0: it fitted as it was). A result whose other
/// fields alone are too large stays too large; the caller logs that.
pub fn fit_reply<R: serde::Serialize>(r: &mut R, strings: impl Fn(&mut R) -> Vec<&mut String>) -> usize {
    let mut cuts = 0;
    while cdr_size(r) > MAX_REPLY_BYTES {
        let mut all = strings(r);
        let Some(longest) = all.iter_mut().max_by_key(|s| s.len()) else { break };
        if longest.len() < 16 {
            break;
        }
        let mut keep = longest.len() / 2;
        while !longest.is_char_boundary(keep) {
            keep -= 1;
        }
        longest.truncate(keep);
        longest.push_str("...");
        cuts += 1;
    }
    cuts
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::pincer::{TrialAttempt, TrialResult};
    use std::sync::atomic::Ordering;

    #[test]
    fn a_call_dropped_before_its_result_leaves_its_goal_for_cancel_active() {
        let goals: Arc<std::sync::Mutex<Goals>> = Arc::default();
        let (a, b) = (GoalId::new_random(), GoalId::new_random());
        for (id, ended) in [(a, true), (b, false)] {
            let mut guard = ActiveGuard::start(&goals, id, None::<fn()>);
            assert_eq!(goals.lock().unwrap().running, vec![id], "a started call's goal is running");
            guard.ended = ended;
        }
        let asked = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        for ask in [true, false] {
            let a = asked.clone();
            let mut guard = ActiveGuard::start(
                &goals,
                GoalId::new_random(),
                Some(move || {
                    a.fetch_add(1, Ordering::SeqCst);
                }),
            );
            guard.ended = true;
            if !ask {
                guard.ask_result = None;
            }
        }
        assert_eq!(asked.load(Ordering::SeqCst), 1, "a call that did not ask for its result asks as it ends");
        let g = goals.lock().unwrap();
        assert!(g.running.is_empty(), "a call's end takes its goal off the running list");
        assert_eq!(g.abandoned, vec![b], "only the call dropped before its result is remembered");
        drop(g);
        for _ in 0..2 * MAX_ABANDONED {
            drop(ActiveGuard::start(&goals, GoalId::new_random(), None::<fn()>));
        }
        assert_eq!(goals.lock().unwrap().abandoned.len(), MAX_ABANDONED, "the list is bounded");
    }

    #[test]
    fn a_long_result_is_cut_to_the_reply_budget_longest_text_first() {
        let mut r = TrialResult { message: "short".into(), ..Default::default() };
        assert_eq!(fit_reply(&mut r, |r| vec![&mut r.message]), 0, "a small result stays as it is");
        assert_eq!(r.message, "short");
        r.attempt_log = (0..3).map(|i| TrialAttempt { attempt: i, message: "é".repeat(400), ..Default::default() }).collect();
        let before = cdr_size(&r);
        assert!(before > MAX_REPLY_BYTES, "{before}");
        let cuts = fit_reply(&mut r, |r| {
            let mut v: Vec<&mut String> = r.attempt_log.iter_mut().map(|a| &mut a.message).collect();
            v.push(&mut r.message);
            v
        });
        assert!(cuts >= 3 && cdr_size(&r) <= MAX_REPLY_BYTES, "{cuts} cuts, {} bytes", cdr_size(&r));
        assert!(r.attempt_log.iter().all(|a| a.message.ends_with("...") && a.message.starts_with('é')));
        assert_eq!(r.message, "short", "the short message is not touched");
    }
}
