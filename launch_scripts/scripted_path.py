#!/usr/bin/env python3
"""Moves the hand camera through scripted viewpoints over the board and records what perception sees there.

Each viewpoint is a camera position looking straight down (x, y in base, height above the board, yaw of the
image's x axis); the Rust IK (`pincer_ik`) turns it into joints, sent over DDS as a JointTrajectory. At each
viewpoint, after the arm arrives and settles: the annotated debug image (JPEG), the object observation and
the grasp target are saved, with the error of the grasp position against the ground truth.
Needs the graph up (same ROS_DOMAIN_ID), e.g. by launch_scripts/trial.

  scripted_path.py [--help] [--out DIR] [--viewpoints FILE.yaml] [--timeout S]

A viewpoints file is a YAML list of {x, y, height, yaw_deg}; the default set is the start view (0.55 m
over the board centre), four views at 0.35 m over the board's quadrants and one 0.25 m over the object.
"""
import argparse
import math
import os
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pincer_scene import SCENE  # noqa: E402
BOARD_CENTER, BOARD_Z = tuple(SCENE["board_center_xy"]), SCENE["board_plane_z"]  # config/scene.yaml
DEFAULT_VIEWS = [dict(x=0.58, y=-0.30, height=0.55, yaw_deg=90)] + [
    dict(x=0.58 + dx, y=-0.30 + dy, height=0.35, yaw_deg=90) for dx, dy in ((0.1, 0.08), (0.1, -0.08), (-0.1, -0.08), (-0.1, 0.08))
] + [dict(object=True, height=0.25, yaw_deg=90)]


def ik(views):
    from pincer_moves import look_down
    return look_down([(v["x"], v["y"], BOARD_Z + v["height"]) for v in views], [math.radians(v.get("yaw_deg", 90)) for v in views])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--out", default="out/trial", help="where images and the summary go")
    ap.add_argument("--viewpoints", help="YAML list of {x, y, height, yaw_deg} (default: the built-in set)")
    ap.add_argument("--timeout", type=float, default=90.0, help="give up after S wall seconds")
    a = ap.parse_args(argv)
    views = DEFAULT_VIEWS
    if a.viewpoints:
        import yaml
        with open(a.viewpoints) as f:
            views = yaml.safe_load(f)
        if not isinstance(views, list) or not all(isinstance(v, dict) and {"x", "y", "height"} <= set(v) for v in views):
            ap.error("--viewpoints must be a YAML list of {x, y, height, yaw_deg}")
    os.makedirs(a.out, exist_ok=True)
    import rclpy
    from rclpy.qos import qos_profile_sensor_data, QoSProfile, DurabilityPolicy, ReliabilityPolicy
    from sensor_msgs.msg import CompressedImage, Image, JointState
    from trajectory_msgs.msg import JointTrajectory
    from pincer_moves import reached, trajectory
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from pincer_msgs.msg import GraspTarget, ObjectObservation
    rclpy.init(args=[])  # the command line is this tool's, not ROS arguments
    node = rclpy.create_node("scripted_path")
    frames, js, rtf, gt, dbg, obs, tgt = [], [], [], [], [], [], []
    node.create_subscription(Image, "/pincer/camera/image", lambda m: frames.append((time.monotonic(), m.header.stamp, m.width, m.height, m.encoding)), qos_profile_sensor_data)
    node.create_subscription(JointState, "/robot/joint_states", js.append, 10)
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: rtf.extend(
        float(kv.value) for s in m.status for kv in s.values if kv.key == "real_time_factor"), 10)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(PoseStamped, "/sim/ground_truth/object_pose", gt.append, latched)
    node.create_subscription(CompressedImage, "/pincer/debug/image/compressed", dbg.append, qos_profile_sensor_data)
    node.create_subscription(ObjectObservation, "/pincer/object/observation", obs.append, 10)
    node.create_subscription(GraspTarget, "/pincer/grasp/target", tgt.append, 10)
    pub = node.create_publisher(JointTrajectory, "/robot/limb/right/joint_command", 10)
    t_end = time.monotonic() + a.timeout

    def spin_until(cond, limit):
        t0 = time.monotonic()
        while time.monotonic() - t0 < limit and time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
            if cond():
                return True
        return cond()

    if not spin_until(lambda: js and frames and gt and pub.get_subscription_count() > 0, 30):
        print("scripted_path: graph not seen (no joint states, frames or ground truth within 30 s)", file=sys.stderr)
        return 1
    p = gt[-1].pose.position
    truth = (p.x, p.y, p.z - 0.93)  # world -> base (object's centre of mass)
    for v in views:
        if v.get("object"):
            v.update(x=truth[0], y=truth[1])
    sols = ik(views)
    print(f"[scripted_path] {len(views)} viewpoints; object at base x={truth[0]:.3f} y={truth[1]:.3f}", flush=True)
    lines, saved = [], 0
    frames.clear()
    for i, (v, s) in enumerate(zip(views, sols)):
        where = f"viewpoint {i}: x={v['x']:.3f} y={v['y']:.3f} h={v['height']:.2f} m yaw={v.get('yaw_deg', 90):.0f} deg"
        if not s["ok"]:
            lines.append(f"{where}: unreachable ({s['error']})")
            print(f"[scripted_path] {lines[-1]}", flush=True)
            continue
        pub.publish(trajectory(s["joint_names"], s["joints"], 2.0))
        if not spin_until(lambda: reached(js, s["joint_names"], s["joints"]), 15):
            lines.append(f"{where}: arm did not arrive")
            continue
        spin_until(lambda: False, 0.6)  # settle, let the pipeline see the new view
        dbg.clear(); obs.clear(); tgt.clear()
        spin_until(lambda: dbg and obs and (tgt or obs[-1].status in (ObjectObservation.STATUS_NO_BOARD, ObjectObservation.STATUS_NO_OBJECT)), 3)
        line = f"{where}: "
        if obs:
            line += f"{obs[-1].status_text}"
        if tgt:
            g = tgt[-1].pose.position
            err = math.hypot(g.x - truth[0], g.y - truth[1]) * 1e3
            line += f"; grasp x={g.x:.3f} y={g.y:.3f} z={g.z:.3f} yaw={math.degrees(tgt[-1].yaw):.1f} deg ({tgt[-1].depth_source}), {err:.1f} mm from the object's centre in x-y"
        if dbg:
            ext = "png" if dbg[-1].format.startswith("png") else "jpg"
            path = os.path.join(a.out, f"viewpoint_{i}.{ext}")
            with open(path, "wb") as f:
                f.write(bytes(dbg[-1].data))
            saved += 1
        lines.append(line)
        print(f"[scripted_path] {line}", flush=True)
    if len(frames) < 2:
        print("scripted_path: no camera frames during the path", file=sys.stderr)
        return 1
    s0, s1 = [f[1].sec + f[1].nanosec * 1e-9 for f in (frames[0], frames[-1])]
    _, _, w, h, enc = frames[-1]
    summary = (f"camera: {len(frames)} checked frames {w}x{h} {enc}, {(len(frames) - 1) / (s1 - s0):.2f} Hz sim time "
               f"over {s1 - s0:.1f} s ({frames[-1][0] - frames[0][0]:.1f} s wall)\n")
    if rtf:
        summary += f"real-time factor (sim_bridge): {rtf[-1]:.2f}\n"
    summary += "\n".join(lines) + f"\nannotated debug images saved: {saved} in {a.out}\n"
    print(summary, end="")
    with open(os.path.join(a.out, "summary.txt"), "w") as f:
        f.write(summary)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
