//! ROS 2 actions on ros2-client: a server that serves one goal at a time the way rcl does (feedback from the
//! work, a cancel that stops the work and still ends with a result, results kept for late requests), and a
//! caller that bounds every wait in sim time.
use crate::ros::{PincerNode, SimClock};
use anyhow::{anyhow, Result};
use ros2_client::action::{
    ActionClient, ActionClientQosPolicies, ActionServerQosPolicies, CancelGoalRequest, CancelGoalResponse, GetResultResponse, GoalId, GoalInfo,
    GoalStatusEnum, SendGoalRequest, SendGoalResponse,
};
use ros2_client::action_msgs::{CancelGoalResponseEnum, GoalStatus, GoalStatusArray};
use ros2_client::builtin_interfaces::Time;
use ros2_client::{ActionTypeName, Message, Name, QosProfile, ServiceMapping};
use std::collections::VecDeque;
use std::future::Future;
use std::pin::Pin;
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
    /// An action server on `name` (e.g. `/pincer/trial`), stamped with this node's sim time; `serve` serves it.
    pub fn action_server<G, R, F>(&mut self, name: &str, ty: ActionType) -> Result<ActionServer<G, R, F>>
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
        Ok(ActionServer { raw: s, clock: self.clock.clone() })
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

/// How many finished goals a server remembers, with their results, for result requests that come after the
/// goal's end and for the status topic; older ones are forgotten. (rcl forgets them after its `result_timeout`,
/// 15 minutes of the node's clock, and lists every goal it keeps on each status message: with a motion goal per
/// 1 cm approach step that would be hundreds of goals a message.)
pub const KEEP_FINISHED: usize = 16;

/// How many ids a server remembers of goals that a cancel named before they came.
pub const KEEP_CANCELLED_EARLY: usize = 16;

/// How many result requests for the running goal a server holds until the goal ends.
const MAX_WAITING_RESULT_REQUESTS: usize = 16;

/// Why a server refused a goal.
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    /// another goal runs (one at a time)
    Busy,
    /// a cancel request named this goal before the goal came
    CancelledEarly,
    /// a goal with this id is running or was served
    Duplicate,
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::Busy => write!(f, "busy with another goal"),
            Refusal::CancelledEarly => write!(f, "a cancel request named the goal before it came"),
            Refusal::Duplicate => write!(f, "a goal with this id was already served"),
        }
    }
}

/// What a server answers to a result request.
#[derive(Debug, PartialEq)]
pub enum ResultAnswer<R> {
    /// the goal has ended (or is unknown: status UNKNOWN, a default result): answer now
    Now(GoalStatusEnum, R),
    /// the goal runs: the answer goes out when it ends
    AtEnd,
}

#[derive(Debug, Clone, Copy)]
struct Running {
    id: GoalId,
    stamp: Time,
    status: GoalStatusEnum,
}

/// A server's goals as rcl keeps them, without DDS: the running goal, the last `KEEP_FINISHED` goals with their
/// status and result, the result requests waiting for the running goal (request ids of type `Q`), and the ids
/// cancelled before their goal came. `serve` does what it says.
#[derive(Debug)]
pub struct GoalTable<R, Q> {
    running: Option<Running>,
    finished: VecDeque<(GoalInfo, GoalStatusEnum, R)>,
    /// result requests for the running goal (only its requests wait: `finish` answers them all)
    waiting: Vec<Q>,
    cancelled_early: VecDeque<GoalId>,
}

impl<R, Q> Default for GoalTable<R, Q> {
    fn default() -> Self {
        GoalTable { running: None, finished: VecDeque::new(), waiting: Vec::new(), cancelled_early: VecDeque::new() }
    }
}

impl<R: Clone + Default, Q> GoalTable<R, Q> {
    /// Whether `id` is the running goal or one of the finished goals the table keeps.
    fn knows(&self, id: GoalId) -> bool {
        self.running.is_some_and(|r| r.id == id) || self.finished.iter().any(|f| f.0.goal_id == id)
    }

