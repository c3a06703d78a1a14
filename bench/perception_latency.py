#!/usr/bin/env python3
"""End-to-end perception latency in the running graph: from the moment a camera frame reaches an observer
(the raw image from sim_bridge) to the moment the grasp target with the same header stamp reaches it
(camera_ingest -> contour + aruco_pose -> projection, three DDS hops and the algorithms). Both arrival
times are taken by the same rclpy probe, so its own receive delay largely cancels.

  python bench/perception_latency.py [--seconds 30] [--marker]     (after . launch_scripts/env.sh)
Target (issue 3): under 10 ms median.
"""
import argparse
import os
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(ROOT, "tests"))
sys.path.insert(0, os.path.join(ROOT, "launch_scripts"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="measurement window after warm-up")
    ap.add_argument("--marker", action="store_true", help="put a marker on the object (aruco depth)")
    ap.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID (default: as set, else a free one)")
    ap.add_argument("--set", action="append", default=[], metavar="NODE:NAME:=VALUE", help="parameter override, as launch --set")
    a = ap.parse_args()
    if a.domain is not None:
        os.environ["ROS_DOMAIN_ID"] = str(a.domain)
    import numpy as np
    from conftest import RosProbe
    from pincer_launch import Graph, own_domain
    own_domain("perception_latency")
    a.domain = int(os.environ["ROS_DOMAIN_ID"])
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image
    from pincer_msgs.msg import GraspTarget
    probe = RosProbe(a.domain)
    over = ([("sim_bridge", "with_marker:=true")] if a.marker else []) + [tuple(o.split(":", 1)) for o in a.set]
    g = Graph(["sim_bridge", "state_publisher", "camera_ingest", "contour", "aruco_pose", "projection"], quiet=True, overrides=over).start()
    img_t, tgt_t = {}, {}
    key = lambda h: (h.stamp.sec, h.stamp.nanosec)
    probe.node.create_subscription(Image, "/cameras/right_hand_camera/image_raw", lambda m: img_t.setdefault(key(m.header), time.monotonic()), qos_profile_sensor_data)
    probe.node.create_subscription(GraspTarget, "/pincer/grasp/target", lambda m: tgt_t.setdefault(key(m.header), time.monotonic()), 10)
    from pincer_msgs.msg import ObjectObservation, MarkerDetections
    # small per-frame outputs only: subscribing the checked image here would load the machine and the result
    hops = {"observation": {}, "marker detections": {}}
    probe.node.create_subscription(ObjectObservation, "/pincer/object/observation", lambda m: hops["observation"].setdefault(key(m.header), time.monotonic()), 10)
    probe.node.create_subscription(MarkerDetections, "/pincer/marker/detections", lambda m: hops["marker detections"].setdefault(key(m.header), time.monotonic()), 10)
    try:
        probe.spin(40, lambda: len(tgt_t) > 10)
        img_t.clear(); tgt_t.clear()
        for h in hops.values():
            h.clear()
        probe.spin(a.seconds)
    finally:
        g.stop()
        probe.close()
    lat = np.array([(tgt_t[k] - img_t[k]) * 1e3 for k in tgt_t if k in img_t])
    frames = len(img_t)
    if not len(lat):
        sys.exit("no grasp targets paired with frames")
    print(f"frames {frames}, grasp targets {len(tgt_t)}, paired {len(lat)}")
    for name, h in hops.items():
        l = np.array([(h[k] - img_t[k]) * 1e3 for k in h if k in img_t])
        if len(l):
            print(f"  image -> {name}: median {np.median(l):.2f} ms, p95 {np.percentile(l, 95):.2f} ms")
    print(f"image -> grasp target latency: median {np.median(lat):.2f} ms, p95 {np.percentile(lat, 95):.2f} ms, max {lat.max():.2f} ms")


if __name__ == "__main__":
    main()
