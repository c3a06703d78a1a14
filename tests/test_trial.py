"""Issue 7 over DDS: the motion node and full grasp trials (sim_bridge + every node), judged by the simulator's
ground truth: a grasp, a grasp after the object was knocked aside by the first attempt (SIFT re-tracking), an
empty board and an object out of reach. The seeded batch (`launch_scripts/trial --object @objects --trials 30
--report`) is the long evaluation; this is its small slice."""
import json
import math
import os
import subprocess
import sys
import time

import pytest

from conftest import BIN, ROOT, fresh_domain, start_graph

pytestmark = pytest.mark.timeout(900)


@pytest.fixture(scope="module")
def trial_graph(tmp_path_factory):
    """The whole graph in a domain of its own, and a trial runner in it."""
    out = str(tmp_path_factory.mktemp("trials"))
    old = os.environ.get("ROS_DOMAIN_ID")
    os.environ["ROS_DOMAIN_ID"] = str(fresh_domain())
    from pincer_launch import ALL_NODES
    from trial_runner import Runner
    g = start_graph(ALL_NODES, overrides=[("projection", "pixel_source:=grasp_point"), ("grasp_exec", f"result_dir:={out}/results")],
                    log_dir=os.path.join(out, "logs"))
    runner = None
    try:
        runner = Runner(out)
        runner.wait_ready(timeout=120)
        yield runner, g, out
    finally:
        if runner:
            runner.close()
        g.stop()
        if old is None:
            os.environ.pop("ROS_DOMAIN_ID", None)
        else:
            os.environ["ROS_DOMAIN_ID"] = old


def fk(names, joints):
    line = json.dumps(dict(zip(names, joints)))
    out = subprocess.run([os.path.join(BIN, "pincer_fk"), "--urdf", os.path.join(ROOT, "urdf", "baxter_right_arm.urdf"), "--links", "right_gripper"],
                         input=line, capture_output=True, text=True, timeout=30, check=True)
    return json.loads(out.stdout.splitlines()[0])


def test_motion_action_reaches_straight_line_goals_and_refuses_unreachable_ones(trial_graph):
    runner, g, _ = trial_graph
    from action_msgs.msg import GoalStatus
    from geometry_msgs.msg import Pose
    from rclpy.action import ActionClient
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from pincer_msgs.action import Motion
    from pincer_actions import call_action
    runner.reset("box", 1)
    rel = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE)
    client = ActionClient(runner.node, Motion, "/pincer/motion")
    js, feedback = [], []
    runner.node.create_subscription(JointState, "/robot/joint_states", js.append, rel)
    runner.spin(20, until=lambda: client.server_is_ready() and js)

    def goal(xyz, yaw=0.0, straight=True, check=False):
        p = Pose()
        p.position.x, p.position.y, p.position.z = xyz
        # gripper z down, x at `yaw`: a rotation of pi about the axis (cos(yaw/2), sin(yaw/2), 0)
        p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = math.cos(yaw / 2), math.sin(yaw / 2), 0.0, 0.0
        m = Motion.Goal(frame_id="base", tip="right_gripper", pose=p, straight_line=straight, check_only=check)
        return call_action(runner, client, m, timeout=30, feedback=feedback.append)

    status, r = goal((0.55, -0.30, -0.10), straight=False)
    assert status == GoalStatus.STATUS_SUCCEEDED and r.outcome == Motion.Result.OUTCOME_REACHED, r
    feedback.clear()
    status, r = goal((0.55, -0.30, -0.17))
    assert r.outcome == Motion.Result.OUTCOME_REACHED and r.waypoints >= 7, r
    # feedback while moving: progress rises to 1
    prog = [f.progress for f in feedback]
    assert len(prog) >= 2 and prog == sorted(prog) and prog[-1] > 0.5, prog
    # "reached" is every joint within arrive_tol (3 mrad) of the plan's end, which allows a few mm at the
    # tip while the position controller still converges: judge the pose once the arm has settled
    runner.spin(0.5)
    names, q = list(js[-1].name), list(js[-1].position)
    tcp = fk(names, q)["right_gripper"][:3]  # x y z, then the quaternion
    assert abs(tcp[0] - 0.55) < 0.003 and abs(tcp[1] + 0.30) < 0.003 and abs(tcp[2] + 0.17) < 0.003, tcp
    # unreachable: aborted with the reason in the result, nothing sent (the arm stays where it is)
    runner.spin(1.0)  # let the last move settle
    before = list(js[-1].position)
    t0 = time.monotonic()
    status, r = goal((1.40, -0.30, -0.18))
    assert status == GoalStatus.STATUS_ABORTED and r.outcome == Motion.Result.OUTCOME_UNREACHABLE and "unreachable" in r.message, r
    assert time.monotonic() - t0 < 10
    runner.spin(1.0)
    assert max(abs(a - b) for a, b in zip(before, js[-1].position)) < 2e-3
    # a NaN in the pose is refused the same way, with its own reason
    status, r = goal((float("nan"), -0.30, -0.18))
    assert r.outcome == Motion.Result.OUTCOME_UNREACHABLE and "NaN" in r.message, r
    assert goal((0.60, -0.25, -0.15), check=True)[1].outcome == Motion.Result.OUTCOME_REACHABLE
    # a result whose text would not fit one datagram still arrives, its message shortened (docs/graph.md)
    long_tip = Motion.Goal(frame_id="base", tip="x" * 3000)
    status, r = call_action(runner, client, long_tip, timeout=30)
    assert r.outcome == Motion.Result.OUTCOME_UNREACHABLE and r.message.startswith("unknown tip") and r.message.endswith("..."), r.message[:80]
    client.destroy()


