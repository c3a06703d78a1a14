#!/usr/bin/env python3
"""rclpy twin of image_hop: `image_hop.py pub|sub` (640x400 bgr8, 30 Hz, stamp = wall send time)."""
import json
import sys
import time

import rclpy
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image


def main():
    mode = sys.argv[1] if len(sys.argv) > 1 else "--help"
    if mode not in ("pub", "sub"):
        print(__doc__)
        return 0 if mode in ("-h", "--help") else 2
    rclpy.init()
    n = rclpy.create_node(f"image_hop_{mode}_py")
    if mode == "pub":
        p = n.create_publisher(Image, "/bench/image", qos_profile_sensor_data)
        time.sleep(2.0)
        data = bytes([128]) * (640 * 400 * 3)
        t = time.monotonic()
        for _ in range(330):
            t += 1 / 30
            time.sleep(max(0.0, t - time.monotonic()))
            m = Image(height=400, width=640, encoding="bgr8", step=1920)
            m.data = data
            ns = time.time_ns()
            m.header.stamp.sec, m.header.stamp.nanosec = ns // 10**9, ns % 10**9
            p.publish(m)
    else:
        lat = []
        n.create_subscription(Image, "/bench/image", lambda m: lat.append(
            (time.time_ns() - (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)) * 1e-6), qos_profile_sensor_data)
        t0 = time.monotonic()
        while len(lat) < 300 and time.monotonic() - t0 < 60:
            rclpy.spin_once(n, timeout_sec=0.1)
        lat.sort()
        q = lambda f: lat[round((len(lat) - 1) * f)] if lat else float("nan")
        print(json.dumps({"impl": "rclpy", "n": len(lat), "median_ms": round(q(0.5), 3), "p99_ms": round(q(0.99), 3)}))
    n.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
