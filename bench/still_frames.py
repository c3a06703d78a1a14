#!/usr/bin/env python3
"""How many camera frames show an arm that has not moved since the frame before: the share of renders a
render reuse for still frames could save (issue 24). Per frame of /cameras/right_hand_camera/image_raw, the
last /robot/joint_states at or before its stamp is compared with the one at the frame before; a frame is
still when no joint moved by more than --tolerance (rad or m). Run it beside trials in the same ROS_DOMAIN_ID:

  export ROS_DOMAIN_ID=57; . launch_scripts/env.sh
  python bench/still_frames.py --seconds 150 & launch_scripts/trial --object stapler,screwdriver,cylinder --trials 2

Prints one JSON line: frames, joint_states, still, moved. Frames between trials (set-up, resets) count too.
"""
import argparse
import bisect
import json
import sys
import time


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=150.0, help="wall seconds to listen (default 150)")
    ap.add_argument("--tolerance", type=float, default=1e-5, help="largest joint change of a still frame (default 1e-5)")
    a = ap.parse_args()
    if not a.seconds > 0 or not a.tolerance >= 0:
        ap.error("--seconds must be > 0 and --tolerance >= 0")

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import Image, JointState

    rclpy.init()
    n = rclpy.create_node("still_frames_probe")
    states, frames = [], []

    def stamp(h):
        return h.stamp.sec + h.stamp.nanosec * 1e-9

    n.create_subscription(JointState, "/robot/joint_states", lambda m: states.append((stamp(m.header), list(m.position))),
                          QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE))
    n.create_subscription(Image, "/cameras/right_hand_camera/image_raw", lambda m: frames.append(stamp(m.header)),
                          qos_profile_sensor_data)
    end = time.time() + a.seconds
    while time.time() < end:
        rclpy.spin_once(n, timeout_sec=0.1)
    n.destroy_node()
    rclpy.shutdown()

    states.sort(key=lambda s: s[0])
    ts = [t for t, _ in states]
    still = moved = 0
    prev = None
    for f in sorted(frames):
        i = bisect.bisect_right(ts, f) - 1
        if i < 0:
            continue
        q = states[i][1]
        if prev is not None:
            same = len(q) == len(prev) and max((abs(x - y) for x, y in zip(q, prev)), default=0.0) <= a.tolerance
            still, moved = still + same, moved + (not same)
        prev = q
    print(json.dumps({"frames": len(frames), "joint_states": len(states), "still": still, "moved": moved}))
    return 0 if frames else 1


if __name__ == "__main__":
    sys.exit(main())