def test_trial_action_feedback_and_a_cancel_mid_descent(trial_graph):
    """A trial sent as an action goal from rclpy: feedback for every stage; a cancel once the descent has
    started ends it with a result (reason cancelled), the gripper open and still, the arm still."""
    runner, g, out = trial_graph
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from pincer_msgs.action import Trial
    from pincer_msgs.msg import GripperState
    rel = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE)
    js, grip = [], []
    runner.node.create_subscription(JointState, "/robot/joint_states", js.append, rel)
    runner.node.create_subscription(GripperState, "/robot/end_effector/right_gripper/state", grip.append, rel)
    client = ActionClient(runner.node, Trial, "/pincer/trial")
    assert runner.spin(20, until=client.server_is_ready)
    runner.reset("box", 2)
    stages = []
    send = client.send_goal_async(Trial.Goal(trial_id="t_cancel", grasp_source="grasp_point"),
                                  feedback_callback=lambda m: stages.append(m.feedback.stage))
    assert runner.spin(30, until=send.done) and send.result().accepted
    gh = send.result()
    res = gh.get_result_async()
    assert runner.spin(180, until=lambda: Trial.Feedback.STAGE_DESCEND in stages or res.done()), stages
    assert not res.done(), f"the trial ended before it descended: {stages}"
    runner.spin(0.3)  # well into the descent
    gh.cancel_goal_async()
    assert runner.spin(60, until=res.done), stages
    r = res.result()
    assert r.status == GoalStatus.STATUS_CANCELED and r.result.reason == Trial.Result.REASON_CANCELLED, r
    assert "gripper open" in r.result.message and "arm still" in r.result.message, r.result.message
    assert stages[:2] == [Trial.Feedback.STAGE_CHECK_REACH, Trial.Feedback.STAGE_APPROACH], stages
    assert stages[-1] == Trial.Feedback.STAGE_DESCEND, stages  # a cancelling goal takes no more feedback
    with open(os.path.join(out, "results", "t_cancel.json")) as f:
        rec = json.load(f)
    assert rec["reason"] == "cancelled" and not rec["success"], rec
    # the gripper is open and not moving, the arm does not move any more
    runner.spin(1.0)
    assert not grip[-1].moving and grip[-1].position > 0.04, grip[-1]
    q0 = list(js[-1].position)
    runner.spin(1.0)
    assert max(abs(a - b) for a, b in zip(q0, js[-1].position)) < 1e-3
    # a goal with an unknown grasp source is rejected
    send = client.send_goal_async(Trial.Goal(trial_id="t_bad", grasp_source="magic"))
    assert runner.spin(30, until=send.done) and not send.result().accepted
    client.destroy()


