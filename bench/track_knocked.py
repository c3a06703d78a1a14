#!/usr/bin/env python3
"""SIFT re-tracking of a knocked-aside object at several contrast thresholds, against the simulator's truth.

Per seed: the object at the knocked-aside test's pose, the camera 0.35 m above it (a few mm of jitter, as the
approach leaves it); the grasp point is the top centre. The object is then pushed 6.5 cm across and turned
20 degrees (tests/test_trial.py's push), the camera goes over it again, and `pincer_track` finds the patch
in the new image at each threshold. Printed per threshold: keypoints and inliers per seed, the pixel error
against the true projection of the same object point, and how many were found within 8 px.

usage: bench/track_knocked.py [--contrasts 0.02,0.005] [--seeds 25] [--object stapler]
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.join(ROOT, "nodes", "sim_bridge"))
sys.path.insert(0, os.path.join(ROOT, "launch_scripts"))
import pybullet as pb  # noqa: E402
from pincer_moves import BIN, look_down  # noqa: E402
from pincer_sim.pngio import write_png, write_png_grey  # noqa: E402
from pincer_sim.scene import Scene, SceneConfig  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--contrasts", default="0.02,0.005", help="SIFT contrast thresholds, comma separated")
    ap.add_argument("--seeds", type=int, default=25, help="scenes (noise seeds 0..N-1)")
    ap.add_argument("--object", default="stapler")
    ap.add_argument("--top", type=float, default=0.036, help="height of the grasp point on the object, m (stapler top)")
    a = ap.parse_args(argv)
    try:
        contrasts = [float(c) for c in a.contrasts.split(",")]
    except ValueError:
        ap.error(f"--contrasts wants numbers, got {a.contrasts!r}")
    if a.seeds < 1 or not all(0 < c < 1 for c in contrasts):
        ap.error("need --seeds >= 1 and every contrast in (0, 1)")
    tool = os.path.join(BIN, "pincer_track")
    if not os.path.isfile(tool):
        sys.exit(f"track_knocked: {tool} missing: run launch_scripts/setup")
    s = Scene(SceneConfig())
    base = np.array(s.cfg.base_xyz)
    board_z = s.board_top_z - base[2]
    rng = np.random.default_rng(0)
    tmp = tempfile.mkdtemp(prefix="pincer_track_")
    ia, ib, im = (os.path.join(tmp, n) for n in ("a.png", "b.png", "mask.png"))

    def view_over(pos):
        j = rng.uniform(-0.004, 0.004, 2)
        r = look_down([(pos[0] - base[0] + j[0], pos[1] - base[1] + j[1], board_z + 0.35)], yaw=math.pi / 2)[0]
        if not r["ok"]:
            sys.exit(f"track_knocked: camera view unreachable: {r}")
        s.reset_arm(r["joints"])
        s.set_arm_target(r["joints"])
        for _ in range(5):
            s.step()

    res = {c: [] for c in contrasts}
    for seed in range(a.seeds):
        s.reset(seed=seed, obj=a.object, pose=(0.60, -0.34, 0.0))
        pos, _ = s.object_pose()
        view_over(pos)
        img, seg = s.render(segmentation=True)
        pa = s.project(pos + np.array([0.0, 0.0, a.top]))
        write_png(ia, img)
        write_png_grey(im, ((seg == s.object_id) * 255).astype(np.uint8))
        s.displace_object(0.0, 0.065, 0.35)
        for _ in range(60):
            s.step()
        pos2, orn2 = s.object_pose()
        view_over(pos2)
        truth = s.project(pos2 + np.array(pb.getMatrixFromQuaternion(orn2)).reshape(3, 3) @ np.array([0.0, 0.0, a.top]))
        write_png(ib, s.render())
        for c in contrasts:
            out = subprocess.run([tool, ia, ib, "--pixel", f"{pa[0]:.1f},{pa[1]:.1f}", "--mask", im, "--contrast", str(c)],
                                 capture_output=True, text=True, timeout=60)
            j = json.loads(out.stdout) if out.stdout.strip() else {"ok": False}
            err = math.hypot(j["pixel"][0] - truth[0], j["pixel"][1] - truth[1]) if j.get("ok") else None
            res[c].append((j.get("keypoints"), j.get("inliers"), err))
        print(f"  seed {seed + 1}/{a.seeds}", file=sys.stderr)
    s.close()
    for c, v in res.items():
        found = sum(1 for *_, e in v if e is not None and e < 8.0)
        kp = [k for k, *_ in v if k is not None]
        print(f"contrast {c}: keypoints {min(kp)}-{max(kp)}, found within 8 px in {found} of {len(v)}, not found {sum(e is None for *_, e in v)}")
        print("  (keypoints, inliers, error px): " + ", ".join(f"({k}, {i}, {'-' if e is None else f'{e:.1f}'})" for k, i, e in v))
    return 0


if __name__ == "__main__":
    sys.exit(main())
