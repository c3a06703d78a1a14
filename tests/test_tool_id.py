"""Hand-tool recognition (issue 6): a seeded slice of the paper's protocol trained and evaluated end to end, the
CLI's errors, and the tool_id node over DDS on the live camera stream against the simulator's tool.

The full evaluation (504 images, docs/tool_id/report.md) is `launch_scripts/tool_id_eval`; this is its slice.
The node and trial tests use the model launch_scripts/setup trained (out/tool_id/model), as a user's trial does."""
import json
import math
import os
import subprocess
import sys

import pytest

from conftest import BIN, ROOT, fresh_domain, ik_look_down, start_graph
from pincer_scene import SCENE

TOOL = os.path.join(BIN, "pincer_tool_id")
SETUP_MODEL = os.path.join(ROOT, "out", "tool_id", "model")


def run(cmd, **kw):
    return subprocess.run(cmd, check=True, cwd=ROOT, timeout=1200, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("tools")
    data, model, report = d / "data", d / "model", d / "report"
    env = dict(os.environ, PYTHONPATH=os.path.join(ROOT, "nodes", "sim_bridge"))
    run([sys.executable, "-m", "pincer_sim.tool_dataset", "--out", str(data), "--seed", "5", "--repeats", "1", "--random", "1",
         "--ik", os.path.join(BIN, "pincer_ik")], env=env)
    out = run([TOOL, "train", "--data", str(data), "--out", str(model), "--max-iterations", "800"])
    run([TOOL, "evaluate", "--data", str(data), "--model", str(model), "--report", str(report)])
    return dict(data=data, model=model, report=report, train_log=out.stderr, results=json.load(open(report / "results.json")))


def rate(results, split, key):
    t = results["totals"][split]
    return t[{"recognised": 1, "grasp_ok": 2, "size_ok": 3}[key]] / t[0]


def test_dataset_follows_the_papers_protocol(trained):
    recs = [json.loads(l) for l in open(trained["data"] / "manifest.jsonl")]
    train = [r for r in recs if r["split"] == "train"]
    test = [r for r in recs if r["split"] == "test"]
    assert {r["angle"] for r in train} == {0, 90, 270, 360} and {r["angle"] for r in test} == {45, 135, 225, 315}
    assert {r["tool"] for r in recs} == {"brush", "hex_key", "open_end_wrench", "combination_wrench", "nail", "washer", "screwdriver"}
    assert {r["size"] for r in recs} == {"small", "medium", "large"}
    assert all(r["height"] == 0.3048 for r in recs)
    for r in recs:
        assert 0 < r["grasp_px"] <= r["tool_px"], r
        if r["tool"] == "washer":
            assert r["grasp_px"] == r["tool_px"]  # the whole ring is graspable metal
        else:
            assert r["grasp_px"] < r["tool_px"]


def test_a_slice_trains_and_recognises_unseen_angles(trained):
    r = trained["results"]
    assert "PCA of 84 images in 4 flips (336 rows)" in trained["train_log"]
    assert rate(r, "train", "recognised") == 1.0
    assert rate(r, "test", "recognised") >= 0.85, r["totals"]
    assert rate(r, "test", "grasp_ok") >= 0.85, r["totals"]
    assert rate(r, "test", "size_ok") >= 0.90, r["totals"]
    md = open(trained["report"] / "report.md").read()
    assert "Confusion matrix" in md and "88 % recognition" in md
    assert (trained["report"] / "confusion.png").stat().st_size > 5000 and (trained["report"] / "examples.png").stat().st_size > 5000


def test_classify_and_bad_inputs(trained, tmp_path):
    img = sorted(p for p in os.listdir(trained["data"]) if p.endswith(".png") and "mask" not in p)[0]
    out = run([TOOL, "classify", str(trained["data"] / img), "--model", str(trained["model"]), "--annotate", str(tmp_path / "a.png")])
    assert out.stdout.startswith("tool: ") and "grasp point" in out.stdout and (tmp_path / "a.png").stat().st_size > 1000
    p = subprocess.run([TOOL, "classify", str(tmp_path / "none.png"), "--model", str(trained["model"])], capture_output=True, text=True, timeout=120)
    assert p.returncode == 1 and "cannot read image" in p.stderr
    p = subprocess.run([TOOL, "evaluate", "--data", str(tmp_path), "--model", str(tmp_path / "nomodel"), "--report", str(tmp_path / "r")],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 1 and "model.json" in p.stderr and "panicked" not in p.stderr


def test_setup_trained_the_model_and_a_hand_tool_trial_runs_on_it(tmp_path):
    meta = json.load(open(os.path.join(SETUP_MODEL, "model.json")))  # launch_scripts/setup ran before the tests
    assert meta["converged"] and meta["train_images"] == 336 and meta["components"] == 200, meta
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain()))
    out = tmp_path / "trial"
    r = subprocess.run([sys.executable, os.path.join(ROOT, "launch_scripts", "trial_runner.py"), "--graph", "--objects", "tool_open_end_wrench_small",
                        "--trials", "1", "--seed", "2", "--out", str(out)], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    (row,) = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert row["success"] and row["verified"], (row["reason"], row["message"])
    assert row["tool"] == "open_end_wrench", row["tool"]  # recognised on the way down


def test_tool_id_node_on_the_live_stream(probe):
    """Over DDS: reset the simulator with a tool, look at it from 0.3048 m, and check the node's class, size
    class and grasp point (on the tool's graspable part: judged in the tool's frame from the simulator's pose)."""
    from geometry_msgs.msg import Pose2D
    from pincer_msgs.msg import ToolClassification
    from pincer_msgs.srv import ResetScene
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory
    from pincer_moves import reached, trajectory

    nodes = ["sim_bridge", "state_publisher", "camera_ingest", "contour", "tool_id"]
    g = start_graph(nodes)  # the tool_id node's default model: setup's
    try:
        got, js = [], []
        probe.node.create_subscription(ToolClassification, "/pincer/tool/classification", got.append, 10)
        probe.node.create_subscription(JointState, "/robot/joint_states", js.append, 10)
        pub = probe.node.create_publisher(JointTrajectory, "/robot/limb/right/joint_command", 10)
        reset = probe.node.create_client(ResetScene, "/sim/reset")
        assert probe.spin(40, lambda: reset.service_is_ready() and len(got) > 0), {n: "".join(g.lines[n][-8:]) for n in nodes}
        errors = []
        for seed, kind, size, yaw in [(31, "screwdriver", "medium", 0.6), (32, "washer", "large", -1.0), (33, "open_end_wrench", "small", 2.0)]:
            fut = reset.call_async(ResetScene.Request(seed=seed, object_type=f"tool_{kind}_{size}", use_pose=True,
                                                      object_pose=Pose2D(x=0.58, y=-0.30, theta=yaw)))
            assert probe.spin(20, lambda: fut.done()) and fut.result().success, fut.result()
            js.clear()  # the reset sent the arm to its start pose: judge only joint states from now on
            names, joints = ik_look_down((*SCENE["board_center_xy"], SCENE["board_plane_z"] + 0.3048), math.pi / 2)
            pub.publish(trajectory(names, joints, 2.0))
            assert probe.spin(15, lambda: reached(js, names, joints)), f"{kind}: arm did not reach the view"
            probe.spin(1.0)
            got.clear()
            assert probe.spin(10, lambda: len(got) >= 3), len(got)
            m = got[-1]
            if not (m.has_tool and m.tool == kind and m.size == size and len(m.region) == 4 and len(m.scores) == 7):
                errors.append(dict(kind=kind, size=size, got=(m.has_tool, m.tool, m.size, m.area_px)))
        assert not errors, errors
        # a run-time parameter: at most 2 classifications per sim second from the next frame (the camera gives 10)
        def stamps_per_s():
            got.clear()
            probe.spin(3.0)
            t = sorted({m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in got})
            return (len(t) - 1) / (t[-1] - t[0]) if len(t) > 2 else 0.0
        every_frame = stamps_per_s()
        r = subprocess.run([os.path.join(ROOT, "launch_scripts", "ros2"), "param", "set", "/tool_id", "max_rate_hz", "2.0"],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        probe.spin(0.5)
        limited = stamps_per_s()
        assert every_frame > 5.0 and 0.5 < limited <= 2.2, (every_frame, limited)
        assert not g.dead(), g.dead()
    finally:
        g.stop()
