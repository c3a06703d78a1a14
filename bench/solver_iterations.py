#!/usr/bin/env python3
"""Thin, light parts in the jaws against pybullet's contact-solver iterations, and what the iterations cost,
measured in one run.

For each iteration count: scripted lifts (grasp_exec's descent, close at the grip force, 9 cm lift; no graph)
of each object over a grid of grasp offsets and jaw yaws, counted as held when the object rose over 5 cm; and
the mean wall time of a physics step over those lifts, with its ratio to the first count given (the baseline).

usage: bench/solver_iterations.py [--iterations 80,150] [--force 20] [--objects NAME|PATH,...]
"""
import argparse
import math
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "nodes", "sim_bridge"))
sys.path.insert(0, os.path.join(HERE, "..", "launch_scripts"))
import pybullet as pb  # noqa: E402

from pincer_moves import scripted_lift  # noqa: E402
from pincer_sim.scene import Scene, SceneConfig  # noqa: E402

ROOT = os.path.normpath(os.path.join(HERE, ".."))
OFFSETS = (-0.005, -0.002, 0.001, 0.004)   # m along the jaws' closing line, with 4 mm along the jaws
YAWS = (-10, -3, 4, 9)                     # degrees of the jaws against the object's short axis


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", default="80,150", help="comma-separated solver iteration counts; the first is the baseline")
    ap.add_argument("--force", type=float, default=20.0, help="grip force, N (grasp_exec's grip_force_n)")
    ap.add_argument("--objects", default="urdf/hard/thin_strip.urdf,urdf/hard/thin_plate.urdf,box,stapler",
                    help="built-in names or URDF paths (relative to the repository)")
    a = ap.parse_args(argv)
    try:
        counts = [int(v) for v in a.iterations.split(",")]
    except ValueError:
        ap.error(f"--iterations needs integers, got {a.iterations!r}")
    if not counts or min(counts) < 1:
        ap.error("--iterations needs counts >= 1")
    objects = [o if os.path.sep not in o else os.path.join(ROOT, o) for o in a.objects.split(",")]
    base = None
    print(f"grip {a.force:.0f} N, {len(OFFSETS) * len(YAWS)} lifts per object: held / lifts, ms per physics step (ratio to {counts[0]})")
    for n in counts:
        s = Scene(SceneConfig(renderer="tiny", solver_iterations=n))
        spent, steps, step = [0.0], [0], s.step

        def timed():
            t = time.perf_counter()
            step()
            spent[0] += time.perf_counter() - t
            steps[0] += 1
        s.step = timed
        held = []
        try:
            for obj in objects:
                ok = sum(scripted_lift(s, obj, 0.46, -0.42, 0.0, math.radians(yaw), a.force, off=(0.004, dy))[1] > 0.05
                         for dy in OFFSETS for yaw in YAWS)
                held.append(f"{os.path.basename(obj).removesuffix('.urdf')} {ok}/{len(OFFSETS) * len(YAWS)}")
                print(f"  {n} iterations: {held[-1]}", flush=True)
        finally:
            s.close()
        ms = spent[0] / steps[0] * 1e3
        base = base or ms
        print(f"{n:4d} iterations: {', '.join(held)}; {ms:.3f} ms per step ({ms / base:.2f})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
