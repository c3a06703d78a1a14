#!/usr/bin/env python3
"""Seeded perception scenes with ground truth, for pincer_perception_eval and the perception tests.

Each scene: an object (cycling through the built-in ones) at a random pose on the board, a marker plate
on every other scene, and the hand camera looking straight down from a hover viewpoint near the object
(placed by the Rust IK, `pincer_ik`). Written per scene: `NNNN.png` (BGR render) and one line of
`manifest.jsonl` with the camera intrinsics, the arm joints, the camera pose and the truth:
footprint centroid (3D and projected), long-axis yaw, top height, marker pose in the optical frame. Each
regular scene also has `NNNN_shift_u.png` and `NNNN_shift_v.png`, the same scene with the camera moved
sideways along its image u and v (`parallax_views` in the manifest: joints and camera pose), for the object's
height from motion parallax.

Special scenes (`--special`) exercise the defined bad-input results: no board in view, no object,
several blobs, object across the board edge, and changed light levels; each carries `expect_status`.

  python -m pincer_sim.perception_dataset --out DIR [--scenes 100] [--seed 1] [--special]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import pybullet as pb

from .pngio import write_png
from .scene import ARM_JOINTS, BUILTIN_OBJECTS, REPO, Scene, SceneConfig, object_urdf

DEFAULT_IK = os.path.join(os.environ.get("CARGO_TARGET_DIR", os.path.expanduser("~/.cache/pincer/target")), "release", "pincer_ik")
STATUS = {"ok": 0, "no_board": 1, "no_object": 2, "several_blobs": 3, "touches_edge": 4}


def generate_objects():
    """urdf/generate_objects.py as a module: the source of the object URDFs, their parts and grasp rules."""
    sys.path.insert(0, os.path.join(REPO, "urdf"))
    try:
        import generate_objects as g
    finally:
        sys.path.pop(0)
    return g


def object_parts(name: str):
    """[(shape, size, xyz)] of a built-in object, from urdf/generate_objects.py (the source of the URDFs)."""
    _, _, parts = generate_objects().OBJECTS[name]
    return [(shape, size, xyz) for _, shape, size, xyz, _ in parts]


def footprint(parts, marker_side=None, marker_xy=(0.0, 0.0), res=0.0005):
    """Top view of the parts (object frame): area centroid (x, y), top height, extents along x/y.
    The marker plate (a square of `marker_side` centred at `marker_xy`) is included when given."""
    mx, my = marker_xy
    xs, ys = [], []
    for shape, size, xyz in parts:
        r = (size[0], size[0]) if shape == "cylinder" else (size[0] / 2, size[1] / 2)
        xs += [xyz[0] - r[0], xyz[0] + r[0]]
        ys += [xyz[1] - r[1], xyz[1] + r[1]]
    if marker_side:
        xs += [mx - marker_side / 2, mx + marker_side / 2]
        ys += [my - marker_side / 2, my + marker_side / 2]
    gx = np.arange(min(xs), max(xs) + res, res)
    gy = np.arange(min(ys), max(ys) + res, res)
    X, Y = np.meshgrid(gx, gy)
    m = np.zeros_like(X, dtype=bool)
    top = 0.0
    for shape, size, xyz in parts:
        if shape == "cylinder":
            m |= (X - xyz[0]) ** 2 + (Y - xyz[1]) ** 2 <= size[0] ** 2
            top = max(top, xyz[2] + size[1] / 2)
        else:
            m |= (abs(X - xyz[0]) <= size[0] / 2) & (abs(Y - xyz[1]) <= size[1] / 2)
            top = max(top, xyz[2] + size[2] / 2)
    if marker_side:
        m |= (abs(X - mx) <= marker_side / 2) & (abs(Y - my) <= marker_side / 2)
    return dict(cx=float(X[m].mean()), cy=float(Y[m].mean()), top=top,
                extent_x=float(max(xs) - min(xs)), extent_y=float(max(ys) - min(ys)))


class Ik:
    """pincer_ik as a line-oriented subprocess: one process for the whole dataset."""

    def __init__(self, binary: str):
        if not os.path.isfile(binary):
            raise SystemExit(f"pincer_ik not found at {binary}: build with `cargo build --release -p motion`")
        self.p = subprocess.Popen([binary, "--urdf", os.path.join(REPO, "urdf", "baxter_right_arm.urdf")],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)

    def look_down(self, xyz, yaw, seed=None):
        req = {"look_down": list(map(float, xyz)), "yaw": float(yaw)}
        if seed is not None:
            req["seed"] = list(map(float, seed))
        self.p.stdin.write(json.dumps(req) + "\n")
        self.p.stdin.flush()
        return json.loads(self.p.stdout.readline())

    def close(self):
        self.p.stdin.close()
        self.p.wait(timeout=10)


def quat_yaw(q):
    return pb.getEulerFromQuaternion(q)[2]


def mat(q):
    return np.array(pb.getMatrixFromQuaternion(q)).reshape(3, 3)


def truth_from_com_pose(obj: str, com_base, quat, with_marker: bool, marker_side: float = 0.030):
    """Truth for a built-in object from the pose sim_bridge reports (/sim/reset's answer, the ground-truth
    topic: its base link's centre of mass, here in the base frame): the footprint centre on the top face,
    the marker plate's centre (over the centre of mass, on the top face), the rotation and the footprint."""
    r = mat(quat)
    parts = object_parts(obj)
    inertial = np.array(parts[0][2])  # generate_objects.py puts the base link's inertial origin at its first part's centre
    link = np.asarray(com_base, dtype=float) - r @ inertial
    fp = footprint(parts, marker_side * 8 / 6 if with_marker else None, tuple(inertial[:2]))
    return dict(top_centre=link + r @ np.array([fp["cx"], fp["cy"], fp["top"]]),
                marker=link + r @ np.array([inertial[0], inertial[1], fp["top"]]), rotation=r, footprint=fp)


def link_frame(scene: Scene):
    """World pose of the object's URDF link frame (pybullet reports the base's centre of mass instead)."""
    com_p, com_q = scene.object_pose()
    info = pb.getDynamicsInfo(scene.object_id, -1, physicsClientId=scene.client)
    ip, iq = pb.invertTransform(info[3], info[4])
    p, q = pb.multiplyTransforms(com_p.tolist(), com_q.tolist(), ip, iq)
    return np.array(p), np.array(q)


def record(scene: Scene, idx, seed, obj, with_marker, marker_id, joints, extra=None, silhouette=True):
    """Truth for the current state: everything in the base frame (camera pose, object) plus pixels."""
    base = np.array(scene.cfg.base_xyz)
    cam_p, cam_r = scene.camera_pose()
    cam = scene.camera
    rec = dict(index=idx, seed=seed, object=obj, with_marker=with_marker, marker_id=marker_id if with_marker else -1,
               joints=dict(zip(ARM_JOINTS, map(float, joints))),
               camera=dict(fx=cam.fx, fy=cam.fy, cx=cam.cx, cy=cam.cy, width=cam.width, height=cam.height),
               camera_position_base=(cam_p - base).tolist(), camera_rotation_base=cam_r.tolist(),
               board_top_z_base=float(scene.board_top_z - base[2]),
               exposure=scene.cfg.exposure)
    if scene.object_id is not None and obj in BUILTIN_OBJECTS:
        pos, orn = link_frame(scene)
        r = mat(orn)
        marker_xy = (0.0, 0.0)
        if with_marker:  # the plate sits over the base link's centre of mass, not the link origin
            mpos = scene.marker_pose()[0]
            marker_xy = tuple((r.T @ (mpos - pos))[:2])
        fp = footprint(object_parts(obj), scene.cfg.marker_side * 8 / 6 if with_marker else None, marker_xy)
        local_mid = np.array([fp["cx"], fp["cy"], fp["top"] / 2])
        local_top = np.array([fp["cx"], fp["cy"], fp["top"]])
        mid, top = pos + r @ local_mid, pos + r @ local_top
        px = scene.project(mid)
        top_px = scene.project(top)
        long_x = fp["extent_x"] >= fp["extent_y"]
        ratio = max(fp["extent_x"], fp["extent_y"]) / max(1e-9, min(fp["extent_x"], fp["extent_y"]))
        yaw = quat_yaw(orn) + (0.0 if long_x else math.pi / 2)
        # the object's true image: pixels where the renderer drew the object (or its marker plate)
        us = vs = np.zeros(0)
        if silhouette:
            _, seg = scene.render(segmentation=True)
            ids = [scene.object_id] + ([scene.marker_body] if with_marker else [])
            vs, us = np.nonzero(np.isin(seg, ids))
        sil = [float(us.mean()), float(vs.mean())] if len(us) else None
        if len(us) and (us.min() <= 0 or vs.min() <= 0 or us.max() >= cam.width - 1 or vs.max() >= cam.height - 1):
            rec["expect_status"] = "touches_edge"  # the view could not hold the whole object (workspace limit)
        rec["truth"] = dict(centroid_mid_base=(mid - base).tolist(), centroid_top_base=(top - base).tolist(),
                            centroid_px=sil, silhouette_area_px=int(len(us)),
                            centroid_mid_px=list(px) if px else None, centroid_top_px=list(top_px) if top_px else None, yaw=float(math.remainder(yaw, math.pi)),
                            elongated=bool(ratio >= 1.4 and obj != "cylinder"), aspect=ratio,
                            object_position_base=(pos - base).tolist(), object_quaternion=list(orn), top_height=fp["top"])
    mp = scene.marker_pose()
    if mp is not None:
        mpos, morn = mp
        pc = cam_r.T @ (mpos - cam_p)
        rc = cam_r.T @ mat(morn)
        rec["truth"]["marker"] = dict(position_optical=pc.tolist(), normal_optical=rc[:, 2].tolist(),
                                      distance=float(np.linalg.norm(pc)), side=scene.cfg.marker_side)
    for k, v in (extra or {}).items():
        rec.setdefault(k, v)
    return rec


def inside_pose(scene: Scene, obj: str, rng, clearance=0.012, parts=None):
    """A random (x, y, yaw) whose whole footprint lies on the board with `clearance` to spare (regular scenes;
    objects across the edge are a special scene of their own). `parts` overrides the built-in object's."""
    parts = parts or object_parts(obj)
    xs = [xyz[0] + sx * (size[0] if shape == "cylinder" else size[0] / 2) for shape, size, xyz in parts for sx in (-1, 1)]
    ys = [xyz[1] + sy * (size[0] if shape == "cylinder" else size[1] / 2) for shape, size, xyz in parts for sy in (-1, 1)]
    corners = [(x, y) for x in (min(xs), max(xs)) for y in (min(ys), max(ys))]
    gx, gy = scene.cfg.board_center
    hx, hy = scene.cfg.board_size[0] / 2 - clearance, scene.cfg.board_size[1] / 2 - clearance
    for _ in range(200):
        x, y, yaw = scene.random_board_pose(rng)
        c, s_ = math.cos(yaw), math.sin(yaw)
        if all(abs(x + c * px - s_ * py - gx) <= hx and abs(y + s_ * px + c * py - gy) <= hy for px, py in corners):
            return x, y, yaw
    raise SystemExit(f"no pose keeps {obj} on the board")


def hover_view(scene, ik, rng, xy_base, height_above_board, yaw_spread, long_axis_yaw=None):
    """Camera looking straight down from `height_above_board`, within 3 cm of `xy_base`. With `long_axis_yaw`
    the image's long side (u) is turned along the object's long axis (as an approach does so a long object
    fits the view at 20 cm), otherwise the start view's yaw; both spread by `yaw_spread`."""
    z = scene.board_top_z - scene.cfg.base_xyz[2] + height_above_board
    target = (xy_base[0] + rng.uniform(-0.03, 0.03), xy_base[1] + rng.uniform(-0.03, 0.03), z)
    centre = math.pi / 2 if long_axis_yaw is None else long_axis_yaw
    yaw = centre + rng.uniform(-yaw_spread, yaw_spread)
    sol = {"ok": False}
    for turn in (0.0, math.pi):  # the camera's yaw and its half-turn see the same
        sol = ik.look_down(target, yaw + turn, seed=scene.cfg.start_joints)
        if sol["ok"]:
            break
    if not sol["ok"]:  # near the edge of the workspace: the start view's yaw, straight above
        sol = ik.look_down((xy_base[0], xy_base[1], z), math.pi / 2, seed=scene.cfg.start_joints)
    if not sol["ok"]:
        return None
    return teleport_arm(scene, sol["joints"])


def parallax_view(scene, ik, rec, shift, axis):
    """A second view of a regular scene for the height from parallax: the camera moved `shift` m along its
    image `axis` ("u": its x, "v": its y), its height and orientation kept, towards the object, as grasp_exec
    moves it (away from it when the object would then leave the view). Teleports the arm there; returns the
    view's joints and camera pose in base, or None."""
    t = rec.get("truth") or {}
    if not t.get("centroid_px"):
        return None
    r = np.array(rec["camera_rotation_base"])
    p = np.array(rec["camera_position_base"])
    i = 0 if axis == "u" else 1
    side = 1.0 if t["centroid_px"][i] >= rec["camera"]["cx" if i == 0 else "cy"] else -1.0
    for direction in (-side, side):
        target = p - r[:, i] * direction * shift
        sol = ik.look_down(tuple(target), math.atan2(r[1, 0], r[0, 0]), seed=[rec["joints"][j] for j in ARM_JOINTS])
        if not sol["ok"]:
            continue
        joints = teleport_arm(scene, sol["joints"])
        _, seg = scene.render(segmentation=True)
        vs, us = np.nonzero(seg == scene.object_id)
        h, w = seg.shape
        if len(us) and us.min() > 8 and vs.min() > 8 and us.max() < w - 9 and vs.max() < h - 9:
            break
    else:
        return None
    base = np.array(scene.cfg.base_xyz)
    cam_p, cam_r = scene.camera_pose()
    return dict(joints=dict(zip(ARM_JOINTS, map(float, joints))), camera_position_base=(cam_p - base).tolist(),
                camera_rotation_base=cam_r.tolist(), shift=shift)


def teleport_arm(scene, joints):
    """Puts the arm at `joints` (a few steps to settle the gripper, then exactly there again: the camera must be
    where the IK put it). Returns the joints."""
    scene.reset_arm(joints)
    for _ in range(3):
        scene.step()
    scene.reset_arm(joints)
    return joints


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--out", required=True, help="output directory (created)")
    ap.add_argument("--scenes", type=int, default=100, help="regular scenes (default 100)")
    ap.add_argument("--seed", type=int, default=1, help="base seed (default 1)")
    ap.add_argument("--special", action="store_true", help="also write the bad-input scenes")
    ap.add_argument("--renderer", default="egl", choices=["egl", "tiny"])
    ap.add_argument("--parallax-shift", type=float, default=0.06,
                    help="each regular scene also seen with the camera moved this far sideways, m (0: not)")
    ap.add_argument("--ik", default=DEFAULT_IK, help=f"pincer_ik binary (default {DEFAULT_IK})")
    a = ap.parse_args(argv)
    if a.scenes < 0:
        ap.error("--scenes must be >= 0")
    os.makedirs(a.out, exist_ok=True)
    ik = Ik(a.ik)
    scene = Scene(SceneConfig(renderer=a.renderer))
    t0 = time.monotonic()
    n = 0
    with open(os.path.join(a.out, "manifest.jsonl"), "w") as man:
        def write(rec, image=None):
            nonlocal n
            name = f"{rec['index']:04d}.png"
            write_png(os.path.join(a.out, name), scene.render() if image is None else image)
            rec["image"] = name
            man.write(json.dumps(rec) + "\n")
            n += 1

        for i in range(a.scenes):
            seed = a.seed * 100000 + i
            rng = np.random.default_rng(seed)
            obj = BUILTIN_OBJECTS[i % len(BUILTIN_OBJECTS)]
            with_marker = (i // len(BUILTIN_OBJECTS)) % 2 == 1
            marker_id = int(rng.integers(0, 10))
            scene.reset(seed=seed, obj=obj, with_marker=with_marker, marker_id=marker_id, pose=inside_pose(scene, obj, rng))
            # look at the object's footprint centre (where an approach leaves the camera), not its link origin
            xy = np.array(record(scene, i, seed, obj, with_marker, marker_id, scene.joint_positions(), silhouette=False)["truth"]["centroid_mid_base"][:2])
            if with_marker:
                # hover 20 cm above the marker, as the approach leaves the camera
                h = scene.marker_pose()[0][2] - scene.board_top_z + 0.20
            else:
                h = rng.uniform(0.22, 0.36)
            yaw = pb.getEulerFromQuaternion(scene.object_pose()[1])[2] if obj != "cylinder" else None
            spread = 30 if yaw is None else (10 if with_marker else 25)
            joints = hover_view(scene, ik, rng, xy, h, math.radians(spread), yaw)
            if joints is None:
                print(f"scene {i}: viewpoint unreachable, skipped", file=sys.stderr)
                continue
            rec = record(scene, i, seed, obj, with_marker, marker_id, joints, dict(kind="regular"))
            rec.setdefault("expect_status", "ok")
            if rec.get("truth"):
                rec["truth"]["height"] = scene.object_top_height()
            image = scene.render()
            rec["parallax_views"] = {}
            for axis in ("u", "v") if a.parallax_shift > 0 else ():
                view = parallax_view(scene, ik, rec, a.parallax_shift, axis)
                if view:
                    view["image"] = f"{i:04d}_shift_{axis}.png"
                    write_png(os.path.join(a.out, view["image"]), scene.render())
                    rec["parallax_views"][axis] = view
            write(rec, image)
            if (i + 1) % 20 == 0:
                print(f"  {i + 1}/{a.scenes} scenes, {time.monotonic() - t0:.1f} s", file=sys.stderr)

        if a.special:
            base_idx = 9000
            rng = np.random.default_rng(a.seed)
            gx, gy = scene.cfg.board_center
            hy = scene.cfg.board_size[1] / 2
            # 1. no object on the board
            scene.reset(seed=1, obj="box")
            scene.remove_objects()
            j = hover_view(scene, ik, rng, (gx, gy), 0.30, 0.0)
            write(record(scene, base_idx, 1, "none", False, 0, j, dict(kind="no_object", expect_status="no_object")))
            # 2. no board in view: camera over the table beside the board
            scene.reset(seed=2, obj="box", pose=(gx, gy, 0.0))
            j = hover_view(scene, ik, rng, (gx, gy + hy + 0.14), 0.12, 0.0)
            write(record(scene, base_idx + 1, 2, "box", False, 0, j, dict(kind="no_board", expect_status="no_board")))
            # 3. several blobs: a second object next to the first
            scene.reset(seed=3, obj="box", pose=(gx - 0.04, gy, 0.3))
            extra = pb.loadURDF(object_urdf("cylinder"), basePosition=[scene.cfg.base_xyz[0] + gx + 0.05,
                                scene.cfg.base_xyz[1] + gy + 0.05, scene.board_top_z + 0.001], physicsClientId=scene.client)
            for _ in range(60):
                scene.step()
            j = hover_view(scene, ik, rng, (gx, gy), 0.33, 0.0)
            write(record(scene, base_idx + 2, 3, "box", False, 0, j, dict(kind="several_blobs", expect_status="several_blobs")))
            pb.removeBody(extra, physicsClientId=scene.client)
            # 4. object across the board's side edge (part of it on the table)
            scene.reset(seed=4, obj="stapler", pose=(gx, gy + hy, math.pi / 2))
            j = hover_view(scene, ik, rng, (gx, gy + hy), 0.30, 0.0)
            write(record(scene, base_idx + 3, 4, "stapler", False, 0, j, dict(kind="board_edge", expect_status="touches_edge")))
            # 5-6. light level halved and raised by 60 %: the object is still found where it is
            for k, exposure in enumerate((0.5, 1.6)):
                scene.cfg.exposure = exposure
                scene.reset(seed=5 + k, obj="box")
                pos, _ = scene.object_pose()
                j = hover_view(scene, ik, rng, pos[:2] - np.array(scene.cfg.base_xyz[:2]), 0.30, 0.0)
                write(record(scene, base_idx + 4 + k, 5 + k, "box", False, 0, j, dict(kind=f"light_{exposure}", expect_status="ok")))
            scene.cfg.exposure = 1.0
    ik.close()
    scene.close()
    print(f"wrote {n} scenes to {a.out} in {time.monotonic() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
