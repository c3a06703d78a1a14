#!/usr/bin/env python3
"""Writes urdf/baxter_right_arm.urdf: a Baxter-style right arm for Pincer.

Kinematics (joint origins, axes, limits) are Baxter's published values (baxter_description);
geometry is simple primitives so pybullet's tiny renderer stays fast. The gripper is an
electric parallel gripper with two prismatic fingers (0..27.5 mm each, 55 mm total stroke,
fingertip gap 1..56 mm). The hand camera looks along the hand's z axis, offset 70 mm along
the hand's x axis so the fingers stay out of its view.

Run `python3 urdf/generate_baxter.py` after editing; a test checks the committed file is current.
"""
import math
import os
import sys

HALF_PI = math.pi / 2

# (name, parent link, child link, xyz, rpy, lower, upper, effort, velocity) from baxter_description
ARM_JOINTS = [
    ("right_s0", "right_arm_mount", "right_upper_shoulder", (0.055695, 0, 0.011038), (0, 0, 0), -1.70167993878, 1.70167993878, 50.0, 1.5),
    ("right_s1", "right_upper_shoulder", "right_lower_shoulder", (0.069, 0, 0.27035), (-HALF_PI, 0, 0), -2.147, 1.047, 100.0, 1.5),
    ("right_e0", "right_lower_shoulder", "right_upper_elbow", (0.102, 0, 0), (HALF_PI, 0, HALF_PI), -3.05417993878, 3.05417993878, 50.0, 1.5),
    ("right_e1", "right_upper_elbow", "right_lower_elbow", (0.069, 0, 0.26242), (-HALF_PI, -HALF_PI, 0), -0.05, 2.618, 50.0, 1.5),
    ("right_w0", "right_lower_elbow", "right_upper_forearm", (0.10359, 0, 0), (HALF_PI, 0, HALF_PI), -3.059, 3.059, 15.0, 4.0),
    ("right_w1", "right_upper_forearm", "right_lower_forearm", (0.01, 0, 0.2707), (-HALF_PI, -HALF_PI, 0), -1.57079632679, 2.094, 15.0, 4.0),
    ("right_w2", "right_lower_forearm", "right_wrist", (0.115975, 0, 0), (HALF_PI, 0, HALF_PI), -3.059, 3.059, 15.0, 4.0),
]

# link: (mass kg, radius m, segment end point in the link frame) -> a cylinder from the origin to the end
ARM_LINKS = {
    "right_upper_shoulder": (5.7, 0.065, (0, 0, 0.27035)),
    "right_lower_shoulder": (3.2, 0.06, (0.102, 0, 0)),
    "right_upper_elbow": (4.3, 0.055, (0, 0, 0.26242)),
    "right_lower_elbow": (2.1, 0.05, (0.10359, 0, 0)),
    "right_upper_forearm": (2.6, 0.045, (0, 0, 0.2707)),
    "right_lower_forearm": (1.5, 0.04, (0.115975, 0, 0)),
    "right_wrist": (0.35, 0.035, (0, 0, 0.09)),
}

FINGER_STROKE = 0.0275     # each finger, metres
FINGER_INNER_GAP = 0.0005  # inner face offset from the centre line when closed
FINGER_SIZE = (0.022, 0.010, 0.090)  # x (depth), y (thickness), z (length)
GRIPPER_BASE_Z = 0.030     # fingers hang from here (hand frame)
GRIPPER_TCP_Z = 0.110      # right_gripper: between the fingertip pads
CAMERA_XYZ = (0.070, 0.0, 0.015)


def fmt(v):
    return " ".join(f"{x:.9g}" for x in v)


def inertial(mass, ixx, iyy, izz, xyz=(0, 0, 0)):
    return (f'    <inertial>\n      <origin xyz="{fmt(xyz)}" rpy="0 0 0"/>\n      <mass value="{mass}"/>\n'
            f'      <inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" izz="{izz:.6g}"/>\n    </inertial>\n')


