#!/usr/bin/env python3
"""Mutated messages against the live graph: every topic a node of the graph subscribes to gets serialized
messages of its type with their bytes damaged (truncated, flipped, a length made huge, a wrong encapsulation
header, junk appended, random bytes), and values no sender should send (NaN and infinite numbers, wrong-size
and unknown-encoding images), and with --forged-stamps well-formed messages stamped far in the future. Then
one grasp trial shows the graph still works. Writes OUT/live_fuzz.json.

  live_fuzz.py [--help] [--seconds S] [--rate HZ] [--seed N] [--out DIR] [--object NAME] [--skip TOPIC,...]
               [--forged-stamps FRACTION]

It brings the whole graph up itself (no respawn: a node that dies is a failure) in this ROS_DOMAIN_ID,
and fails (exit status 1) when any node died, or the trial after the fuzz did not grasp.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import random
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pincer_launch import ALL_NODES, ROOT, Graph  # noqa: E402


def targets():
    """(topic, message class, sample) of every topic a graph node subscribes to, with a sample with content."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Pose2D, Point32
    from pincer_msgs.msg import (DetectedObject, DetectedObjects, GraspCandidates, GripperCommand, GripperState, MarkerDetections,
                                 ObjectFocus, ObjectObservation, ToolClassification, GraspPlan, MarkerPose)
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import CameraInfo, Image, JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    img = Image(height=4, width=4, encoding="bgr8", step=12, data=bytes(48))
    ci = CameraInfo(height=400, width=640, distortion_model="plumb_bob", d=[0.0] * 5)
    js = JointState(name=["right_s0", "right_s1"], position=[0.1, 0.2], velocity=[0.0, 0.0], effort=[0.0, 0.0])
    jt = JointTrajectory(joint_names=["right_s0"], points=[JointTrajectoryPoint(positions=[0.1], velocities=[0.0])])
    obs = ObjectObservation(status_text="ok", contour=[Point32(x=1.0, y=2.0), Point32(x=3.0, y=4.0)])
    return [
        ("/clock", Clock, Clock(clock=Time(sec=1))),
        ("/cameras/right_hand_camera/image_raw", Image, img),
        ("/cameras/right_hand_camera/camera_info", CameraInfo, ci),
        ("/pincer/camera/image", Image, img),
        ("/pincer/camera/camera_info", CameraInfo, ci),
        ("/robot/joint_states", JointState, js),
        ("/robot/limb/right/joint_command", JointTrajectory, jt),
        ("/robot/end_effector/right_gripper/state", GripperState, GripperState(position=0.01)),
        ("/robot/end_effector/right_gripper/command", GripperCommand, GripperCommand(position=0.05, force_limit=20.0)),
        ("/pincer/object/observation", ObjectObservation, obs),
        ("/pincer/objects", DetectedObjects, DetectedObjects(status_text="ok", objects=[DetectedObject(id=1, contour=obs.contour)])),
        ("/pincer/focus", ObjectFocus, ObjectFocus(id=1)),
        ("/pincer/marker/detections", MarkerDetections, MarkerDetections(markers=[MarkerPose(dictionary="4x4_50")])),
        ("/pincer/grasp/candidates", GraspCandidates, GraspCandidates(classifier="svm")),
        ("/pincer/tool/classification", ToolClassification, ToolClassification()),
        ("/pincer/grasp/plan", GraspPlan, GraspPlan(trial_id="t", summary="s")),
        ("/sim/displace_object", Pose2D, Pose2D(x=0.0, y=0.0, theta=0.0)),
    ]


def mutate(b: bytes, rng: random.Random) -> tuple[str, bytes]:
    b = bytearray(b)
    kind = rng.choice(["truncate", "flip", "huge_length", "header", "append", "random"])
    if kind == "truncate":
        b = b[:rng.randrange(len(b) + 1)]
    elif kind == "flip":
        for _ in range(rng.randint(1, 7)):
            b[rng.randrange(len(b))] ^= rng.randint(1, 255)
    elif kind == "huge_length" and len(b) >= 8:
        k = 4 + 4 * rng.randrange((len(b) - 4) // 4)
        b[k:k + 4] = rng.choice([0xFFFFFFFF, 0x7FFFFFFF, 0x01000000, rng.getrandbits(32)]).to_bytes(4, "little")
    elif kind == "header":
        b[:4] = bytes(rng.getrandbits(8) for _ in range(4))
    elif kind == "append":
        b += bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 64)))
    else:
        b = bytearray(rng.getrandbits(8) for _ in range(rng.randint(0, 256)))
    return kind, bytes(b)


def bad_values(cls, sample, rng: random.Random):
    """A well-formed message with values no sender should send: NaN/inf numbers, wrong-size images."""
    import copy
    m = copy.deepcopy(sample)
    odd = rng.choice([math.nan, math.inf, -math.inf, 1e308])
    for f, t in m.get_fields_and_field_types().items():
        v = getattr(m, f)
        if t in ("double", "float"):
            setattr(m, f, odd)
        elif t.startswith("sequence<double") and v is not None:
            setattr(m, f, [odd] * max(1, len(v)))
    if cls.__name__ == "Image":
        m.width, m.height, m.step = rng.choice([(4, 4, 5), (0, 4, 0), (100000, 100000, 300000), (4, 4, 12)])
        m.encoding = rng.choice(["bgr8", "rgb16", "yuv422", "nonsense", ""])
    return m