def test_trial_grasps_the_screwdriver_and_the_ground_truth_agrees(trial_graph):
    runner, g, out = trial_graph
    r = runner.trial("t_screwdriver", "screwdriver", 4)
    assert r["success"] and r["verified"] and r["reason"] == "grasped", r
    assert r["lifted_m"] > 0.05
    assert r["attempt_log"][0]["force_closed"] > 4.0
    with open(os.path.join(out, "results", "t_screwdriver.json")) as f:
        rec = json.load(f)
    assert rec["success"] and rec["attempts"][0]["pixel_source"] == "grasp_point"
    assert {"check_reach", "approach", "observe", "descend", "close", "lift", "recheck"} <= {s for s, _ in rec["stages"]}
    # an annotated debug image was saved at the stage transitions
    frames = os.listdir(os.path.join(out, "frames", "t_screwdriver"))
    assert len(frames) >= 5 and "01_a0_check_reach.jpg" in frames, frames
    # the action's feedback named every stage, in order, ending with done
    stages = [e.stage for e in runner.events]
    assert stages[0] == "check_reach" and stages[-1] == "done" and stages.index("descend") < stages.index("lift"), stages


def test_object_knocked_aside_by_the_first_attempt_is_found_again_by_sift(trial_graph):
    runner, g, _ = trial_graph
    from geometry_msgs.msg import Pose2D
    knocked = []

    def knock(ev):
        # the first descent has started: push the object 6.5 cm across its long axis (clear of the open fingers)
        # and turn it by 20 degrees, so the jaws close on nothing
        if ev.stage == "descend" and ev.attempt == 1 and not knocked:
            runner.displace_pub.publish(Pose2D(x=0.0, y=0.065, theta=0.35))
            knocked.append(ev)

    runner.on_event = knock
    try:
        r = runner.trial("t_knocked", "stapler", 5, pose=(0.60, -0.34, 0.0))
    finally:
        runner.on_event = None
    assert knocked, "the trial never descended"
    assert r["success"] and r["verified"], r
    assert r["attempts"] >= 2, r
    assert r["attempt_log"][0]["outcome"] in ("no_force", "dropped"), r["attempt_log"]
    assert r["attempt_log"][1]["source"] == "sift", r["attempt_log"]


def test_empty_board_and_object_out_of_reach_end_quickly_with_the_reason(trial_graph):
    runner, g, _ = trial_graph
    t0 = time.monotonic()
    r = runner.trial("t_empty", "none", 1)
    assert r["reason"] == "no_object" and not r["success"], r
    assert r["sim_s"] < 5.0 and time.monotonic() - t0 < 30
    # the board's far corner: in the start view, but the camera cannot look down on it from the approach height
    r = runner.trial("t_far", "cylinder", 1, pose=(0.79, -0.46, 0.0))
    assert r["reason"] == "out_of_reach" and not r["success"], r
    assert "cannot" in r["message"] and r["sim_s"] < 5.0, r


def test_a_trial_from_a_grasp_source_that_is_not_running_ends_node_lost_naming_it(trial_graph):
    """The graph here has no tool_id (launch starts it only when named): a goal that asks for its grasp pixel
    ends at its first observe with node_lost naming tool_id, not after five empty attempts and the fallback."""
    runner, g, _ = trial_graph
    r = runner.trial("t_no_tool_id", "screwdriver", 1, source="tool_id")
    assert r["reason"] == "node_lost" and not r["success"], r
    assert "tool_id: no answer to any frame" in r["message"] and "stage observe" in r["message"], r
    assert r["attempts"] == 1 and r["attempt_log"][0]["outcome"] == "no_target", r["attempt_log"]


