"""Regression tests from bags: record a few frames of the perception and classification outputs on
simulated scenes (`make`), and replay a bag's camera stream through the same nodes to check that they still
give the stored outputs within stated tolerances (`check`).

  launch_scripts/bag_regression make [--out tests/bags] [--scenes screwdriver:1,stapler:3] [--frames 3]
  launch_scripts/bag_regression check BAG [BAG ...] [-p NODE:NAME:=VALUE ...]

A bag of your own becomes such a test when it holds the inputs (/clock, /pincer/camera/image,
/pincer/camera/camera_info) and the outputs it should reproduce (/pincer/object/observation from contour,
/pincer/grasp/candidates from grasp_point), recorded from the node's first frame on (contour keeps a
running board-colour model, so its output depends on the frames before). Record one with
  pincer_bag record -o tests/bags/my_scene /clock /pincer/camera/image /pincer/camera/camera_info \\
      /pincer/object/observation /pincer/grasp/candidates
started before the graph, and tests/test_regression_bags.py picks it up.

Tolerances (stated once, here): contour centroid, rectangle centre and sides 0.5 px, area 1 %, rectangle
angle 0.5 deg (mod 180), status and blob count exact; grasp_point pixel 1 px, top score 0.01, classifier,
status and candidate count exact."""
import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pincer_domain  # noqa: E402
from pincer_launch import BIN, ROOT, Graph, parse_overrides, tied_to_parent  # noqa: E402

BAG = os.path.join(BIN, "pincer_bag")
INPUTS = ["/clock", "/pincer/camera/image", "/pincer/camera/camera_info"]
OUTPUTS = {"/pincer/object/observation": "contour", "/pincer/grasp/candidates": "grasp_point"}
DEFAULT_SCENES = "screwdriver:1,cylinder:2,stapler:3"
TOL = {"px": 0.5, "area_rel": 0.01, "angle_deg": 0.5, "grasp_px": 1.0, "score": 0.01}


def stamp(m):
    return m.header.stamp.sec * 10**9 + m.header.stamp.nanosec


