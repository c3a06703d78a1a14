//! Actions between two nodes over real DDS (RustDDS on loopback, wall clock), checked the way rcl serves
//! them: a goal cancelled before the server answered it is still stopped; a goal's end is on the status
//! topic at once and its result is kept for a client that asks late; a cancel that comes before its goal
//! keeps the goal from running; a cancel of an ended or unknown goal gets ROS 2's answer code.
use futures::FutureExt;
use pincer_common::action::{serve, ActionCaller, GOAL_ANSWER_TIMEOUT_S};
use pincer_common::msg::pincer::{Motion, MotionFeedback, MotionGoal, MotionResult};
use pincer_common::ros::{qos, NodeArgs, PincerNode};
use ros2_client::action::{ActionClient, ActionClientQosPolicies, GoalId, GoalStatusEnum, SendGoalRequest};
use ros2_client::action_msgs::CancelGoalResponseEnum;
use ros2_client::{ActionTypeName, Name, ServiceMapping};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

const ACTION: &str = "/action_goals_test/motion";

fn node(name: &str) -> PincerNode {
    PincerNode::start(name, &[], &NodeArgs { overrides: vec!["use_sim_time:=false".into()], ..Default::default() }).unwrap()
}

/// A goal whose work takes `s` seconds of the server's (wall) clock.
fn goal(s: f64) -> MotionGoal {
    MotionGoal { max_speed: s, ..Default::default() }
}

