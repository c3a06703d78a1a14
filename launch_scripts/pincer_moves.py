"""Arm moves for Pincer's scripts and tests: camera viewpoints by the Rust IK (`pincer_ik`) and the
JointTrajectory that takes the arm there."""
import json
import math
import os
import subprocess

import numpy as np

from pincer_launch import BIN, ROOT


def look_down(targets, yaw=math.pi / 2, tip=None):
    """IK for camera (or `tip` link) poses looking straight down: targets are (x, y, z) in base, `yaw` one value
    or one per target. Returns pincer_ik's answers: {"ok", "joints", "joint_names", ...} or {"ok": false, "error"}."""
    yaws = yaw if isinstance(yaw, (list, tuple)) else [yaw] * len(targets)
    cmd = [os.path.join(BIN, "pincer_ik"), "--urdf", os.path.join(ROOT, "urdf", "baxter_right_arm.urdf")]
    if tip:
        cmd += ["--tip", tip]
    out = subprocess.run(cmd, input="\n".join(json.dumps({"look_down": [float(v) for v in t], "yaw": float(y)}) for t, y in zip(targets, yaws)),
                         capture_output=True, text=True, timeout=30)
    if out.returncode != 0:
        raise RuntimeError(f"pincer_ik failed: {out.stderr.strip()}")
    return [json.loads(l) for l in out.stdout.splitlines()]


def trajectory(names, joints, seconds=2.0):
    """A one-point JointTrajectory reaching `joints` after `seconds`."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    tr = JointTrajectory(joint_names=list(names))
    pt = JointTrajectoryPoint(positions=[float(q) for q in joints])
    pt.time_from_start.sec = int(seconds)
    pt.time_from_start.nanosec = int(round((seconds - int(seconds)) * 1e9))
    tr.points = [pt]
    return tr


def reached(js, names, joints, tol=2e-3):
    """True when the latest JointState in the list `js` is within `tol` rad of `joints`."""
    if not js:
        return False
    q = dict(zip(js[-1].name, js[-1].position))
    return max(abs(q[n] - v) for n, v in zip(names, joints)) < tol


def drive_arm(s, a, b):
    """A Scene's arm joints from `a` to `b` in 0.75 s of linear steps, then 0.25 s to settle."""
    for i in range(181):
        s.set_arm_target(list(a + (b - a) * i / 180))
        s.step()
    for _ in range(60):
        s.step()


def scripted_lift(s, obj, x, y, obj_yaw, hand_yaw, force, tcp_h=0.011, off=(0.0, 0.0), tare=None):
    """grasp_exec's descent, close and lift without the graph: the object at (x, y), the gripper straight down
    onto (x, y) + `off` at hand yaw `hand_yaw`, closed with `force` N, lifted 9 cm. Returns (force after the
    lift, object rise in m). obj None: the scene as it is. `tare` (a list) gets the wrist's force magnitude at
    the pre-grasp, before the descent."""
    if obj is not None:
        s.reset(seed=0, obj=obj, pose=(x, y, obj_yaw))
    gx, gy, board_z = x + off[0], y + off[1], s.board_top_z - s.cfg.base_xyz[2]
    pre, down = look_down([(gx, gy, board_z + 0.10), (gx, gy, board_z + tcp_h)], yaw=hand_yaw, tip="right_gripper")
    if not (pre["ok"] and down["ok"]):
        raise RuntimeError(f"no IK for the lift at ({gx:.3f}, {gy:.3f}): {pre}, {down}")
    s.reset_arm(pre["joints"])
    for _ in range(120):
        s.step()
    if tare is not None:
        tare.append(float(np.linalg.norm(s.wrench()[0])))
    z0 = s.object_pose()[0][2]
    a, b = np.array(pre["joints"]), np.array(down["joints"])
    for path in ((a, b), (b, a)):   # 0.75 s down, close, 0.75 s up
        drive_arm(s, *path)
        if path[0] is a:
            s.set_gripper(0.0, force)
            for _ in range(120):
                s.step()
    return s.gripper_state()["force"], s.object_pose()[0][2] - z0
