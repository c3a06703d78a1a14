"""The approach node in the running graph over DDS, judged by the simulator's ground truth (a small seeded
slice of launch_scripts/approach_eval.py, which runs the 100-start evaluations)."""
import os
import sys
import types

import pytest

from conftest import ROOT, start_graph

sys.path.insert(0, os.path.join(ROOT, "launch_scripts"))
GRAPH = ["sim_bridge", "state_publisher", "camera_ingest", "contour", "aruco_pose", "projection", "motion", "approach"]


@pytest.fixture
def graph(probe):
    g = start_graph(GRAPH, overrides=[("projection", "debug_image:=false")])
    yield g
    g.stop()
    bad = {n: rc for n, rc in g.dead().items() if rc not in (0, -2, 130)}
    assert not bad, (bad, {n: "".join(g.lines[n][-12:]) for n in bad})


def evaluate(probe, **kw):
    import approach_eval
    a = types.SimpleNamespace(policy="lspi", starts=3, seed=7, max_steps=60, timeout=90.0)
    a.__dict__.update(kw)
    return approach_eval.run(a, probe, log=lambda *_: None)


def test_lspi_aligns_the_camera_over_the_object(probe, graph):
    rep = evaluate(probe, policy="lspi", starts=3, seed=7)
    assert [r["outcome"] for r in rep["rows"]] == ["aligned"] * 3, ([(r["outcome"], r.get("message")) for r in rep["rows"]],
                                                                 {n: "".join(graph.lines[n][-10:]) for n in ("approach", "motion", "sim_bridge")})
    for r in rep["rows"]:
        assert r["steps"] <= 60 and r["final_error_px"] <= 10.0 * 0.45 / 0.35 + 1, r
        # ground truth: the optical axis passes within 15 mm of the object's centre (the goal, 10 model px, is up
        # to 13 px for a tall object: 8 mm at 0.27 m, plus its parallax; over 100 starts: median 6.0, max 12.6 mm)
        assert r["axis_to_object_mm"] < 15.0, r


def test_marker_hand_off_hovers_20cm_above_the_marker(probe, graph):
    rep = evaluate(probe, policy="marker", starts=2, seed=3)
    assert [r["outcome"] for r in rep["rows"]] == ["hover"] * 2, rep["rows"]
    assert all(r["hover_error_mm"] < 5.0 for r in rep["rows"]), ([r["hover_error_mm"] for r in rep["rows"]], rep["rows"])


def test_step_budget_and_lost_object_end_with_their_outcome(probe, graph):
    rep = evaluate(probe, policy="lspi", starts=1, seed=11, max_steps=1)
    assert rep["rows"][0]["outcome"] == "budget" and rep["rows"][0]["steps"] == 1, rep["rows"]
    # the camera over an empty corner of the board: no object in view -> "lost", quickly
    from rclpy.action import ActionClient
    from pincer_msgs.action import Approach
    from pincer_actions import call_action
    from trajectory_msgs.msg import JointTrajectory
    import approach_eval
    from pincer_moves import trajectory
    client = ActionClient(probe.node, Approach, "/pincer/approach")
    traj = probe.node.create_publisher(JointTrajectory, "/robot/limb/right/joint_command", 10)
    # beside the board: at the approach height (0.35 m) the view spans base y -0.01 .. 0.51, the board ends at -0.10
    sol = approach_eval.ik([(0.58, 0.25, approach_eval.BOARD_Z + 0.35)])[0]
    assert sol["ok"], sol
    probe.spin(1.0)
    traj.publish(trajectory(sol["joint_names"], sol["joints"], 2.0))
    probe.spin(4.0)
    feedback = []
    _, r = call_action(probe, client, Approach.Goal(policy="lspi", max_steps=60, use_marker=False), timeout=30, feedback=feedback.append)
    assert r.outcome == Approach.Result.OUTCOME_LOST, (r.outcome, r.message)
    assert not feedback, "no step is taken without an object"
    # an unknown policy is refused with the reason in the result
    _, r = call_action(probe, client, Approach.Goal(policy="nope"), timeout=30)
    assert r.outcome == Approach.Result.OUTCOME_REFUSED and "nope" in r.message, r
    client.destroy()