def test_an_object_too_heavy_for_the_first_grip_is_held_by_a_harder_one(trial_graph):
    """A 3 kg box slides out of the 20 N grip in the lift; each drop makes the next grip 1.5 times harder (up to the
    gripper's 40 N), and the ground truth has the box lifted."""
    runner, g, _ = trial_graph
    r = runner.trial("t_heavy", os.path.join(ROOT, "urdf", "extra", "heavy_box.urdf"), 1)
    log = r["attempt_log"]
    assert r["success"] and r["verified"], (r["reason"], r["message"], log)
    assert log[0]["outcome"] == "dropped" and "the next grip closes with 30 N (was 20 N)" in log[0]["message"], log[0]
    assert log[-1]["outcome"] == "ok" and log[-1]["force_lifted"] > 25.0, log[-1]


def set_sim_param(runner, name, value):
    """sim_bridge's run-time parameter over its ROS 2 parameter service, as `ros2 param set` would."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    cli = runner.node.create_client(SetParameters, "/sim_bridge/set_parameters")
    assert cli.wait_for_service(timeout_sec=10.0)
    fut = cli.call_async(SetParameters.Request(parameters=[
        Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=int(value)))]))
    runner.spin(10.0, until=fut.done)
    assert fut.done() and fut.result().results[0].successful, fut.result()


def test_a_grasp_that_fails_in_place_is_not_repeated(trial_graph):
    """Issue 20: the simulator makes the first close slip (the object stays where it lies); the retry takes the
    planner's next distinct grasp, at least 1 cm or 20 degrees from the failed one."""
    runner, g, _ = trial_graph
    set_sim_param(runner, "slip_closes", 1)
    try:
        r = runner.trial("t_slip", "stapler", 6)
    finally:
        set_sim_param(runner, "slip_closes", 0)
    assert r["attempts"] >= 2, r
    a1, a2 = r["attempt_log"][0], r["attempt_log"][1]
    assert a1["outcome"] in ("no_force", "dropped"), r["attempt_log"]
    moved = math.hypot(a1["position"][0] - a2["position"][0], a1["position"][1] - a2["position"][1])
    turned = abs((a1["yaw"] - a2["yaw"] + math.pi / 2) % math.pi - math.pi / 2)
    assert moved >= 0.01 or math.degrees(turned) >= 20.0, (moved, math.degrees(turned), r["attempt_log"])
    assert r["success"] and r["verified"], r


def test_hard_shapes_a_tee_is_grasped_and_a_wide_disc_is_no_grasp(trial_graph):
    """Issue 20's planner on two of urdf/hard: a T (the jaws on one arm, not across the bar) and a disc wider
    than the open jaws, which must end with no_grasp within 5 s of sim time."""
    runner, g, _ = trial_graph
    r = runner.trial("t_tee", os.path.join(ROOT, "urdf", "hard", "tee.urdf"), 2)
    assert r["success"] and r["verified"] and r["attempts"] == 1, r
    r = runner.trial("t_big_disc", os.path.join(ROOT, "urdf", "hard", "big_disc.urdf"), 2)
    assert r["reason"] == "no_grasp" and not r["success"] and r["lifted_m"] < 0.01, r
    assert r["sim_s"] < 5.0 and "no grasp fits" in r["message"], r