/// Polls `f` every 20 ms for up to `s` seconds.
async fn within(s: f64, f: impl Fn() -> bool) -> bool {
    let end = Instant::now() + Duration::from_secs_f64(s);
    while Instant::now() < end {
        if f() {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    f()
}

/// Waits up to 5 s (wall) for a future: every answer here comes over loopback in milliseconds.
async fn soon<T>(what: &str, f: impl std::future::Future<Output = T>) -> T {
    tokio::time::timeout(Duration::from_secs(5), f).await.unwrap_or_else(|_| panic!("no {what} within 5 s"))
}

/// A client of the test's action that is not Pincer's `ActionCaller`: it sends and asks only what a test says.
type Raw = ActionClient<MotionGoal, MotionResult, MotionFeedback>;

fn raw_client(n: &mut PincerNode) -> Raw {
    let q = ActionClientQosPolicies {
        goal_service: qos::reliable(10),
        result_service: qos::reliable(10),
        cancel_service: qos::reliable(10),
        feedback_subscription: qos::reliable(10),
        status_subscription: qos::latched(),
    };
    n.node
        .create_action_client::<MotionGoal, MotionResult, MotionFeedback>(
            ServiceMapping::Enhanced,
            &Name::new("/action_goals_test", "motion").unwrap(),
            &ActionTypeName::new(Motion::PACKAGE, Motion::NAME),
            q,
        )
        .unwrap()
}

/// Sends `g` with the id `id` and returns whether the server accepted it.
async fn send_with_id(raw: &Raw, id: GoalId, g: MotionGoal) -> bool {
    let req = raw.goal_client().send_request(SendGoalRequest { goal_id: id, goal: g }).unwrap();
    soon("goal answer", raw.goal_client().async_receive_response(req)).await.unwrap().accepted
}

/// Waits until the status topic shows `id` with `status`.
async fn status_becomes(raw: &Raw, id: GoalId, status: GoalStatusEnum) -> bool {
    let end = Instant::now() + Duration::from_secs(5);
    while Instant::now() < end {
        if let Ok(Ok(a)) = tokio::time::timeout(Duration::from_millis(200), raw.async_receive_status()).await {
            if a.status_list.iter().any(|s| s.goal_info.goal_id == id && s.status == status) {
                return true;
            }
        }
    }
    false
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn actions_are_served_as_rcl_serves_them() {
    // a domain of this test's own, so that no other graph on the machine answers
    std::env::set_var("ROS_DOMAIN_ID", (150 + std::process::id() % 60).to_string());
    let mut server_node = node("action_goals_server");
    let server = server_node.action_server::<MotionGoal, MotionResult, MotionFeedback>(ACTION, (Motion::PACKAGE, Motion::NAME)).unwrap();
    let (started, cancelled) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicUsize::new(0)));
    let (st, ca, log) = (started.clone(), cancelled.clone(), server_node.log.clone());
    tokio::spawn(async move {
        let work = move |g: MotionGoal, _fb| {
            st.fetch_add(1, Ordering::SeqCst);
            async move {
                tokio::time::sleep(Duration::from_secs_f64(g.max_speed)).await;
                (true, MotionResult { outcome: MotionResult::OUTCOME_REACHED.into(), ..Default::default() })
            }
        };
        let on_cancel = move || {
            ca.fetch_add(1, Ordering::SeqCst);
            async { MotionResult { outcome: MotionResult::OUTCOME_CANCELLED.into(), ..Default::default() } }
        };
        serve(&server, &log, |_| Ok(()), work, on_cancel).await;
    });

    let mut caller_node = node("action_goals_caller");
    let caller: ActionCaller<MotionGoal, MotionResult, MotionFeedback> = caller_node.action_caller(ACTION, (Motion::PACKAGE, Motion::NAME)).unwrap();
    // discovery: the first goals may go unanswered
    let mut up = false;
    for _ in 0..6 {
        if let Ok((status, _)) = caller.call(goal(0.05), 10.0, |_| {}).await {
            assert_eq!(status, GoalStatusEnum::Succeeded);
            up = true;
            break;
        }
    }
    assert!(up, "the server never answered a goal");
    let runs = started.load(Ordering::SeqCst);

    // a trial cancelled while its goal is on the wire: the call's future is dropped before the answer
    assert!(caller.call(goal(30.0), 60.0, |_| {}).now_or_never().is_none(), "a goal is answered over DDS, not at once");
    assert!(caller.cancel_active(), "a goal sent but not yet answered is one cancel_active reaches");
    assert!(within(10.0, || cancelled.load(Ordering::SeqCst) == 1).await, "the goal was not cancelled");
    assert_eq!(started.load(Ordering::SeqCst), runs + 1, "the cancelled goal had started");
    let next = caller.call(goal(0.05), 10.0, |_| {}).await;
    assert!(matches!(next, Ok((GoalStatusEnum::Succeeded, _))), "the goal after a cancelled one: {next:?}");

    // a client that never asks for its goal's result (it died, or is not Pincer's)
    let raw = raw_client(&mut caller_node);
    let mut silent = None;
    for _ in 0..5 {
        let id = GoalId::new_random();
        let req = raw.goal_client().send_request(SendGoalRequest { goal_id: id, goal: goal(0.2) }).unwrap();
        if let Ok(Ok(a)) = tokio::time::timeout(Duration::from_secs(2), raw.goal_client().async_receive_response(req)).await {
            assert!(a.accepted, "the raw client's goal was refused");
            silent = Some(id);
            break;
        }
    }
    let silent = silent.expect("the raw client's goal was not answered");
    assert!(status_becomes(&raw, silent, GoalStatusEnum::Succeeded).await, "the goal's end is not on the status topic");
    let t = Instant::now();
    let next = caller.call(goal(0.05), 10.0, |_| {}).await;
    assert!(
        matches!(next, Ok((GoalStatusEnum::Succeeded, _))),
        "a goal after one whose client never asked for the result (bound {GOAL_ANSWER_TIMEOUT_S} s): {next:?} after {:.1} s",
        t.elapsed().as_secs_f64()
    );
    // the result of a goal that ended before its client asked, and of one the server never had
    let req = raw.request_result(silent).unwrap();
    let late = soon("late result", raw.result_client().async_receive_response(req)).await.unwrap();
    assert_eq!((late.status, late.result.outcome.as_str()), (GoalStatusEnum::Succeeded, MotionResult::OUTCOME_REACHED), "a late result request");
    let req = raw.request_result(GoalId::new_random()).unwrap();
    let unknown = soon("unknown goal's result", raw.result_client().async_receive_response(req)).await.unwrap();
    assert_eq!(unknown.status, GoalStatusEnum::Unknown, "the result of a goal the server never had");

    // a cancel of an ended goal, and one that comes before its goal
    let req = raw.cancel_goal(silent).unwrap();
    let c = soon("cancel answer", raw.cancel_client().async_receive_response(req)).await.unwrap();
    assert_eq!(c.return_code, CancelGoalResponseEnum::GoalTerminated, "a cancel of an ended goal");
    let early = GoalId::new_random();
    let req = raw.cancel_goal(early).unwrap();
    let c = soon("cancel answer", raw.cancel_client().async_receive_response(req)).await.unwrap();
    assert_eq!(c.return_code, CancelGoalResponseEnum::UnknownGoal, "a cancel of a goal that has not come");
    let before = started.load(Ordering::SeqCst);
    assert!(!send_with_id(&raw, early, goal(0.05)).await, "a goal cancelled before it came was accepted");
    assert_eq!(started.load(Ordering::SeqCst), before, "a goal cancelled before it came ran");
    assert!(send_with_id(&raw, GoalId::new_random(), goal(0.05)).await, "the next goal was refused");
}