def geometry_block(kind, geom, xyz, rpy, material=None):
    mat = f'\n      <material name="{material}"/>' if material and kind == "visual" else ""
    return (f'    <{kind}>\n      <origin xyz="{fmt(xyz)}" rpy="{fmt(rpy)}"/>\n'
            f'      <geometry>{geom}</geometry>{mat}\n    </{kind}>\n')


def cylinder_link(name, mass, radius, end, material):
    length = math.sqrt(sum(c * c for c in end))
    mid = tuple(c / 2 for c in end)
    # cylinders are along z; rotate to the segment direction (segments are along x or z here)
    rpy = (0, HALF_PI, 0) if abs(end[0]) > abs(end[2]) else (0, 0, 0)
    geom = f'<cylinder radius="{radius}" length="{length:.6g}"/>'
    i_axial = 0.5 * mass * radius ** 2
    i_trans = mass * (3 * radius ** 2 + length ** 2) / 12
    ixx, iyy, izz = (i_axial, i_trans, i_trans) if rpy[1] else (i_trans, i_trans, i_axial)
    return (f'  <link name="{name}">\n' + inertial(mass, ixx, iyy, izz, mid)
            + geometry_block("visual", geom, mid, rpy, material)
            + geometry_block("collision", geom, mid, rpy) + '  </link>\n')


def box_link(name, mass, size, xyz, material, collide=True):
    geom = f'<box size="{fmt(size)}"/>'
    sx, sy, sz = size
    s = (f'  <link name="{name}">\n'
         + inertial(mass, mass * (sy * sy + sz * sz) / 12, mass * (sx * sx + sz * sz) / 12, mass * (sx * sx + sy * sy) / 12, xyz)
         + geometry_block("visual", geom, xyz, (0, 0, 0), material))
    if collide:
        s += geometry_block("collision", geom, xyz, (0, 0, 0))
    return s + '  </link>\n'


def frame_link(name):
    """A massless frame in ROS terms; pybullet wants an inertial, so give it a negligible one."""
    return f'  <link name="{name}">\n' + inertial(0.001, 1e-7, 1e-7, 1e-7) + '  </link>\n'


def fixed_joint(name, parent, child, xyz, rpy=(0, 0, 0)):
    return (f'  <joint name="{name}" type="fixed">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
            f'    <origin xyz="{fmt(xyz)}" rpy="{fmt(rpy)}"/>\n  </joint>\n')


def rot_to_rpy(r):
    """URDF rpy (fixed-axis x, then y, then z) of a 3x3 rotation matrix (row lists)."""
    pitch = math.asin(max(-1.0, min(1.0, -r[2][0])))
    roll = math.atan2(r[2][1], r[2][2])
    yaw = math.atan2(r[1][0], r[0][0])
    return (roll, pitch, yaw)


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def rpy_to_rot(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    return [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr]]


def camera_rpys():
    """Optical frame (z forward, x right, y down) in the hand frame: z = hand z, x = hand y, y = -hand x.
    The camera body frame (x forward, y left, z up) relates to it by the usual rpy (-pi/2, 0, -pi/2)."""
    r_hand_optical = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # columns: optical x, y, z in hand coordinates
    r_body_optical = rpy_to_rot(-HALF_PI, 0, -HALF_PI)
    r_optical_body = [list(row) for row in zip(*r_body_optical)]
    r_hand_body = matmul(r_hand_optical, r_optical_body)
    return rot_to_rpy(r_hand_body), (-HALF_PI, 0, -HALF_PI)


