//! Actions between two nodes over real DDS (RustDDS on loopback, wall clock): a goal cancelled before the
//! server answered it is still stopped, and a client that never asks for its result does not keep the
//! server from the next goal.
use futures::FutureExt;
use pincer_common::action::{serve, ActionCaller, GOAL_ANSWER_TIMEOUT_S};
use pincer_common::msg::pincer::{Motion, MotionFeedback, MotionGoal, MotionResult};
use pincer_common::ros::{qos, NodeArgs, PincerNode};
use ros2_client::action::{ActionClientQosPolicies, GoalStatusEnum};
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_goal_cancelled_before_its_answer_stops_and_the_server_serves_the_next() {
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
    let q = ActionClientQosPolicies {
        goal_service: qos::reliable(10),
        result_service: qos::reliable(10),
        cancel_service: qos::reliable(10),
        feedback_subscription: qos::reliable(10),
        status_subscription: qos::latched(),
    };
    let raw = caller_node
        .node
        .create_action_client::<MotionGoal, MotionResult, MotionFeedback>(
            ServiceMapping::Enhanced,
            &Name::new("/action_goals_test", "motion").unwrap(),
            &ActionTypeName::new(Motion::PACKAGE, Motion::NAME),
            q,
        )
        .unwrap();
    let mut accepted = false;
    for _ in 0..5 {
        let (req, _) = raw.send_goal(goal(0.2)).unwrap();
        if let Ok(Ok(a)) = tokio::time::timeout(Duration::from_secs(2), raw.goal_client().async_receive_response(req)).await {
            accepted = a.accepted;
            break;
        }
    }
    assert!(accepted, "the raw client's goal was not accepted");
    tokio::time::sleep(Duration::from_millis(500)).await;
    let t = Instant::now();
    let next = caller.call(goal(0.05), 10.0, |_| {}).await;
    assert!(
        matches!(next, Ok((GoalStatusEnum::Succeeded, _))),
        "a goal after one whose client never asked for the result (bound {GOAL_ANSWER_TIMEOUT_S} s): {next:?} after {:.1} s",
        t.elapsed().as_secs_f64()
    );
}