def forged_stamp(sample, rng: random.Random):
    """A well-formed message stamped far ahead of any clock (None for a type without a header): each node's
    stores keyed by stamp must not keep it (pincer_common::ros::FutureStamps)."""
    import copy
    from builtin_interfaces.msg import Time
    if not hasattr(sample, "header"):
        return None
    m = copy.deepcopy(sample)
    m.header.stamp = Time(sec=rng.randint(10_000, 2**31 - 1), nanosec=rng.randrange(10**9))
    return m


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--seconds", type=float, default=600.0, help="how long to send mutated messages (default 600)")
    ap.add_argument("--rate", type=float, default=200.0, help="mutated messages per second over all topics")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "live_fuzz"))
    ap.add_argument("--object", default="box", help="the object of the trial after the fuzz")
    ap.add_argument("--skip", default="", metavar="TOPIC[,TOPIC...]", help="topics left alone (e.g. /clock)")
    ap.add_argument("--forged-stamps", type=float, default=0.0, metavar="FRACTION",
                    help="share of messages sent well-formed but stamped far in the future (default 0: off, and the "
                         "seeded sequence of the other kinds is the same as without this option)")
    a = ap.parse_args(argv)
    if a.seconds <= 0 or a.rate <= 0:
        ap.error("--seconds and --rate must be positive")
    if not 0.0 <= a.forged_stamps <= 1.0:
        ap.error("--forged-stamps is a fraction in [0, 1]")
    os.makedirs(a.out, exist_ok=True)
    g = Graph(ALL_NODES, log_dir=os.path.join(a.out, "logs"), quiet=True,
              overrides=[("projection", "pixel_source:=grasp_point"), ("grasp_exec", f"result_dir:={os.path.join(a.out, 'results')}"),
                         ("sim_bridge", f"object:={a.object}")]).start()
    runner = None
    report = dict(seconds=a.seconds, rate=a.rate, seed=a.seed, forged_stamps=a.forged_stamps, sent={}, kinds={}, died={}, trial=None)
    try:
        g.require_up(60.0)
        from trial_runner import Runner
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.serialization import serialize_message
        runner = Runner(a.out)
        runner.wait_ready(graph=g)
        rng = random.Random(a.seed)
        # reliable writers: they match best-effort and reliable readers alike
        pubs = [(t, runner.node.create_publisher(cls, t, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)), cls, s)
                for t, cls, s in targets() if t not in a.skip.split(",")]
        runner.spin(2.0)  # discovery of the new writers
        t0 = time.monotonic()
        n = 0
        last = t0
        while time.monotonic() - t0 < a.seconds:
            topic, pub, cls, sample = pubs[rng.randrange(len(pubs))]
            try:
                forged = forged_stamp(sample, rng) if a.forged_stamps > 0 and rng.random() < a.forged_stamps else None
                if forged is not None:
                    kind = "forged_stamp"
                    pub.publish(forged)
                elif rng.random() < 0.8:
                    kind, data = mutate(serialize_message(sample), rng)
                    pub.publish(data)
                else:
                    kind = "bad_values"
                    pub.publish(bad_values(cls, sample, rng))
            except Exception as e:  # rclpy's own checks or Fast DDS refuse some (an empty payload, say)
                kind = f"refused by the sender ({type(e).__name__})"
            report["sent"][topic] = report["sent"].get(topic, 0) + 1
            report["kinds"][kind] = report["kinds"].get(kind, 0) + 1
            n += 1
            runner.rclpy.spin_once(runner.node, timeout_sec=0.0)
            ahead = t0 + n / a.rate - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)
            if g.dead():
                break
            if time.monotonic() - last > 10:
                last = time.monotonic()
                print(f"[fuzz] {time.monotonic() - t0:.0f} s: {n} messages sent, every node up", flush=True)
        report["died"] = {k: v for k, v in g.dead().items()}
        report["messages"] = n
        if not report["died"]:
            runner.spin(5.0)  # the last mutated messages drain
            r = runner.trial("after_fuzz", a.object, a.seed)
            report["trial"] = dict(reason=r["reason"], success=r["success"], verified=r["verified"], message=r["message"])
    finally:
        if runner:
            runner.close()
        g.stop()
    ok = not report["died"] and report["trial"] is not None and report["trial"]["success"] and report["trial"]["verified"]
    report["passed"] = bool(ok)
    with open(os.path.join(a.out, "live_fuzz.json"), "w") as f:
        json.dump(report, f, indent=1)
    print(f"[fuzz] {report.get('messages', 0)} mutated messages over {len(report['sent'])} topics in {a.seconds:.0f} s; "
          f"nodes died: {report['died'] or 'none'}; trial after: {report['trial']}", flush=True)
    print(f"[fuzz] report: {os.path.join(a.out, 'live_fuzz.json')}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
