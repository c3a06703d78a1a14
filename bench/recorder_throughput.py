#!/usr/bin/env python3
"""Recorder throughput: a 640x400 bgr8 camera topic at 30 Hz (published by rclpy, every frame numbered) on
top of the live simulated graph's own topics (sim_bridge, state_publisher, camera_ingest, contour), recorded
by `pincer_bag record` for --seconds (default 60). Reports frames sent vs recorded (and the recorder's own
count of publisher sequence gaps), recorder CPU (% of one core, from /proc), bag size per minute.

  bench/recorder_throughput.py [--seconds 60] [--hz 30] [--out out/bench/recorder]"""
import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(ROOT, "launch_scripts"))
sys.path.insert(0, os.path.join(ROOT, "tests"))
BIN = os.environ.get("PINCER_BIN") or os.path.expanduser("~/.cache/pincer/target/release")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--hz", type=float, default=30.0)
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "bench", "recorder"))
    a = ap.parse_args()
    if a.seconds <= 0 or a.hz <= 0:
        ap.error("--seconds and --hz must be > 0")
    from pincer_launch import Graph, own_domain, process_cpu_seconds
    own_domain("recorder_throughput")  # ROS_DOMAIN_ID as set, else one no other graph on this host uses
    from conftest import RosProbe
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image
    g = Graph(["sim_bridge", "state_publisher", "camera_ingest", "contour"], quiet=True).start()
    probe = RosProbe(int(os.environ["ROS_DOMAIN_ID"]))
    pub = probe.node.create_publisher(Image, "/bench/camera/image_raw", QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    bag = os.path.join(tempfile.mkdtemp(prefix="pincer_bench_"), "bag")
    try:
        probe.spin(8.0)   # the graph up and publishing
        rec = subprocess.Popen([os.path.join(BIN, "pincer_bag"), "record", "-o", bag], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        probe.spin(10.0, until=lambda: probe.node.count_subscribers("/bench/camera/image_raw") > 0)
        probe.spin(1.0)
        m = Image(height=400, width=640, encoding="bgr8", step=1920)
        row = bytes((x * 7) % 251 for x in range(1920))
        c0, t0, n = process_cpu_seconds(rec.pid), time.monotonic(), 0
        while time.monotonic() - t0 < a.seconds:
            m.header.frame_id = str(n)
            m.data = row[n % 200:] + row[:n % 200]
            m.data = m.data * 400
            pub.publish(m)
            n += 1
            if n % int(a.hz * 10) == 0:
                print(f"[bench] {time.monotonic() - t0:.0f} s: {n} frames sent", flush=True)
            probe.spin(max(0.0, t0 + n / a.hz - time.monotonic()))
        wall = time.monotonic() - t0
        probe.spin(1.0)
        cpu = process_cpu_seconds(rec.pid) - c0
        rec.send_signal(signal.SIGINT)
        log = rec.communicate(timeout=60)[0]
    finally:
        probe.close()
        g.stop()
    info = json.loads(subprocess.run([os.path.join(BIN, "pincer_bag"), "info", "--json", bag], capture_output=True, text=True, check=True).stdout)
    counts = {t["name"]: t["count"] for t in info["topics"]}
    got = counts.get("/bench/camera/image_raw", 0)
    lost_line = [l for l in log.splitlines() if "lost" in l]
    res = dict(seconds=round(wall, 1), hz=a.hz, frames_sent=n, frames_recorded=got, frames_lost=n - got,
               messages=info["messages"], topics=len(counts), recorder_cpu_pct_of_one_core=round(100 * cpu / wall, 1),
               bag_mb=round(info["bytes"] / 1e6, 1), bag_mb_per_min=round(info["bytes"] / 1e6 * 60 / wall, 1),
               received_mb_per_s=round(n * 768000 / 1e6 / wall, 1), recorder_last_progress=lost_line[-1:] )
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "result.json"), "w") as f:
        json.dump(res, f, indent=1)
    for k, v in res.items():
        print(f"[bench] {k}: {v}")
    import shutil
    shutil.rmtree(os.path.dirname(bag), ignore_errors=True)
    return 0 if n == got else 1


if __name__ == "__main__":
    sys.exit(main())
