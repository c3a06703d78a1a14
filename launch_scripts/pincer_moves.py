"""Arm moves for Pincer's scripts and tests: camera viewpoints by the Rust IK (`pincer_ik`) and the
JointTrajectory that takes the arm there."""
import json
import math
import os
import subprocess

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