def read_bag(path):
    """{topic: {stamp: message}} for every output and input image in the bag, decoded with rosbags
    (project types from the schema text the bag carries)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    out = {}
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_KILTED)) as r:
        conns = [c for c in r.connections if c.topic in OUTPUTS or c.topic == "/pincer/camera/image"]
        for c, _, raw in r.messages(connections=conns):
            m = r.deserialize(raw, c.msgtype)
            out.setdefault(c.topic, {})[stamp(m)] = m
    return out


def _angle_diff(a, b):
    d = (a - b) % 180.0
    return min(d, 180.0 - d)


def compare_observation(a, b):
    """Differences of two ObjectObservations beyond the tolerances (empty = same)."""
    bad = []
    for f in ("status", "blob_count"):
        if getattr(a, f) != getattr(b, f):
            bad.append(f"{f} {getattr(a, f)} != {getattr(b, f)}")
    for f in ("centroid_u", "centroid_v", "rect_center_u", "rect_center_v", "rect_long", "rect_short"):
        if abs(getattr(a, f) - getattr(b, f)) > TOL["px"]:
            bad.append(f"{f} {getattr(a, f):.2f} != {getattr(b, f):.2f}")
    if abs(a.area_px - b.area_px) > TOL["area_rel"] * max(abs(b.area_px), 1.0):
        bad.append(f"area_px {a.area_px:.0f} != {b.area_px:.0f}")
    if _angle_diff(math.degrees(a.rect_angle), math.degrees(b.rect_angle)) > TOL["angle_deg"]:
        bad.append(f"rect_angle {a.rect_angle:.3f} != {b.rect_angle:.3f}")
    return bad


def compare_candidates(a, b):
    bad = []
    for f in ("classifier", "observation_status"):
        if getattr(a, f) != getattr(b, f):
            bad.append(f"{f} {getattr(a, f)} != {getattr(b, f)}")
    if len(a.candidates) != len(b.candidates):
        bad.append(f"{len(a.candidates)} candidates != {len(b.candidates)}")
    if math.hypot(a.grasp_u - b.grasp_u, a.grasp_v - b.grasp_v) > TOL["grasp_px"]:
        bad.append(f"grasp pixel ({a.grasp_u:.1f}, {a.grasp_v:.1f}) != ({b.grasp_u:.1f}, {b.grasp_v:.1f})")
    if a.candidates and b.candidates and abs(a.candidates[0].score - b.candidates[0].score) > TOL["score"]:
        bad.append(f"top score {a.candidates[0].score:.3f} != {b.candidates[0].score:.3f}")
    return bad


COMPARE = {"/pincer/object/observation": compare_observation, "/pincer/grasp/candidates": compare_candidates}


def compare(stored, replayed):
    """(checked, problems): every stored output of a frame whose image is in the bag must be reproduced."""
    frames = set(stored.get("/pincer/camera/image", {}))
    checked, problems = 0, []
    for topic, fn in COMPARE.items():
        for st, want in sorted(stored.get(topic, {}).items()):
            if st not in frames:
                continue
            got = replayed.get(topic, {}).get(st)
            checked += 1
            if got is None:
                problems.append(f"{topic} @ {st * 1e-9:.3f} s: not reproduced")
                continue
            problems += [f"{topic} @ {st * 1e-9:.3f} s: {d}" for d in fn(got, want)]
    return checked, problems


def check(bag, overrides=(), log=print):
    """Replays `bag`'s inputs through contour and grasp_point in a fresh domain, records their outputs and
    compares them with the bag's. Returns (checked, problems)."""
    stored = read_bag(bag)
    if not any(stored.get(t) for t in OUTPUTS):
        raise SystemExit(f"{bag}: no stored outputs ({', '.join(OUTPUTS)}) to compare with")
    lease = pincer_domain.claim()  # a domain no other graph on this host uses, held while the bag replays
    env = dict(os.environ, ROS_DOMAIN_ID=str(lease.id))
    with lease, tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "replayed")
        g = Graph(sorted(set(OUTPUTS.values())), overrides=overrides, env=env, quiet=True).start()
        rec = None
        try:
            rec = subprocess.Popen(tied_to_parent([BAG, "record", "-o", out, *OUTPUTS]), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            time.sleep(1.0)
            play = subprocess.run([BAG, "play", str(bag), "--topics", *INPUTS, "--wait-for-subscribers", "15", "--delay", "1.0"],
                                  env=env, capture_output=True, text=True, timeout=300)
            if play.returncode != 0:
                raise SystemExit(f"play failed: {play.stderr[-2000:]}")
            time.sleep(2.0)   # the last frame's outputs
            if g.dead():
                raise SystemExit(f"nodes died: {g.dead()} {''.join(sum(g.lines.values(), [])[-20:])}")
        finally:
            if rec:
                rec.send_signal(signal.SIGINT)
                rec.communicate(timeout=30)
            g.stop()
        replayed = read_bag(out)
    checked, problems = compare(stored, replayed)
    log(f"{bag}: {checked} stored outputs checked, {len(problems)} differ")
    for p in problems:
        log(f"  {p}")
    return checked, problems


def make(out_dir, scenes, frames, log=print):
    """Records one bag per scene: the recorder starts before the graph, so the bag holds every frame's
    inputs and outputs from the nodes' first frame on; it stops once `frames` grasp candidates are in."""
    os.makedirs(out_dir, exist_ok=True)
    for sc in scenes.split(","):
        obj, seed = sc.split(":")
        bag = os.path.join(out_dir, f"{obj}_s{seed}")
        if os.path.exists(bag):
            shutil.rmtree(bag)
        lease = pincer_domain.claim()
        env = dict(os.environ, ROS_DOMAIN_ID=str(lease.id))
        rec = subprocess.Popen(tied_to_parent([BAG, "record", "-o", bag, *INPUTS, *OUTPUTS, "-p", "progress_every_s:=60.0", "-p", "chunk_max_age_s:=0.1"]), env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        time.sleep(1.0)
        g = Graph(["sim_bridge", "camera_ingest", "contour", "grasp_point"], env=env, quiet=True,
                  overrides=[("sim_bridge", f"object:={obj}"), ("sim_bridge", f"seed:={seed}")]).start()
        try:
            t0 = time.monotonic()
            while time.monotonic() - t0 < 120:
                time.sleep(0.05)
                r = subprocess.run([BAG, "info", "--json", bag], capture_output=True, text=True, env=env)
                if r.returncode == 0:
                    topics = {t["name"]: t["count"] for t in json.loads(r.stdout)["topics"]}
                    if topics.get("/pincer/grasp/candidates", 0) >= frames:
                        break
                if g.dead():
                    raise SystemExit(f"nodes died: {g.dead()}")
            else:
                raise SystemExit(f"{sc}: fewer than {frames} grasp candidates in 120 s")
        finally:
            rec.send_signal(signal.SIGINT)
            rec.communicate(timeout=30)
            g.stop()
            lease.release()
        size = sum(f.stat().st_size for f in Path(bag).iterdir())
        log(f"{bag}: {size / 1e6:.2f} MB")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    m = sub.add_parser("make", help="record the regression bags from simulated scenes")
    m.add_argument("--out", default=os.path.join(ROOT, "tests", "bags"))
    m.add_argument("--scenes", default=DEFAULT_SCENES, help="OBJECT:SEED,... (default %(default)s)")
    m.add_argument("--frames", type=int, default=3, help="grasp-candidate frames per bag (default %(default)s)")
    c = sub.add_parser("check", help="replay bags through contour and grasp_point and compare")
    c.add_argument("bags", nargs="+")
    c.add_argument("-p", "--param", action="append", default=[], metavar="NODE:NAME:=VALUE", help="override a node parameter")
    a = ap.parse_args(argv)
    if a.cmd == "make":
        if a.frames < 1:
            ap.error("--frames must be >= 1")
        make(a.out, a.scenes, a.frames)
        return 0
    overrides = parse_overrides(a.param, "-p", ap.error)
    bad = 0
    for b in a.bags:
        if not os.path.isdir(b):
            ap.error(f"{b}: not a bag directory")
        _, problems = check(b, overrides)
        bad += bool(problems)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
