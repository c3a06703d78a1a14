#!/usr/bin/env python3
"""Moves the arm through scripted viewpoints over the board and reports what the camera sees.

Used by launch_scripts/trial until the grasp trial exists. Needs the graph up (same ROS_DOMAIN_ID).
  scripted_path.py [--help] [--out DIR] [--timeout S]
"""
import argparse
import os
import sys
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="out/trial", help="where frames and the summary go")
    ap.add_argument("--timeout", type=float, default=60.0, help="give up after S wall seconds")
    a = ap.parse_args(argv)
    from pincer_sim.pngio import write_png
    os.makedirs(a.out, exist_ok=True)
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image, JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    rclpy.init()
    node = rclpy.create_node("scripted_path")
    frames, js, rtf, gt = [], [], [], []
    node.create_subscription(Image, "/pincer/camera/image", lambda m: frames.append((time.monotonic(), m)), qos_profile_sensor_data)
    node.create_subscription(JointState, "/robot/joint_states", lambda m: js.append(m), 10)
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: rtf.extend(
        float(kv.value) for s in m.status for kv in s.values if kv.key == "real_time_factor"), 10)
    node.create_subscription(PoseStamped, "/sim/ground_truth/object_pose", lambda m: gt.append(m), 1)
    pub = node.create_publisher(JointTrajectory, "/robot/limb/right/joint_command", 10)
    t_end = time.monotonic() + a.timeout

    def spin_until(cond, limit):
        t0 = time.monotonic()
        while time.monotonic() - t0 < limit and time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
            if cond():
                return True
        return cond()

    if not spin_until(lambda: js and frames and pub.get_subscription_count() > 0, 30):
        print("scripted_path: graph not seen (no joint states or checked frames within 30 s)", file=sys.stderr)
        return 1
    names = ["right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2"]
    start = dict(zip(js[-1].name, js[-1].position))
    q0 = [start[n] for n in names]
    offsets = [(0.12, 0, 0, 0, 0, 0, 0), (0.12, 0.08, 0, -0.1, 0, 0.05, 0), (-0.12, 0.08, 0, -0.1, 0, 0.05, 0.6), (0, 0, 0, 0, 0, 0, 0)]
    tr = JointTrajectory(joint_names=names)
    for i, off in enumerate(offsets):
        p = JointTrajectoryPoint(positions=[q + d for q, d in zip(q0, off)])
        p.time_from_start.sec = 2 * (i + 1)
        tr.points.append(p)
    frames.clear()
    pub.publish(tr)
    print(f"[scripted_path] moving through {len(offsets)} viewpoints over {2 * len(offsets)} s of sim time", flush=True)
    first_stamp = None
    saved = 0

    def progress():
        nonlocal first_stamp, saved
        if frames and first_stamp is None:
            first_stamp = frames[0][1].header.stamp.sec + frames[0][1].header.stamp.nanosec * 1e-9
        if frames:
            m = frames[-1][1]
            t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
            if t - first_stamp >= 2.0 * saved + 1.9 and saved < len(offsets):
                write_png(os.path.join(a.out, f"viewpoint_{saved}.png"), m.data, m.width, m.height)
                saved += 1
            return t - first_stamp >= 2 * len(offsets) + 0.5
        return False

    spin_until(progress, a.timeout)
    if len(frames) < 2:
        print("scripted_path: no camera frames during the path", file=sys.stderr)
        return 1
    s0, s1 = [f[1].header.stamp.sec + f[1].header.stamp.nanosec * 1e-9 for f in (frames[0], frames[-1])]
    wall = frames[-1][0] - frames[0][0]
    m = frames[-1][1]
    end = dict(zip(js[-1].name, js[-1].position))
    err = max(abs(end[n] - q) for n, q in zip(names, q0))
    summary = (f"camera: {len(frames)} checked frames {m.width}x{m.height} {m.encoding}, "
               f"{(len(frames) - 1) / (s1 - s0):.2f} Hz sim time over {s1 - s0:.1f} s ({wall:.1f} s wall)\n"
               f"real-time factor (sim_bridge): {rtf[-1]:.2f}\n" if rtf else "")
    summary = summary or f"camera: {len(frames)} frames\n"
    summary += f"arm back at start within {err:.4f} rad; frames saved: {saved} in {a.out}\n"
    if gt:
        p = gt[-1].pose.position
        summary += f"object ground truth (world): x={p.x:.3f} y={p.y:.3f} z={p.z:.3f}\n"
    print(summary, end="")
    with open(os.path.join(a.out, "summary.txt"), "w") as f:
        f.write(summary)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