    /// A goal request for `id`: Ok makes it the running goal (status EXECUTING, accepted at `stamp`).
    pub fn accept(&mut self, id: GoalId, stamp: Time) -> Result<(), Refusal> {
        if let Some(i) = self.cancelled_early.iter().position(|g| *g == id) {
            self.cancelled_early.remove(i);
            return Err(Refusal::CancelledEarly);
        }
        if self.knows(id) {
            return Err(Refusal::Duplicate);
        }
        if self.running.is_some() {
            return Err(Refusal::Busy);
        }
        self.running = Some(Running { id, stamp, status: GoalStatusEnum::Executing });
        Ok(())
    }

    /// The running goal's id, if one runs and is not being cancelled.
    pub fn executing(&self) -> Option<GoalId> {
        self.running.filter(|r| r.status == GoalStatusEnum::Executing).map(|r| r.id)
    }

    /// A cancel request naming `req` (ROS 2's rules: a zero id and zero stamp cancels every goal; a zero id and a
    /// stamp, those accepted at or before it; an id, that goal, and with a stamp also those accepted at or
    /// before it). The running goal, when it is one of them, turns CANCELING. The answer's code: no error when
    /// a goal turns CANCELING; the goal id unknown (remembered: the goal, when it comes, is refused); the goal
    /// already ended; otherwise rejected (nothing to cancel).
    pub fn cancel(&mut self, req: &GoalInfo) -> (CancelGoalResponseEnum, Vec<GoalInfo>) {
        let by_id = req.goal_id != GoalId::ZERO;
        let all = !by_id && req.stamp == Time::ZERO;
        let by_stamp = req.stamp != Time::ZERO;
        if let Some(r) = self.running.as_mut().filter(|r| r.status == GoalStatusEnum::Executing) {
            if all || (by_id && r.id == req.goal_id) || (by_stamp && r.stamp <= req.stamp) {
                r.status = GoalStatusEnum::Canceling;
                return (CancelGoalResponseEnum::None, vec![GoalInfo { goal_id: r.id, stamp: r.stamp }]);
            }
        }
        if by_id {
            if self.knows(req.goal_id) {
                return (CancelGoalResponseEnum::GoalTerminated, vec![]);
            }
            if !self.cancelled_early.contains(&req.goal_id) {
                self.cancelled_early.push_back(req.goal_id);
                if self.cancelled_early.len() > KEEP_CANCELLED_EARLY {
                    self.cancelled_early.pop_front();
                }
            }
            return (CancelGoalResponseEnum::UnknownGoal, vec![]);
        }
        (CancelGoalResponseEnum::Rejected, vec![])
    }

    /// A result request `q` for `id`.
    pub fn result_request(&mut self, id: GoalId, q: Q) -> ResultAnswer<R> {
        if let Some(f) = self.finished.iter().find(|f| f.0.goal_id == id) {
            return ResultAnswer::Now(f.1, f.2.clone());
        }
        if self.running.is_some_and(|r| r.id == id) && self.waiting.len() < MAX_WAITING_RESULT_REQUESTS {
            self.waiting.push(q);
            return ResultAnswer::AtEnd;
        }
        ResultAnswer::Now(GoalStatusEnum::Unknown, R::default())
    }

    /// Ends the running goal with `status` (SUCCEEDED, ABORTED or CANCELED) and `result`; returns the result
    /// requests that waited for it. Nothing when no goal runs.
    pub fn finish(&mut self, status: GoalStatusEnum, result: R) -> Vec<Q> {
        let Some(r) = self.running.take() else { return vec![] };
        self.finished.push_back((GoalInfo { goal_id: r.id, stamp: r.stamp }, status, result));
        if self.finished.len() > KEEP_FINISHED {
            self.finished.pop_front();
        }
        std::mem::take(&mut self.waiting)
    }

    /// Every goal the table knows with its status, oldest first: what the status topic carries.
    pub fn statuses(&self) -> Vec<GoalStatus> {
        let mut v: Vec<GoalStatus> = self.finished.iter().map(|f| GoalStatus { goal_info: f.0.clone(), status: f.1 }).collect();
        if let Some(r) = self.running {
            v.push(GoalStatus { goal_info: GoalInfo { goal_id: r.id, stamp: r.stamp }, status: r.status });
        }
        v
    }
}