def test_a_tall_object_is_measured_by_parallax_and_gripped_below_its_top(trial_graph):
    """Issue 25: a standing post 150 mm tall (24 mm across): its height from the sideways camera move within
    5 mm of the simulator's ray-cast top, the grasp below the top with the palm clear, lifted first time."""
    runner, g, _ = trial_graph
    r = runner.trial("t_tall_post", os.path.join(ROOT, "urdf", "hard", "tall_post.urdf"), 3)
    assert r["true_height"] is not None and abs(r["true_height"] - 0.15) < 0.002, r
    assert r["object_height"] is not None and abs(r["object_height"] - r["true_height"]) < 0.005, r
    assert 0.0 < r["object_height_sigma"] < 0.01, r
    assert r["success"] and r["verified"] and r["attempts"] == 1, r
    # the TCP went well above the flat-object grasp height (11 mm above the board), still below the top
    from pincer_scene import SCENE
    board_z = SCENE["board_plane_z"]
    z = r["attempt_log"][0]["position"][2] - board_z
    assert 0.05 < z < 0.15, z


def test_a_stage_frame_is_never_of_the_scene_before_the_reset():
    # the first event of a trial comes before any debug frame of the new scene: it waits for the first one
    from trial_runner import StageFrames
    f = StageFrames(margin_s=0.2)
    f.on_clock(10_000_000_000)
    assert f.on_frame(9_900_000_000, "old") == [] and f.on_event("01_check_reach") == [("01_check_reach", "old")]
    f.on_clock(12_000_000_000)
    f.on_reset()
    assert f.on_event("01_a0_check_reach") == [] and f.on_event("02_a1_approach") == []
    assert f.on_frame(12_100_000_000, "still the scene before") == []   # within the margin
    assert f.on_frame(12_300_000_000, "new") == [("01_a0_check_reach", "new"), ("02_a1_approach", "new")]
    assert f.on_event("03_a1_observe") == [("03_a1_observe", "new")]
    f.on_clock(50_000_000)   # a new simulator's clock from 0
    f.on_reset()
    assert f.on_frame(260_000_000, "after the restart") == [] and f.on_event("01") == [("01", "after the restart")]


def test_the_trial_command_refuses_an_unknown_object_before_the_graph_starts(tmp_path):
    """Every object of --object is checked as the simulator would load it, so a typo or a broken URDF fails with the
    reason before any node starts, instead of the simulator dying at start-up."""
    (tmp_path / "cut.urdf").write_text("<robot name='x'><link name='a'>")
    (tmp_path / "nomesh.urdf").write_text("<robot name='x'><link name='a'><visual><geometry><mesh filename='gone.obj'/>"
                                          "</geometry></visual></link></robot>")
    (tmp_path / "sdf.urdf").write_text("<sdf version='1.6'><model name='m'/></sdf>")
    for bad, why in [("stapler,no_such_thing", "unknown object 'no_such_thing'"), ("urdf/hard/none.urdf", "URDF not found"),
                     ("tool_hammer_*", "unknown object 'tool_hammer_small'"), ("@nope", "unknown group @nope"),
                     (str(tmp_path / "cut.urdf"), "is not readable XML"), (str(tmp_path / "nomesh.urdf"), "mesh file gone.obj not found"),
                     (str(tmp_path / "sdf.urdf"), "not <robot>")]:
        p = subprocess.run([sys.executable, os.path.join(ROOT, "launch_scripts", "trial_runner.py"), "--graph", "--objects", bad,
                            "--out", os.path.join("/tmp", "pincer_bad_object")], capture_output=True, text=True, timeout=60)
        assert p.returncode != 0 and why in p.stderr, (bad, p.returncode, p.stderr[-500:])
        assert "Traceback" not in p.stderr, p.stderr
    from trial_runner import expand
    assert [o for o, _, _ in expand("@tools,@hard,stapler:2", 1, 1)][-1] == "stapler", "the groups' objects all load"


