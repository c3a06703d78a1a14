#!/usr/bin/env python3
"""Approach evaluation in the simulator over DDS: seeded starts, each a scene reset (random object and pose)
and a random start view at the approach height with the object somewhere in the image, then one goal to the
approach node; its result is checked against the ground truth and written to a report.

  approach_eval.py [--help] --policy lspi|q|marker [--starts N] [--seed S] [--out DIR] [--graph]
                   [--set NODE:NAME:=VALUE ...]

--policy marker runs LSPI with a marker on the object and marker hand-off (hover 20 cm above it).
With --graph the script brings the graph up itself (in a fresh ROS_DOMAIN_ID); otherwise it needs one.
Writes DIR/approach_<policy>.json and .md (default DIR out/approach).
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pincer_scene import SCENE  # noqa: E402
BOARD_Z = SCENE["board_plane_z"]  # config/scene.yaml
APPROACH_H = 0.35
FX, W, H = 428.9, 640, 400


def ik(targets):
    from pincer_moves import look_down
    return look_down(targets)


def quantiles(v):
    if not v:
        return {"n": 0}
    s = sorted(v)
    q = lambda p: s[min(len(s) - 1, int(round(p * (len(s) - 1))))]
    return {"n": len(s), "median": q(0.5), "p95": q(0.95), "max": s[-1]}


def run(a, probe, log=print):
    from rclpy.action import ActionClient
    from pincer_msgs.action import Approach
    from pincer_msgs.msg import ApproachStep
    from pincer_actions import ActionFailed, call_action
    from pincer_msgs.srv import ResetScene
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory
    from pincer_moves import reached, trajectory
    sys.path.insert(0, os.path.join(ROOT, "nodes", "sim_bridge"))
    from pincer_sim.perception_dataset import truth_from_com_pose
    steps_seen, js = [], []
    probe.node.create_subscription(ApproachStep, "/pincer/approach/step", steps_seen.append, 100)
    probe.node.create_subscription(JointState, "/robot/joint_states", js.append, 10)
    approach = ActionClient(probe.node, Approach, "/pincer/approach")
    traj_pub = probe.node.create_publisher(JointTrajectory, "/robot/limb/right/joint_command", 10)
    reset = probe.node.create_client(ResetScene, "/sim/reset")
    if not probe.spin(40, lambda: reset.service_is_ready() and approach.server_is_ready() and js):
        raise SystemExit("approach_eval: graph not ready (sim_bridge reset service, approach node, joint states)")
    marker = a.policy == "marker"
    policy = "lspi" if marker else a.policy
    rng = np.random.default_rng(a.seed)
    objects = ["box", "cylinder", "screwdriver", "stapler"]
    rows = []
    t_start = time.monotonic()
    for i in range(a.starts):
        seed = a.seed * 1000 + i
        obj = objects[i % len(objects)]
        req = ResetScene.Request(seed=seed, object_type=obj, with_marker=marker, marker_id=int(rng.integers(0, 10)))
        fut = reset.call_async(req)
        if not probe.spin(20, lambda: fut.done()) or not fut.result().success:
            rows.append(dict(start=i, object=obj, outcome="reset_failed"))
            continue
        p = fut.result().pose
        com = np.array([p.position.x, p.position.y, p.position.z - 0.93])
        truth = truth_from_com_pose(obj, com, [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w], marker)
        centre, fp = truth["top_centre"], truth["footprint"]
        marker_truth = truth["marker"] if marker else None
        # a start view at the approach height with the object's centre somewhere in the image (80 % of it)
        z = APPROACH_H
        half_u, half_v = 0.8 * (W / 2) * (z - fp["top"]) / FX, 0.8 * (H / 2) * (z - fp["top"]) / FX
        for _ in range(20):
            # image u runs along base +y, v along base +x at the start yaw: offset the camera, not the object
            off = (rng.uniform(-half_v, half_v), rng.uniform(-half_u, half_u))
            sol = ik([(centre[0] - off[0], centre[1] - off[1], BOARD_Z + z)])[0]
            if sol["ok"]:
                break
        if not sol["ok"]:
            rows.append(dict(start=i, object=obj, outcome="start_unreachable"))
            continue
        traj_pub.publish(trajectory(sol["joint_names"], sol["joints"], 2.0))
        probe.spin(10, lambda: reached(js, sol["joint_names"], sol["joints"]))
        steps_seen.clear()
        try:
            _, res = call_action(probe, approach, Approach.Goal(policy=policy, max_steps=a.max_steps, use_marker=marker), timeout=a.timeout)
        except ActionFailed as e:
            rows.append(dict(start=i, object=obj, outcome="no_result", message=str(e)))
            continue
        c = res.camera_pose.position
        row = dict(start=i, seed=seed, object=obj, outcome=res.outcome, steps=res.steps, final_error_px=res.final_error_px,
                   start_offset_m=[float(off[0]), float(off[1])], message=res.message)
        if res.outcome == "hover" and marker_truth is not None:
            want = marker_truth + np.array([0, 0, 0.20])
            row["hover_error_mm"] = float(np.linalg.norm(np.array([c.x, c.y, c.z]) - want) * 1e3)
        # ground truth alignment: the object's centre under the optical axis (x-y distance)
        row["axis_to_object_mm"] = float(math.hypot(c.x - centre[0], c.y - centre[1]) * 1e3)
        rows.append(row)
        if (i + 1) % 5 == 0 or i + 1 == a.starts:
            ok = sum(1 for x in rows if x["outcome"] in ("aligned", "hover"))
            log(f"[approach_eval] {i + 1}/{a.starts} starts, {ok} succeeded, {time.monotonic() - t_start:.0f} s")
    ok_rows = [x for x in rows if x["outcome"] in ("aligned", "hover")]
    outcomes = {}
    for x in rows:
        outcomes[x["outcome"]] = outcomes.get(x["outcome"], 0) + 1
    within = [x for x in ok_rows if x["steps"] <= a.max_steps]
    report = dict(policy=a.policy, starts=a.starts, seed=a.seed, success_rate=len(within) / max(1, len(rows)), outcomes=outcomes,
                  steps=quantiles([x["steps"] for x in ok_rows]), hover_error_mm=quantiles([x["hover_error_mm"] for x in ok_rows if "hover_error_mm" in x]),
                  axis_to_object_mm=quantiles([x["axis_to_object_mm"] for x in ok_rows]), wall_s=time.monotonic() - t_start, rows=rows)
    return report


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--policy", required=True, choices=["lspi", "q", "marker"])
    ap.add_argument("--starts", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--max-steps", type=int, default=60)
    ap.add_argument("--timeout", type=float, default=90.0, help="wall seconds to wait for one approach's result")
    ap.add_argument("--out", default="out/approach")
    ap.add_argument("--graph", action="store_true", help="bring the graph up in a fresh ROS_DOMAIN_ID")
    ap.add_argument("--set", action="append", default=[], metavar="NODE:NAME:=VALUE",
                    help="a node parameter for the graph --graph brings up, e.g. approach:hover_corrections:=0 (repeatable)")
    a = ap.parse_args(argv)
    if a.starts < 1:
        ap.error("--starts must be >= 1")
    from pincer_launch import parse_overrides, run_probed
    overrides = [("projection", "debug_image:=false")] + parse_overrides(a.set, "--set", ap.error)
    if a.set and not a.graph:
        ap.error("--set needs --graph (the graph this script brings up)")
    nodes = ["sim_bridge", "state_publisher", "camera_ingest", "contour", "aruco_pose", "projection", "motion", "approach"]
    if any(n not in nodes for n, _ in overrides):
        ap.error(f"--set names a node that is not in the graph ({', '.join(nodes)})")
    rep = run_probed(lambda probe: run(a, probe), "approach_eval", nodes if a.graph else None, overrides)
    os.makedirs(a.out, exist_ok=True)
    base = os.path.join(a.out, f"approach_{a.policy}")
    with open(base + ".json", "w") as f:
        json.dump(rep, f, indent=1)
    s, h = rep["steps"], rep["hover_error_mm"]
    md = (f"# Approach in the simulator: {a.policy}\n\n{a.starts} seeded starts (seed {a.seed}), budget {a.max_steps} steps, "
          f"{rep['wall_s']:.0f} s wall.\n\n| success | outcomes | steps median | steps p95 | hover error median (mm) | p95 | max |\n"
          f"|---|---|---|---|---|---|---|\n"
          f"| {rep['success_rate'] * 100:.1f} % | {rep['outcomes']} | {s.get('median', '-')} | {s.get('p95', '-')} | "
          f"{h['median']:.2f} | {h['p95']:.2f} | {h['max']:.2f} |\n" if h.get("n") else
          f"# Approach in the simulator: {a.policy}\n\n{a.starts} seeded starts (seed {a.seed}), budget {a.max_steps} steps, "
          f"{rep['wall_s']:.0f} s wall.\n\n| success | outcomes | steps median | steps p95 |\n|---|---|---|---|\n"
          f"| {rep['success_rate'] * 100:.1f} % | {rep['outcomes']} | {s.get('median', '-')} | {s.get('p95', '-')} |\n")
    with open(base + ".md", "w") as f:
        f.write(md)
    print(md)
    print(f"report: {base}.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
