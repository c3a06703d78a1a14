#!/usr/bin/env python3
"""Seeded hand-tool images for tool recognition (issue 6), rendered from the hand camera.

7 tool types (brush, hex key, open-end wrench, combination wrench, nail, washer, screwdriver) in 3 sizes
(urdf/generate_objects.py TOOLS). Splits:
  train   the paper's training angles 0, 90, 270, 360 deg, `--repeats` renders each (jitter: 5 mm, 4 deg; sensor noise)
  test    the paper's unseen angles 45, 135, 225, 315 deg, one render each
  random  the harder set: random position and yaw on the board, light level 0.7..1.4 (`--random` per tool and size)
The camera looks straight down from 0.3048 m (1 ft) above the board, as in the paper.

Written per image: `NNNN.png` (BGR), `NNNN_mask.png` (0 elsewhere, 128 tool, 255 its graspable part, from the
renderer's per-link segmentation) and a line of `manifest.jsonl` (tool, size, split, angle, light, pixel counts).

  python -m pincer_sim.tool_dataset --out DIR [--seed 1] [--repeats 3] [--random 4] [--splits train,test,random]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np
import pybullet as pb

from .grasp_dataset import box_centre
from .perception_dataset import DEFAULT_IK, Ik, generate_objects, hover_view, inside_pose, link_frame, mat, object_parts, teleport_arm
from .pngio import write_png, write_png_grey
from .scene import Scene, SceneConfig

CAMERA_HEIGHT = 0.3048
TRAIN_ANGLES = (0, 90, 270, 360)
TEST_ANGLES = (45, 135, 225, 315)


def look_from_above(scene, ik, xy_base, height):
    z = scene.board_top_z - scene.cfg.base_xyz[2] + height
    sol = ik.look_down((xy_base[0], xy_base[1], z), math.pi / 2, seed=scene.cfg.start_joints)
    return teleport_arm(scene, sol["joints"]) if sol["ok"] else None


def truth_mask(scene, grasp_links):
    bgr, seg = scene.render(segmentation=True, link_index=True)
    body = seg & ((1 << 24) - 1)
    link = (seg >> 24) - 1
    names = {-1: pb.getBodyInfo(scene.object_id, physicsClientId=scene.client)[0].decode()}
    for j in range(pb.getNumJoints(scene.object_id, physicsClientId=scene.client)):
        names[j] = pb.getJointInfo(scene.object_id, j, physicsClientId=scene.client)[12].decode()
    obj = (body == scene.object_id) & (seg >= 0)
    mask = np.zeros(seg.shape, np.uint8)
    mask[obj] = 128
    wanted = [j for j, n in names.items() if n in grasp_links]
    mask[obj & np.isin(link, wanted)] = 255
    return bgr, mask


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--out", required=True, help="output directory (created)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3, help="renders per training angle (default 3)")
    ap.add_argument("--random", type=int, default=4, help="random-set images per tool and size (default 4)")
    ap.add_argument("--tools", default="", help="comma-separated tool types (default all)")
    ap.add_argument("--splits", default="train,test,random",
                    help="comma-separated splits to render (default all; an image's seed does not depend on the others)")
    ap.add_argument("--renderer", default="egl", choices=["egl", "tiny"])
    ap.add_argument("--ik", default=DEFAULT_IK, help=f"pincer_ik binary (default {DEFAULT_IK})")
    a = ap.parse_args(argv)
    if a.repeats < 1 or a.random < 0:
        ap.error("--repeats must be >= 1 and --random >= 0")
    g = generate_objects()
    kinds = [k for k in a.tools.split(",") if k] or list(g.TOOLS)
    for k in kinds:
        if k not in g.TOOLS:
            ap.error(f"unknown tool '{k}' (known: {', '.join(g.TOOLS)})")
    splits = [s for s in a.splits.split(",") if s]
    if not splits or any(s not in ("train", "test", "random") for s in splits):
        ap.error(f"--splits takes train, test and random, got '{a.splits}'")
    jobs = [(k, s, "train", ang, r) for k in kinds for s in g.TOOL_SIZES for ang in TRAIN_ANGLES for r in range(a.repeats)]
    jobs += [(k, s, "test", ang, 0) for k in kinds for s in g.TOOL_SIZES for ang in TEST_ANGLES]
    jobs += [(k, s, "random", None, r) for k in kinds for s in g.TOOL_SIZES for r in range(a.random)]
    os.makedirs(a.out, exist_ok=True)
    ik = Ik(a.ik)
    scene = Scene(SceneConfig(renderer=a.renderer))
    gx, gy = scene.cfg.board_center
    t0, n = time.monotonic(), 0
    with open(os.path.join(a.out, "manifest.jsonl"), "w") as man:
        # an image's index (and so its seed) is its place among every split's jobs
        todo = [(i, job) for i, job in enumerate(jobs) if job[2] in splits]
        for done, (i, (kind, size, split, ang, rep)) in enumerate(todo):
            name = f"tool_{kind}_{size}"
            seed = a.seed * 1000003 + i
            rng = np.random.default_rng(seed)
            parts = object_parts(name)
            cx, cy = box_centre(parts)
            scene.cfg.exposure = float(rng.uniform(0.7, 1.4)) if split == "random" else 1.0
            if split == "random":
                x, y, yaw = inside_pose(scene, name, rng)
            else:
                yaw = math.radians(ang) + (math.radians(rng.uniform(-4, 4)) if split == "train" else 0.0)
                jit = rng.uniform(-0.005, 0.005, 2) if split == "train" else (0.0, 0.0)
                # the tool's box centre at the board centre (plus jitter), turned by the angle
                c, s_ = math.cos(yaw), math.sin(yaw)
                x, y = gx + jit[0] - (c * cx - s_ * cy), gy + jit[1] - (s_ * cx + c * cy)
            scene.reset(seed=seed, obj=name, pose=(x, y, yaw))
            lp, lq = link_frame(scene)
            centre = lp + mat(lq) @ np.array([cx, cy, 0.0]) - np.array(scene.cfg.base_xyz)
            joints = (hover_view(scene, ik, rng, centre[:2], CAMERA_HEIGHT, math.pi, None) if split == "random"
                      else look_from_above(scene, ik, (gx, gy), CAMERA_HEIGHT))
            if joints is None:
                print(f"image {i}: viewpoint unreachable, skipped", file=sys.stderr)
                continue
            bgr, mask = truth_mask(scene, set(g.tool_grasp_links(kind, size)))
            stem = f"{i:04d}"
            write_png(os.path.join(a.out, stem + ".png"), bgr)
            write_png_grey(os.path.join(a.out, stem + "_mask.png"), mask)
            man.write(json.dumps(dict(index=i, image=stem + ".png", mask=stem + "_mask.png", tool=kind, size=size, split=split,
                                      angle=ang, yaw=yaw, seed=seed, exposure=scene.cfg.exposure, height=CAMERA_HEIGHT,
                                      tool_px=int((mask > 0).sum()), grasp_px=int((mask == 255).sum()))) + "\n")
            n += 1
            if (done + 1) % 50 == 0 or done + 1 == len(todo):
                print(f"  {done + 1}/{len(todo)} images, {time.monotonic() - t0:.1f} s", file=sys.stderr)
    ik.close()
    scene.close()
    print(f"wrote {n} images to {a.out} in {time.monotonic() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
