#!/usr/bin/env python3
"""Seeded synthetic images for the grasp-point classifier (issue 5), rendered from the hand camera.

Training objects (the Baxter project's): pencil, thick_pencil, eraser, martini_glass; each gets `--train`
images for training and `--test` held-out images. Never-trained objects: screwdriver, cylinder, stapler,
`--novel` images each, never used in training. Every image: a random pose on the board, the camera looking
straight down from a random height (`--min-height`..`--max-height` above the board), within 3 cm of the
object's centre, at a random yaw, with the simulator's light and sensor noise. Every image shows the object at
its real size unless `--size-spread S` > 0, which scales each training image's object (length by 1 +- S/2,
cross-section by 1-S..1+2S; held-out and never-trained images keep the real sizes). The default is 0: with
0.3 the leave-one-object-out grid search scored 89.42 % against 91.83 % (README, issue 5). With
`--upright-share S` that share of the martini glass's training and held-out images shows it standing on its
foot (a compact footprint) instead of lying; the default 0 is what the committed models use. Separately,
`--standing-train N` and `--standing-test M` (default 40 and 30) add N training and M held-out images of each
of those objects standing, after all the others (the other images and their seeds do not change): they train
and test the compact-footprint classifier (README, issue 5).

Written per image: `NNNN.png` (BGR render), `NNNN_mask.png` (0 elsewhere, 128 object, 255 grasp region) and
a line of `manifest.jsonl` (object, split, seed, camera height and intrinsics, pixel counts). The grasp
region comes from the object's geometry: each object pixel is back-projected with the rendered depth to the
surface point it shows, and that point is tested against the object's region in its own frame, given by one
rule from its geometry (`grasp_region` in urdf/generate_objects.py).

  python -m pincer_sim.grasp_dataset --out DIR [--seed 1] [--train 80] [--test 30] [--novel 40]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time

import numpy as np

from .perception_dataset import DEFAULT_IK, Ik, generate_objects, hover_view, inside_pose, link_frame, mat, object_parts
from .pngio import write_png, write_png_grey
from .scene import Scene, SceneConfig

TRAIN_OBJECTS = ("pencil", "thick_pencil", "eraser", "martini_glass")
NOVEL_OBJECTS = ("screwdriver", "cylinder", "stapler")
# training objects that also stand up (urdf/generate_objects.py builds the standing variant)
UPRIGHT = {"martini_glass": "martini_glass_upright"}


def stands(k, share):
    """Whether image k of an object is one of the `share` that stand up: spread evenly over k, no random draw
    (so the other images' poses do not change with the share)."""
    return math.floor((k + 1) * share + 1e-9) > math.floor(k * share + 1e-9)


def box_centre(parts):
    """Centre of the footprint box in the link frame (where the camera looks, so long objects fit)."""
    x0, x1, y0, y1 = generate_objects().footprint_box(parts)
    return (x0 + x1) / 2, (y0 + y1) / 2


def resized(obj, rng, tmpdir, length_range, width_range, tag):
    """A training object with its length scaled by one random factor and its cross-section by another (size
    randomisation: the classifier must not learn one pencil's proportions). Returns (urdf path, parts, scales).
    Each call writes its own file (`tag` in the name): pybullet caches a URDF by its path for the life of the
    client, so a file rewritten in place is loaded at the size it had the first time."""
    g = generate_objects()
    colour, friction, parts5 = g.OBJECTS[obj]
    sx, sw = rng.uniform(*length_range), rng.uniform(*width_range)
    scaled = []
    for name, shape, size, xyz, mass in parts5:
        size = (size[0] * sx, size[1] * sw, size[2] * sw) if shape == "box" else (size[0] * sw, size[1] * sw)
        scaled.append((name, shape, size, (xyz[0] * sx, xyz[1] * sw, xyz[2] * sw), mass))
    path = os.path.join(tmpdir, f"{obj}_{tag}.urdf")
    with open(path, "w") as f:
        f.write(g.build(obj, colour, friction, scaled))
    return path, [(shape, size, xyz) for _, shape, size, xyz, _ in scaled], (sx, sw)


def part_width(shape, size):
    return 2 * size[0] if shape == "cylinder" else size[1]


def grasp_pixels(region, parts, local):
    """Which surface points (3xN, link frame) lie in the region (`grasp_region`): within the band's x range or
    the disc, on a part narrower than the open gripper (the part a point lies on: the nearest box or cylinder)."""
    x, y, z = local
    if region[0] == "disc":
        _, cx, cy, r, *rest = region
        near = (x - cx) ** 2 + (y - cy) ** 2 <= r * r
        if not rest:  # the "inner60" rule: every part
            return near
        max_w = rest[0]
    else:
        _, x0, x1, max_w = region
        near = (x >= x0) & (x <= x1)
    dist = []
    for shape, size, xyz in parts:
        if shape == "cylinder":
            d = np.maximum(np.hypot(x - xyz[0], y - xyz[1]) - size[0], np.abs(z - xyz[2]) - size[1] / 2)
        else:
            d = np.max([np.abs(c - o) - s / 2 for c, o, s in zip((x, y, z), xyz, size)], axis=0)
        dist.append(d)
    part = np.argmin(np.array(dist), axis=0)
    narrow = np.array([part_width(sh, sz) <= max_w for sh, sz, _ in parts])
    return near & narrow[part]


def truth_mask(scene: Scene, region, parts):
    """The render and its mask: 128 where the object is seen, 255 where what is seen lies in `region`."""
    bgr, seg, z = scene.render(segmentation=True, depth=True)
    cam = scene.camera
    obj = seg == scene.object_id
    vs, us = np.nonzero(obj)
    zz = z[vs, us]
    pc = np.stack([(us - cam.cx) / cam.fx * zz, (vs - cam.cy) / cam.fy * zz, zz])
    cam_p, cam_r = scene.camera_pose()
    world = cam_r @ pc + cam_p[:, None]
    lp, lq = link_frame(scene)
    local = mat(lq).T @ (world - lp[:, None])
    mask = np.zeros(seg.shape, np.uint8)
    mask[obj] = 128
    g = grasp_pixels(region, parts, local)
    mask[vs[g], us[g]] = 255
    return bgr, mask


def check_rendered(scene: Scene, parts):
    """The body pybullet loaded has the parts the grasp region is computed from (the same shapes and sizes, in
    order); raises SystemExit otherwise, so labels can never describe another geometry than the render."""
    import pybullet as pb
    latest = {}  # with the EGL renderer the list keeps the shapes of removed bodies that had this id: the last per link is this body's
    for v in pb.getVisualShapeData(scene.object_id, physicsClientId=scene.client):
        latest[v[1]] = (v[2], v[3])
    got = [latest.get(k) for k in range(-1, pb.getNumJoints(scene.object_id, physicsClientId=scene.client))]
    want = [(pb.GEOM_CYLINDER, (size[1], size[0])) if shape == "cylinder" else (pb.GEOM_BOX, tuple(size)) for shape, size, _ in parts]
    if len(got) != len(want) or any(g is None or g[0] != w[0] or not np.allclose(g[1][:len(w[1])], w[1], atol=1e-6) for g, w in zip(got, want)):
        raise SystemExit(f"the rendered {scene.object_name} is not the object the labels describe: pybullet loaded {got}, "
                         f"the parts are {want}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--out", required=True, help="output directory (created)")
    ap.add_argument("--seed", type=int, default=1, help="base seed (default 1)")
    ap.add_argument("--train", type=int, default=80, help="training images per training object (default 80)")
    ap.add_argument("--test", type=int, default=30, help="held-out images per training object (default 30)")
    ap.add_argument("--novel", type=int, default=40, help="images per never-trained object (default 40)")
    ap.add_argument("--objects", default=",".join(TRAIN_OBJECTS), help="training objects, comma-separated")
    ap.add_argument("--novel-objects", default=",".join(NOVEL_OBJECTS), help="never-trained objects, comma-separated")
    ap.add_argument("--min-height", type=float, default=0.25, help="camera height above the board, m (default 0.25)")
    ap.add_argument("--max-height", type=float, default=0.40, help="(default 0.40)")
    ap.add_argument("--size-spread", type=float, default=0.0,
                    help="training images only: length scaled by 1 +- spread/2, cross-section by 1-spread..1+2 spread (default 0: real sizes)")
    ap.add_argument("--upright-share", type=float, default=0.0,
                    help=f"share of the training and held-out images of {', '.join(UPRIGHT)} standing up instead of lying (default 0)")
    ap.add_argument("--standing-train", type=int, default=40,
                    help=f"extra training images of {', '.join(UPRIGHT)} standing, for the compact-footprint classifier (default 40)")
    ap.add_argument("--standing-test", type=int, default=30, help="extra held-out images of it standing (default 30)")
    ap.add_argument("--renderer", default="egl", choices=["egl", "tiny"])
    ap.add_argument("--ik", default=DEFAULT_IK, help=f"pincer_ik binary (default {DEFAULT_IK})")
    a = ap.parse_args(argv)
    if min(a.train, a.test, a.novel, a.standing_train, a.standing_test) < 0:
        ap.error("image counts must be >= 0")
    if not 0.1 <= a.min_height <= a.max_height <= 0.6:
        ap.error("need 0.1 <= --min-height <= --max-height <= 0.6")
    if not 0 <= a.upright_share <= 1:
        ap.error("--upright-share must be in 0..1")
    if a.upright_share > 0 and a.size_spread > 0:
        ap.error("--upright-share needs --size-spread 0 (a standing object's long axis is vertical)")
    g = generate_objects()
    train_objs = [o for o in a.objects.split(",") if o]
    novel_objs = [o for o in a.novel_objects.split(",") if o]
    for o in train_objs + novel_objs:
        if o not in g.OBJECTS:
            ap.error(f"unknown object '{o}' (known: {', '.join(sorted(g.OBJECTS))})")
    jobs = [(o, "train", k, False) for o in train_objs for k in range(a.train)]
    jobs += [(o, "test", k, False) for o in train_objs for k in range(a.test)]
    jobs += [(o, "novel", k, False) for o in novel_objs for k in range(a.novel)]
    # the standing images come last, numbered on from each split's own (their seeds differ from all others')
    jobs += [(o, "train", a.train + k, True) for o in train_objs if o in UPRIGHT for k in range(a.standing_train)]
    jobs += [(o, "test", a.test + k, True) for o in train_objs if o in UPRIGHT for k in range(a.standing_test)]
    os.makedirs(a.out, exist_ok=True)
    ik = Ik(a.ik)
    tmp = tempfile.TemporaryDirectory(prefix="pincer_grasp_")
    scene = Scene(SceneConfig(renderer=a.renderer))
    t0 = time.monotonic()
    n = 0
    split_code = {"train": 0, "test": 1, "novel": 2}
    with open(os.path.join(a.out, "manifest.jsonl"), "w") as man:
        for i, (obj, split, k, standing) in enumerate(jobs):
            seed = a.seed * 1000003 + split_code[split] * 100003 + (train_objs + novel_objs).index(obj) * 10007 + k
            rng = np.random.default_rng(seed)
            urdf, parts, scale = obj, object_parts(obj), (1.0, 1.0)
            if standing or (obj in UPRIGHT and split != "novel" and stands(k, a.upright_share)):
                urdf = UPRIGHT[obj]
                parts = object_parts(urdf)
            if split == "train" and a.size_spread > 0 and not standing:
                urdf, parts, scale = resized(obj, rng, tmp.name, (1 - a.size_spread / 2, 1 + a.size_spread / 2),
                                             (1 - a.size_spread, 1 + 2 * a.size_spread), i)
            scene.reset(seed=seed, obj=urdf, pose=inside_pose(scene, obj, rng, parts=parts))
            check_rendered(scene, parts)
            lp, lq = link_frame(scene)
            centre = lp + mat(lq) @ np.array([*box_centre(parts), 0.0]) - np.array(scene.cfg.base_xyz)
            h = float(rng.uniform(a.min_height, a.max_height))
            joints = hover_view(scene, ik, rng, centre[:2], h, math.pi, None)
            if joints is None:
                print(f"image {i}: viewpoint unreachable, skipped", file=sys.stderr)
                continue
            region = g.grasp_region(parts)
            bgr, mask = truth_mask(scene, region, parts)
            name = f"{i:04d}"
            write_png(os.path.join(a.out, name + ".png"), bgr)
            write_png_grey(os.path.join(a.out, name + "_mask.png"), mask)
            cam = scene.camera
            man.write(json.dumps(dict(index=i, image=name + ".png", mask=name + "_mask.png", object=obj, split=split,
                                      seed=seed, height=h, scale=scale, urdf=urdf, region=list(region), camera=dict(fx=cam.fx, fy=cam.fy, cx=cam.cx, cy=cam.cy,
                                                                       width=cam.width, height=cam.height),
                                      object_px=int((mask > 0).sum()), grasp_px=int((mask == 255).sum()))) + "\n")
            n += 1
            if (i + 1) % 50 == 0 or i + 1 == len(jobs):
                print(f"  {i + 1}/{len(jobs)} images, {time.monotonic() - t0:.1f} s", file=sys.stderr)
    ik.close()
    scene.close()
    tmp.cleanup()
    print(f"wrote {n} images to {a.out} in {time.monotonic() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