/// An action server on a node's sim clock: served by `serve`.
pub struct ActionServer<G: Message + Clone, R: Message + Clone, F: Message> {
    raw: ros2_client::action::ActionServer<G, R, F>,
    clock: SimClock,
}

/// Sends work progress from the goal's work to the server loop, which publishes it as feedback.
pub type FeedbackTx<F> = tokio::sync::mpsc::UnboundedSender<F>;

/// What the server loop woke for.
enum Event<G, R, F> {
    Shutdown,
    Goal(ros2_client::service::RmwRequestId, SendGoalRequest<G>),
    Cancel(ros2_client::service::RmwRequestId, CancelGoalRequest),
    Result(ros2_client::service::RmwRequestId, GoalId),
    /// the work or the cancel's clean-up ended
    Ended(GoalStatusEnum, R),
    Feedback(F),
    Unreadable(&'static str, String),
}

/// The goal's work, or after a cancel its clean-up, as the server loop polls it.
enum Job<WF, CF> {
    Idle,
    Work(Pin<Box<WF>>),
    Cleanup(Pin<Box<CF>>),
}

/// Serves goals of one action one at a time until shutdown, as rcl's action server does. For each goal:
/// `check` accepts (Ok) or rejects it (Err with the reason, logged); a goal while one runs is rejected (busy);
/// an accepted goal runs `work` with a feedback sender; a cancel request for it drops `work`'s future and runs
/// `on_cancel`, whose result ends the goal CANCELED. `work` returns whether the goal succeeded and its result.
/// A goal's end is on the status topic at once, and its result goes to every result request, before or after
/// the end (the last `KEEP_FINISHED` goals); result requests, cancels and goals are answered while a goal runs
/// or cleans up. Nothing here waits on wall time.
pub async fn serve<G, R, F, W, WF, C, CF>(
    server: &ActionServer<G, R, F>,
    log: &crate::ros::Logger,
    mut check: impl FnMut(&G) -> std::result::Result<(), String>,
    mut work: W,
    mut on_cancel: C,
) where
    G: Message + Clone + 'static,
    R: Message + Clone + Default + 'static,
    F: Message + 'static,
    W: FnMut(G, FeedbackTx<F>) -> WF,
    WF: Future<Output = (bool, R)>,
    C: FnMut() -> CF,
    CF: Future<Output = R>,
{
    let (goals, cancels, results) = server.raw.servers();
    let mut table: GoalTable<R, ros2_client::service::RmwRequestId> = GoalTable::default();
    let mut job: Job<WF, CF> = Job::Idle;
    // the running goal's feedback (a new channel per goal: nothing of the last goal's reaches the next)
    let mut rx = tokio::sync::mpsc::unbounded_channel::<F>().1;
    let publish_statuses = |t: &GoalTable<R, _>| {
        let _ = server.raw.send_goal_statuses(GoalStatusArray { status_list: t.statuses() });
    };
    loop {
        let event = {
            let working = matches!(job, Job::Work(_));
            let ended = async {
                match &mut job {
                    Job::Idle => std::future::pending().await,
                    Job::Work(w) => {
                        let (ok, r) = w.await;
                        Event::Ended(if ok { GoalStatusEnum::Succeeded } else { GoalStatusEnum::Aborted }, r)
                    }
                    Job::Cleanup(c) => Event::Ended(GoalStatusEnum::Canceled, c.await),
                }
            };
            tokio::select! {
                // a goal and a cancel of it that are both waiting: the goal first, or the cancel finds nothing to stop
                biased;
                _ = crate::ros::shutdown_signal() => Event::Shutdown,
                e = ended => e,
                Some(f) = rx.recv(), if working => Event::Feedback(f),
                g = goals.async_receive_request() => match g {
                    Ok((q, g)) => Event::Goal(q, g),
                    Err(e) => Event::Unreadable("goal", format!("{e:?}")),
                },
                c = cancels.async_receive_request() => match c {
                    Ok((q, c)) => Event::Cancel(q, c),
                    Err(e) => Event::Unreadable("cancel", format!("{e:?}")),
                },
                r = results.async_receive_request() => match r {
                    Ok((q, r)) => Event::Result(q, r.goal_id),
                    Err(e) => Event::Unreadable("result", format!("{e:?}")),
                },
            }
        };
        match event {
            Event::Shutdown => return,
            Event::Unreadable(what, e) => log.warn(format!("{what} request unreadable: {e}")),
            Event::Feedback(f) => {
                if let Some(id) = table.executing() {
                    let _ = server.raw.send_feedback(id, f);
                }
            }
            Event::Goal(q, SendGoalRequest { goal_id, goal }) => {
                let stamp = Time::from_nanos(server.clock.now().to_nanos());
                let verdict = check(&goal).and_then(|()| table.accept(goal_id, stamp).map_err(|r| r.to_string()));
                let accepted = verdict.is_ok();
                if let Err(why) = verdict {
                    log.warn(format!("goal refused: {why}"));
                }
                let _ = goals.send_response(q, SendGoalResponse { accepted, stamp });
                if accepted {
                    publish_statuses(&table);
                    let (tx, goal_rx) = tokio::sync::mpsc::unbounded_channel::<F>();
                    rx = goal_rx;
                    job = Job::Work(Box::pin(work(goal, tx)));
                }
            }
            Event::Cancel(q, c) => {
                let (return_code, goals_canceling) = table.cancel(c.goal_info());
                let cancelling = !goals_canceling.is_empty();
                let _ = cancels.send_response(q, CancelGoalResponse { return_code, goals_canceling });
                if cancelling {
                    log.info("goal cancelled: stopping");
                    publish_statuses(&table);
                    // the work's future goes before the clean-up runs: it may hold what the clean-up needs
                    drop(std::mem::replace(&mut job, Job::Idle));
                    job = Job::Cleanup(Box::pin(on_cancel()));
                }
            }
            Event::Result(q, id) => {
                if let ResultAnswer::Now(status, result) = table.result_request(id, q) {
                    let _ = results.send_response(q, GetResultResponse { status, result });
                }
            }
            Event::Ended(status, result) => {
                job = Job::Idle;
                if status != GoalStatusEnum::Canceled {
                    // feedback the work sent just before it ended (after a cancel the goal takes no more)
                    if let Some(id) = table.executing() {
                        while let Ok(f) = rx.try_recv() {
                            let _ = server.raw.send_feedback(id, f);
                        }
                    }
                }
                let size = cdr_size(&result);
                if size > MAX_REPLY_BYTES {
                    log.warn(format!("the result is {size} CDR bytes, over the {MAX_REPLY_BYTES} an rclpy client receives"));
                }
                for q in table.finish(status, result.clone()) {
                    let _ = results.send_response(q, GetResultResponse { status, result: result.clone() });
                }
                publish_statuses(&table);
            }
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
    use crate::msg::pincer::{MotionResult, TrialAttempt, TrialResult};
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

    fn ids(n: usize) -> Vec<GoalId> {
        (0..n).map(|_| GoalId::new_random()).collect()
    }

    fn ok(s: &str) -> MotionResult {
        MotionResult { outcome: s.into(), ..Default::default() }
    }

    #[test]
    fn a_goal_table_runs_one_goal_and_keeps_the_results_of_the_ended() {
        let mut t: GoalTable<MotionResult, u32> = GoalTable::default();
        let g = ids(3);
        assert_eq!(t.accept(g[0], Time::from_nanos(5)), Ok(()));
        assert_eq!(t.executing(), Some(g[0]));
        assert_eq!(t.accept(g[1], Time::from_nanos(6)), Err(Refusal::Busy), "one goal at a time");
        assert_eq!(t.result_request(g[0], 1), ResultAnswer::AtEnd, "a result request while the goal runs waits");
        assert_eq!(t.result_request(g[0], 2), ResultAnswer::AtEnd);
        assert_eq!(t.statuses().iter().map(|s| s.status).collect::<Vec<_>>(), vec![GoalStatusEnum::Executing]);
        assert_eq!(t.finish(GoalStatusEnum::Succeeded, ok("reached")), vec![1, 2], "both waiting requests are answered at the end");
        assert_eq!(t.executing(), None);
        assert_eq!(t.statuses()[0].status, GoalStatusEnum::Succeeded, "the end is on the status at once");
        assert_eq!(t.result_request(g[0], 3), ResultAnswer::Now(GoalStatusEnum::Succeeded, ok("reached")), "a late request");
        assert_eq!(t.result_request(g[2], 4), ResultAnswer::Now(GoalStatusEnum::Unknown, MotionResult::default()), "an unknown goal");
        assert_eq!(t.accept(g[0], Time::from_nanos(7)), Err(Refusal::Duplicate), "an id served before");
        assert_eq!(t.accept(g[1], Time::from_nanos(8)), Ok(()), "the next goal once the last has ended");
        assert!(t.finish(GoalStatusEnum::Aborted, ok("timeout")).is_empty());
        assert!(t.finish(GoalStatusEnum::Aborted, ok("x")).is_empty(), "finish with no goal running does nothing");
        assert_eq!(t.statuses().len(), 2);
        for id in ids(2 * KEEP_FINISHED) {
            t.accept(id, Time::from_nanos(9)).unwrap();
            t.finish(GoalStatusEnum::Succeeded, ok("reached"));
        }
        assert_eq!(t.statuses().len(), KEEP_FINISHED, "the table keeps the last goals only");
        assert_eq!(t.result_request(g[0], 5), ResultAnswer::Now(GoalStatusEnum::Unknown, MotionResult::default()), "a forgotten goal");
    }

    #[test]
    fn a_goal_table_answers_cancels_with_ros2s_codes() {
        let mut t: GoalTable<MotionResult, u32> = GoalTable::default();
        let g = ids(4);
        let info = |id: GoalId, ns: i64| GoalInfo { goal_id: id, stamp: Time::from_nanos(ns) };
        let all = GoalInfo { goal_id: GoalId::ZERO, stamp: Time::ZERO };
        let (code, list) = t.cancel(&all);
        assert_eq!((code, list.len()), (CancelGoalResponseEnum::Rejected, 0), "nothing runs: nothing to cancel");
        // a cancel that comes before its goal: the goal, when it comes, is refused
        assert_eq!(t.cancel(&GoalInfo { stamp: Time::ZERO, ..info(g[0], 0) }).0, CancelGoalResponseEnum::UnknownGoal);
        assert_eq!(t.accept(g[0], Time::from_nanos(10)), Err(Refusal::CancelledEarly));
        assert_eq!(t.accept(g[1], Time::from_nanos(10)), Ok(()), "the memory is per goal id");
        // by id, by stamp, all
        assert_eq!(t.cancel(&info(g[2], 0)).0, CancelGoalResponseEnum::UnknownGoal, "another goal's id cancels nothing");
        assert_eq!(t.executing(), Some(g[1]));
        assert_eq!(t.cancel(&info(GoalId::ZERO, 9)).0, CancelGoalResponseEnum::Rejected, "accepted after the stamp");
        let (code, list) = t.cancel(&info(GoalId::ZERO, 10));
        assert_eq!((code, list.len()), (CancelGoalResponseEnum::None, 1), "accepted at the stamp");
        assert_eq!(list[0].goal_id, g[1]);
        assert_eq!(t.statuses()[0].status, GoalStatusEnum::Canceling);
        assert_eq!(t.executing(), None, "a cancelling goal takes no feedback");
        assert_eq!(t.cancel(&info(g[1], 0)).0, CancelGoalResponseEnum::GoalTerminated, "a goal already cancelling");
        assert_eq!(t.accept(g[3], Time::from_nanos(11)), Err(Refusal::Busy), "busy while the clean-up runs");
        t.finish(GoalStatusEnum::Canceled, ok("cancelled"));
        assert_eq!(t.cancel(&info(g[1], 0)).0, CancelGoalResponseEnum::GoalTerminated, "an ended goal");
        assert_eq!(t.accept(g[3], Time::from_nanos(12)), Ok(()));
        assert_eq!(t.cancel(&all).1.len(), 1, "zero id and zero stamp cancel the goal that runs");
        for id in ids(2 * KEEP_CANCELLED_EARLY) {
            t.cancel(&info(id, 0));
        }
        assert_eq!(t.cancelled_early.len(), KEEP_CANCELLED_EARLY, "the early cancels are bounded");
    }
}
