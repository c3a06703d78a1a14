#!/usr/bin/env python3
"""Perception of scenes with several objects, over DDS against the simulator's ground truth: seeded scenes of
3-5 objects drawn from every group (trial_runner.clutter_scene), each a /sim/reset with `objects`, then 20
frames of contour's /pincer/objects from the start view compared with /sim/ground_truth/view (a segmentation
render of the same view): every object found, its centroid against its true image, its id over the 20 frames.

  clutter_eval.py [--help] [--scenes N] [--seed S] [--min-objects 3] [--max-objects 5] [--out DIR] [--graph]

An object that the camera sees wholly on the board (6 px or more inside the edge of the board's image), apart
from the others and still (its true centroid the same, within 1 px, before and after the frames) must be found with status OK and its centroid within --max-error-px (3); one seen partly beyond
the board (a tall object near the edge, in perspective) must be reported TOUCHES_EDGE. Objects whose images touch
from the first frame (tall objects side by side, in perspective) are one blob to contour: they are counted apart,
and the scene's object count is judged without them. With --graph the script brings the graph up
itself (sim_bridge, camera_ingest, contour in a fresh ROS_DOMAIN_ID); otherwise it needs one.
Writes DIR/perception.json and DIR/perception.md (default DIR out/clutter).
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pincer_launch import stamp_ns  # noqa: E402
from trial_runner import clutter_scene  # noqa: E402

NODES = ["sim_bridge", "camera_ingest", "contour"]
INSIDE_PX = 6.0   # an object this far inside the board's image is wholly searched by contour


def run(a, probe, log=print):
    from pincer_msgs.msg import DetectedObject, DetectedObjects, ObjectObservation, SceneObjects
    from pincer_msgs.srv import ResetScene, ViewTruth
    got, truth = [], []
    subs = [probe.node.create_subscription(DetectedObjects, "/pincer/objects", got.append, 10),
            probe.node.create_subscription(SceneObjects, "/sim/ground_truth/objects", truth.append, 10)]
    reset = probe.node.create_client(ResetScene, "/sim/reset")
    view = probe.node.create_client(ViewTruth, "/sim/ground_truth/view")
    if not probe.spin(40, lambda: reset.service_is_ready() and view.service_is_ready() and got):
        raise SystemExit("clutter_eval: graph not ready (sim_bridge's /sim/reset and /sim/ground_truth/view, contour's /pincer/objects)")

    def call(cli, req, what):
        fut = cli.call_async(req)
        if not probe.spin(30, lambda: fut.done()):
            raise SystemExit(f"clutter_eval: no reply from {what}")
        return fut.result()

    rows, t0 = [], time.monotonic()
    rng = np.random.default_rng(a.seed)
    for k in range(a.scenes):
        seed = a.seed + k
        n = int(rng.integers(a.min_objects, a.max_objects + 1))
        objs = clutter_scene(seed, n)
        r = call(reset, ResetScene.Request(seed=seed, objects=objs), "/sim/reset")
        row = dict(seed=seed, objects=objs, errors=[], per_object=[])
        if not r.success:
            row["errors"].append(f"reset refused: {r.message}")
            rows.append(row)
            continue
        v = call(view, ViewTruth.Request(), "/sim/ground_truth/view")
        got.clear()
        after = stamp_ns(v.stamp)
        if not probe.spin(30, lambda: sum(stamp_ns(m.header.stamp) > after for m in got) >= 20):
            row["errors"].append(f"fewer than 20 frames of /pincer/objects after the reset ({len(got)})")
            rows.append(row)
            continue
        frames = [m for m in got if stamp_ns(m.header.stamp) > after][:20]
        # the truth again after the frames: an object that moved meanwhile (still settling) is not judged
        v2 = call(view, ViewTruth.Request(), "/sim/ground_truth/view")
        moved = [math.hypot(a - b, c - d) > 1.0 for a, b, c, d in zip(v.centroid_u, v2.centroid_u, v.centroid_v, v2.centroid_v)]
        probe.spin(5, lambda: truth and list(truth[-1].names) == list(r.object_names))
        on_board = list(truth[-1].on_board) if truth and list(truth[-1].names) == list(r.object_names) else []
        if not on_board or not all(on_board):
            row["errors"].append(f"ground truth: not every object rests on the board ({on_board})")
        ids = [sorted(o.id for o in m.objects) for m in frames]
        row["ids_stable"] = all(i == ids[0] for i in ids)
        if not row["ids_stable"]:
            row["errors"].append(f"ids changed over 20 still frames: {ids}")
        last = frames[-1]
        row["found"] = len(last.objects)
        row["touching_in_image"] = int(sum(v.touches_other))
        t = row["touching_in_image"]   # objects in groups that touch in the image: each group is at least one blob
        if last.status != ObjectObservation.STATUS_OK or not n - t + (t > 0) <= len(last.objects) <= n:
            row["errors"].append(f"{len(last.objects)} objects found of {n} ({last.status_text})")
        for name, area, u, vv, clear, touches, mv in zip(v.names, v.area_px, v.centroid_u, v.centroid_v, v.board_clearance_px,
                                                          v.touches_other, moved):
            near = min(last.objects, key=lambda o: math.hypot(o.centroid_u - u, o.centroid_v - vv), default=None)
            err = math.hypot(near.centroid_u - u, near.centroid_v - vv) if near is not None else math.inf
            o = dict(object=name, area_px=int(area), clearance_px=round(float(clear), 1), error_px=round(err, 2),
                     status=near.status_text if near is not None else None, inside=bool(clear > INSIDE_PX and not touches and not mv),
                     touches_other=bool(touches), moved=bool(mv))
            if o["inside"] and (err > a.max_error_px or near.status != DetectedObject.STATUS_OK):
                row["errors"].append(f"{name}: centroid {err:.1f} px from its true image, status {o['status']}")
            if clear < 0 and (near is None or near.status != DetectedObject.STATUS_TOUCHES_EDGE):
                row["errors"].append(f"{name}: seen beyond the board but not reported TOUCHES_EDGE ({o['status']})")
            row["per_object"].append(o)
        rows.append(row)
        log(f"[clutter_eval] scene {k + 1}/{a.scenes} seed {seed}: {n} objects, {row.get('found', 0)} found"
            + (f"; {'; '.join(row['errors'])}" if row["errors"] else ""))
    for s in subs:
        probe.node.destroy_subscription(s)
    inside = [o["error_px"] for r in rows for o in r["per_object"] if o["inside"]]
    objects = sum(len(r["objects"]) for r in rows)
    q = (lambda v, p: float(np.percentile(v, p)) if v else None)
    return dict(scenes=a.scenes, seed=a.seed, objects=objects, wall_s=time.monotonic() - t0,
                touching_in_image=sum(r.get("touching_in_image", 0) for r in rows),
                beyond_board=sum(o["clearance_px"] < 0 for r in rows for o in r["per_object"]),
                moved=sum(o["moved"] for r in rows for o in r["per_object"]),
                scenes_without_error=sum(not r["errors"] for r in rows),
                objects_inside=len(inside), centroid_error_px=dict(median=q(inside, 50), p95=q(inside, 95), max=max(inside, default=None)),
                ids_stable=sum(bool(r.get("ids_stable")) for r in rows), rows=rows)


def markdown(rep) -> str:
    c = rep["centroid_error_px"]
    fmt = (lambda x: "-" if x is None else f"{x:.2f}")
    return (f"# Perception of scenes with several objects\n\n{rep['scenes']} seeded scenes (seed {rep['seed']}), "
            f"{rep['objects']} objects, {rep['wall_s']:.0f} s wall.\n\n"
            "| scenes without error | objects judged (wholly on the board's image, apart, still) | touching another in the image | "
            "seen partly beyond the board | moved during the frames | centroid error median / p95 / max (px) | ids stable over 20 frames |\n"
            "|---|---|---|---|---|---|---|\n"
            f"| {rep['scenes_without_error']} / {rep['scenes']} | {rep['objects_inside']} of {rep['objects']} | "
            f"{rep['touching_in_image']} | {rep['beyond_board']} | {rep['moved']} | "
            f"{fmt(c['median'])} / {fmt(c['p95'])} / {fmt(c['max'])} | {rep['ids_stable']} / {rep['scenes']} |\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--scenes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--min-objects", type=int, default=3)
    ap.add_argument("--max-objects", type=int, default=5)
    ap.add_argument("--max-error-px", type=float, default=3.0)
    ap.add_argument("--out", default="out/clutter")
    ap.add_argument("--graph", action="store_true", help="bring the graph up in a fresh ROS_DOMAIN_ID")
    a = ap.parse_args(argv)
    if a.scenes < 1 or not 1 <= a.min_objects <= a.max_objects <= 6:
        ap.error("--scenes must be >= 1 and 1 <= --min-objects <= --max-objects <= 6")
    from pincer_launch import run_probed
    rep = run_probed(lambda probe: run(a, probe), "clutter_eval", NODES if a.graph else None)
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "perception.json"), "w") as f:
        json.dump(rep, f, indent=1)
    md = markdown(rep)
    with open(os.path.join(a.out, "perception.md"), "w") as f:
        f.write(md)
    print(md)
    print(f"report: {os.path.join(a.out, 'perception.json')}")
    return 0 if rep["scenes_without_error"] == rep["scenes"] else 1


if __name__ == "__main__":
    sys.exit(main())