def build():
    out = ['<?xml version="1.0"?>\n',
           '<!-- Generated by urdf/generate_baxter.py; edit that file, not this one. -->\n',
           '<robot name="pincer_baxter">\n',
           '  <material name="grey"><color rgba="0.55 0.55 0.58 1"/></material>\n',
           '  <material name="red"><color rgba="0.65 0.08 0.08 1"/></material>\n',
           '  <material name="black"><color rgba="0.08 0.08 0.08 1"/></material>\n',
           '  <material name="silver"><color rgba="0.8 0.8 0.82 1"/></material>\n']
    out.append(box_link("base", 30.0, (0.30, 0.30, 0.20), (0, 0, -0.10), "black", collide=False))
    out.append(box_link("torso", 20.0, (0.25, 0.30, 0.50), (-0.05, 0, 0.20), "red", collide=False))
    out.append(fixed_joint("torso_t0", "base", "torso", (0, 0, 0)))
    out.append(frame_link("right_arm_mount"))
    out.append(fixed_joint("right_torso_arm_mount", "torso", "right_arm_mount", (0.024645, -0.219645, 0.118588), (0, 0, -0.7854)))
    for i, (name, parent, child, xyz, rpy, lo, hi, effort, vel) in enumerate(ARM_JOINTS):
        mass, radius, end = ARM_LINKS[child]
        out.append(cylinder_link(child, mass, radius, end, "red" if i % 2 == 0 else "grey"))
        out.append(f'  <joint name="{name}" type="revolute">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
                   f'    <origin xyz="{fmt(xyz)}" rpy="{fmt(rpy)}"/>\n    <axis xyz="0 0 1"/>\n'
                   f'    <limit lower="{lo}" upper="{hi}" effort="{effort}" velocity="{vel}"/>\n'
                   f'    <dynamics damping="0.5" friction="0.0"/>\n  </joint>\n')
    # hand: the gripper base plate carries the fingers
    out.append(box_link("right_hand", 0.4, (0.05, 0.12, GRIPPER_BASE_Z), (0, 0, GRIPPER_BASE_Z / 2), "black"))
    out.append(fixed_joint("right_hand", "right_wrist", "right_hand", (0, 0, 0.11355)))
    fx, fy, fz = FINGER_SIZE
    for side, sign in (("l", 1), ("r", -1)):
        link = f"right_gripper_{side}_finger"
        out.append(box_link(link, 0.05, FINGER_SIZE, (0, sign * (FINGER_INNER_GAP + fy / 2), fz / 2), "silver"))
        mimic = '' if side == "l" else '    <mimic joint="right_gripper_l_finger_joint" multiplier="1" offset="0"/>\n'
        out.append(f'  <joint name="{link}_joint" type="prismatic">\n    <parent link="right_hand"/>\n    <child link="{link}"/>\n'
                   f'    <origin xyz="0 0 {GRIPPER_BASE_Z}" rpy="0 0 0"/>\n    <axis xyz="0 {sign} 0"/>\n'
                   f'    <limit lower="0" upper="{FINGER_STROKE}" effort="40" velocity="0.1"/>\n{mimic}'
                   f'    <dynamics damping="1.0" friction="0.0"/>\n  </joint>\n')
    out.append(frame_link("right_gripper"))
    out.append(fixed_joint("right_gripper", "right_hand", "right_gripper", (0, 0, GRIPPER_TCP_Z)))
    body_rpy, optical_rpy = camera_rpys()
    out.append(box_link("right_hand_camera", 0.02, (0.012, 0.03, 0.012), (-0.006, 0, 0), "black", collide=False))
    out.append(fixed_joint("right_hand_camera", "right_hand", "right_hand_camera", CAMERA_XYZ, body_rpy))
    out.append(frame_link("right_hand_camera_optical"))
    out.append(fixed_joint("right_hand_camera_optical", "right_hand_camera", "right_hand_camera_optical", (0, 0, 0), optical_rpy))
    out.append('</robot>\n')
    return "".join(out)


if __name__ == "__main__":
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "baxter_right_arm.urdf")
    text = build()
    if "--check" in sys.argv:
        with open(path) as f:
            sys.exit(0 if f.read() == text else "urdf/baxter_right_arm.urdf is stale: run urdf/generate_baxter.py")
    with open(path, "w") as f:
        f.write(text)
    print(f"wrote {path}")