def test_clear_counts_tell_an_object_off_before_the_first_pick_from_one_knocked_off():
    """The clear report's counts from a scene's picks and final ground truth: an object off the board at the end
    that no pick took off slid off while the scene settled (not graspable, not knocked off); one that left with a
    failed pick was knocked off; a grasp not put down is a not_placed failure; a pick lifted two objects only when
    both had been in the jaws' region."""
    import clear_board
    row = dict(names=["a", "b", "c", "sq"], ungraspable=["sq"], left_on_board=["sq"], picks=[
        dict(success=True, placed=True, left_board=["a"], in_jaws=["a"], reason="grasped", wall_s=20.0),
        dict(success=False, placed=False, left_board=["b"], in_jaws=[], reason="attempts_exhausted", wall_s=60.0),
        dict(success=True, placed=False, left_board=[], reason="grasped", wall_s=30.0),
        dict(success=False, placed=False, left_board=[], reason="no_grasp", wall_s=2.0)])
    assert clear_board.accounting(row) == dict(cleared=1, off_at_start=["c"], two_at_once=0, knocked_off=1, graspable=2)
    # two off the board in one pick: lifted together only when both had been in the jaws' region
    two = dict(row, picks=[dict(row["picks"][0], left_board=["a", "b"], in_jaws=["a"])], left_on_board=["sq", "c"])
    assert clear_board.accounting(two)["two_at_once"] == 0 and clear_board.accounting(two)["knocked_off"] == 1
    two["picks"][0]["in_jaws"] = ["a", "b"]
    assert clear_board.accounting(two)["two_at_once"] == 1
    row.update(objects=row["names"], scene_id="s", disturbed=0, ungraspable_left_no_grasp=1)
    s = clear_board.summary(clear_board.recount([row]))
    assert (s["graspable"], s["cleared"], s["knocked_off"], s["off_at_start"]) == (2, 1, 1, 1), s
    assert s["failures"] == {"attempts_exhausted": 1, "not_placed": 1, "no_grasp": 1}, s["failures"]


def test_clear_the_board_picks_the_graspable_objects_one_by_one_and_leaves_the_rest_as_no_grasp(trial_graph):
    """Issue 23's pick-and-place loop on a three-object scene whose largest object is wider than the jaws every
    way: grasp_exec picks the easiest first, so each Trial goal with place lifts the box or the cylinder off the
    board and lets go of it in the drop zone, and the last ends with no_grasp on the square; the simulator's
    ground truth has the two off the board, none moved by the other's pick."""
    import clear_board
    runner, g, out = trial_graph
    board = clear_board.Board(runner.node)
    square = os.path.join(ROOT, "urdf", "hard", "big_square.urdf")
    row = clear_board.clear_scene(runner, board, "t_clear", [square, "box", "cylinder"], 7, max_picks=4, timeout=400,
                                  poses=[(0.48, -0.20, 0.3), (0.50, -0.38, 0.4), (0.66, -0.22, 0.0)])
    assert not row.get("error"), row
    assert row["cleared"] == 2 and len(row["picks"]) == 3, json.dumps(row, indent=1)
    assert all(p["success"] and p["placed"] and len(p["left_board"]) == 1 for p in row["picks"][:2]), row["picks"]
    # the grasp region (simulator ground truth): the picked object, and nothing else, was between the jaws
    assert all(p["in_jaws"] == p["left_board"] for p in row["picks"][:2]), [(p["in_jaws"], p["left_board"]) for p in row["picks"]]
    assert row["picks"][2]["reason"] == "no_grasp" and row["left_on_board"] == ["big_square"], row["picks"][2]
    assert row["ungraspable_left_no_grasp"] == 1 and row["knocked_off"] == 0, row
    assert row["two_at_once"] == 0 and row["disturbed"] == 0, row
    # the place stage ran: the feedback of each pick named it after recheck; the no_grasp pick never moved
    for p in row["picks"][:2]:
        assert "place" in p["stages"] and p["stages"].index("place") > p["stages"].index("recheck"), p["stages"]
    assert row["picks"][2]["stages"] == ["check_reach", "done"], row["picks"][2]["stages"]
    # what judges a pick: objects that leave the board, neighbours that move
    before = [("a", (0.5, -0.3, 0.75), True), ("b", (0.6, -0.3, 0.75), True)]
    assert clear_board.judge_pick(before, [("a", (0.58, -0.65, 0.73), False), ("b", (0.6, -0.28, 0.75), True)]) == (["a"], ["b"])

