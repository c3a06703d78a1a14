"""The pybullet world standing in for Baxter: table, blue workspace board, right arm with an electric
parallel gripper and hand camera, one object (optionally carrying an ArUco marker plate) or several.

Plain library code: no ROS here, so tests and tools can drive it directly. Units REP 103 (m, rad, s).
Deterministic: the same seed and settings give bit-identical poses and images.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import os
import tempfile
from typing import Optional, Sequence

import numpy as np
import pybullet as pb

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
URDF_DIR = os.path.join(REPO, "urdf")
ROBOT_URDF = os.path.join(URDF_DIR, "baxter_right_arm.urdf")
BUILTIN_OBJECTS = ("box", "cylinder", "screwdriver", "stapler")
ARM_JOINTS = ("right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2")
FINGER_JOINTS = ("right_gripper_l_finger_joint", "right_gripper_r_finger_joint")


def _gripper_geometry():
    """The gripper's dimensions from the generator of the arm's URDF (their one source)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("generate_baxter", os.path.join(URDF_DIR, "generate_baxter.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.FINGER_INNER_GAP, mod.FINGER_STROKE, mod.FINGER_SIZE, mod.GRIPPER_BASE_Z


# inner face offset from the centre line when closed; each finger's stroke; finger depth, thickness, length;
# the fingers' base in the right_hand frame
FINGER_INNER_GAP, FINGER_STROKE, FINGER_SIZE, GRIPPER_BASE_Z = _gripper_geometry()


def urdf_contact_keys(path: str) -> dict:
    """{link name: the <contact> child tags its URDF sets} (rolling_friction, spinning_friction, ...)."""
    import xml.etree.ElementTree as ET
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return {}
    return {link.get("name"): {child.tag for contact in link.findall("contact") for child in contact}
            for link in root.findall("link")}


def shared_scene() -> dict:
    """config/scene.yaml's values (shared with the Rust nodes: their one source)."""
    import yaml
    with open(os.path.join(REPO, "config", "scene.yaml")) as f:
        return yaml.safe_load(f)["/**"]["ros__parameters"]


SHARED = shared_scene()


def _rects_apart(a, b, gap: float) -> bool:
    """Whether two oriented rectangles (centre, axes as rows, half sizes) are at least `gap` apart along one of
    their four axes (separating axes)."""
    for axis in (*a[1], *b[1]):
        ra = np.abs(a[1] @ axis) @ a[2]
        rb = np.abs(b[1] @ axis) @ b[2]
        if abs(float((a[0] - b[0]) @ axis)) >= ra + rb + gap:
            return True
    return False


class SceneError(ValueError):
    """A bad request to the scene (unknown object, missing file, ...): the caller reports it."""


def _check_urdf(path: str) -> None:
    """SceneError when `path` is not a URDF pybullet can load as an object: not XML, no <robot> root, no
    <link>, or a mesh file it names (relative to the URDF, or absolute) missing. pybullet itself only logs a
    parser error and fails, or loads an object without the missing mesh."""
    import xml.etree.ElementTree as ET
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise SceneError(f"object URDF {path} is not readable XML: {e}") from None
    if root.tag != "robot":
        raise SceneError(f"object URDF {path}: the root element is <{root.tag}>, not <robot>")
    if root.find("link") is None:
        raise SceneError(f"object URDF {path} has no <link>")
    base = os.path.dirname(os.path.abspath(path))
    for m in root.iter("mesh"):
        f = m.get("filename", "")
        if not f or "://" in f:
            continue   # package:// and file:// names are pybullet's to resolve
        if not os.path.isfile(f if os.path.isabs(f) else os.path.join(base, f)):
            raise SceneError(f"object URDF {path}: mesh file {f} not found")


MAX_POSE_M = 10.0  # an object pose farther than this from the robot's base is a typo, not a scene


def check_pose(pose) -> None:
    """An object pose given to a reset: (x, y, yaw), finite, x and y within MAX_POSE_M of the base."""
    if len(pose) != 3 or not all(isinstance(v, numbers.Real) and math.isfinite(v) for v in pose):
        raise SceneError(f"object pose {tuple(pose)}: want finite (x, y, yaw) in metres and radians")
    if abs(pose[0]) > MAX_POSE_M or abs(pose[1]) > MAX_POSE_M:
        raise SceneError(f"object pose ({pose[0]}, {pose[1]}) m is more than {MAX_POSE_M:.0f} m from the robot's base")


def object_urdf(name_or_path: str) -> str:
    """The URDF file of an object: a name of urdf/objects (the built-ins, the hand tools `tool_TYPE_SIZE`, ...) or
    a .urdf path. SceneError names what is wrong, so a caller can check its objects before a scene needs them."""
    named = os.path.join(URDF_DIR, "objects", f"{name_or_path}.urdf")
    if name_or_path in BUILTIN_OBJECTS or (name_or_path.isidentifier() and os.path.isfile(named)):
        return named
    if name_or_path.endswith(".urdf"):
        if not os.path.isfile(name_or_path):
            raise SceneError(f"object URDF not found: {name_or_path}")
        _check_urdf(name_or_path)
        return os.path.abspath(name_or_path)
    raise SceneError(f"unknown object '{name_or_path}': use one of {', '.join(BUILTIN_OBJECTS)}, a hand tool "
                     "tool_TYPE_SIZE or a .urdf path")


def _gauss_quantiles(n: int = 256) -> np.ndarray:
    """n equal-probability quantiles of the standard normal, scaled to unit variance: sampling one with a
    uniform random byte draws from a 256-level Gaussian."""
    from statistics import NormalDist
    q = np.array([NormalDist().inv_cdf((k + 0.5) / n) for k in range(n)], dtype=np.float64)
    return (q / q.std()).astype(np.float32)


_GAUSS_LUT = _gauss_quantiles()


def sensor_noise(rng: np.random.Generator, shape, std: float) -> np.ndarray:
    """Gaussian noise of `std` grey levels as float32: one random byte per value through the quantile table,
    the same distribution to within the table's 256 steps at a fifth of standard_normal's cost
    (bench/render_cost.py)."""
    idx = np.frombuffer(rng.bytes(int(np.prod(shape))), dtype=np.uint8).reshape(shape)
    return np.take(_GAUSS_LUT * np.float32(std), idx)


@functools.lru_cache(maxsize=8)
def _noisy_pixel_table(std: float) -> np.ndarray:
    """65536 bytes: entry (grey level << 8 | random byte) is that level plus the byte's quantile noise, rounded
    and clipped exactly as the float path (level + 0.5 + noise, clipped to 0..255, truncated) computes it."""
    level = np.arange(256, dtype=np.float32)[:, None] + np.float32(0.5)
    return np.clip(level + (_GAUSS_LUT * np.float32(std))[None, :], 0, 255).astype(np.uint8).reshape(-1)


def add_sensor_noise(rng: np.random.Generator, bgr: np.ndarray, std: float) -> np.ndarray:
    """`bgr` (uint8, any layout) with Gaussian noise of `std` grey levels, as a new contiguous uint8 array: one
    table lookup per value, the same bytes as the float path for the same random draws at a third of its cost
    (bench/render_cost.py)."""
    key = bgr.astype(np.uint16) << 8
    key |= np.frombuffer(rng.bytes(bgr.size), dtype=np.uint8).reshape(bgr.shape)
    return np.take(_noisy_pixel_table(float(std)), key)


_WARMUP_FRAMES = 2   # renders of a new client that are never reused (Scene.render)


@dataclasses.dataclass
class SceneConfig:
    physics_hz: float = 240.0
    # Iterations of pybullet's contact solver per step. At its former 80 the jaws' 20 N squeeze on a light, thin
    # part did not converge: the fingers sank 2.3 mm into a 2 mm strip (5 g) and the contact turned to the
    # finger's underside, so the strip was lost in the lift. Held in scripted lifts at 20 N over 16 grasp offsets
    # and jaw yaws (bench/solver_iterations.py): the 2 mm strip 0 of 16 at 80, 15 at 100, 16 at 120 and 150; the
    # 3 mm plate 12 of 16 at 80, 16 from 100. 150 leaves a margin over the lowest count that held both; a physics
    # step in those lifts costs about 1.5 times what it did at 80.
    solver_iterations: int = 150
    # the sim time of the first step: 0 for a new graph; a simulator restarted under a running graph carries on
    # from the graph's clock (launch passes it), so no node sees its clock run backwards
    start_time_s: float = 0.0
    base_xyz: Sequence[float] = (0.0, 0.0, 0.93)      # robot base in world
    # the table under the board: config/scene.yaml's board_plane_z is the board's top in the base frame
    table_top_z: float = 0.93 + SHARED["board_plane_z"] - 0.004   # world
    table_size: Sequence[float] = (0.9, 1.2)
    table_center: Sequence[float] = (0.58, -0.30)     # base frame x, y (every placement reachable top-down)
    board_center: Sequence[float] = tuple(SHARED["board_center_xy"])   # base frame x, y (config/scene.yaml)
    board_size: Sequence[float] = tuple(SHARED["board_size_xy"])
    board_thickness: float = 0.004
    board_rgba: Sequence[float] = (*SHARED["board_rgb"], 1.0)    # config/scene.yaml board_rgb
    # Rolling and spinning friction of the board, and of every object link whose URDF sets none (pybullet's
    # default is 0: a pen lying on its side rolled 0.5-1.7 m in 10 s). With 0.001 on the board alone or on the
    # pen alone it moved at most 0.05 mm in 10 s (tests/test_sim.py::test_lying_cylinder_rests). A URDF's own
    # <contact> values are kept.
    contact_rolling_friction: float = 0.001
    contact_spinning_friction: float = 0.001
    placement_margin: float = 0.08                    # keep random objects this far inside the board edge
    # scenes of several objects: each object's footprint (its axis-aligned box at its yaw) lies wholly on the board,
    # at least scene_edge_margin inside its edge and scene_min_gap clear of every other footprint
    scene_edge_margin: float = 0.01
    scene_min_gap: float = 0.02
    scene_max_objects: int = 6
    scene_placement_tries: int = 400                  # random poses tried per object before the scene is refused
    scene_settle_max_s: float = 3.0                   # longest extra settling of a scene of several objects
    camera_width: int = 640
    camera_height: int = 400
    camera_fovy_deg: float = 50.0
    camera_near: float = 0.01
    camera_far: float = 3.0
    renderer: str = "egl"                             # egl (Mesa, ~3x faster) | tiny
    gui: bool = False                                 # pybullet's GUI window (needs a display)
    # The EGL renderer ignores the ambient/diffuse/specular coefficients and lightColor (measured: no pixel
    # changes) and draws a specular streak through the image centre and a seam across the board for any light
    # from above; (0, 0, -1) gives an evenly lit board (pixel std 0.1 vs 25-38 for oblique lights).
    light_direction: Sequence[float] = (0.0, 0.0, -1.0)
    light_ambient: float = 0.6
    light_diffuse: float = 0.35
    light_specular: float = 0.05
    exposure: float = 1.0                             # camera gain applied to the render: the light level
    camera_noise_std: float = 2.0                     # Gaussian sensor noise, grey levels (seeded by reset)
    # A frame is rendered again only when something it shows moved: when no body's base position or quaternion
    # component and no joint position changed by more than this (m, rad) since the last render, the last
    # render is reused (fresh noise is still drawn). Negative: every frame is rendered.
    render_reuse_tolerance: float = 1e-5
    gripper_max_force: float = 40.0                   # N, the two fingers together
    arm_position_gain: float = 0.3
    marker_side: float = 0.030                        # black square side, metres
    # camera 0.55 m straight above the board centre, the whole board in view, image top toward the robot
    start_joints: Sequence[float] = (0.5404, -1.2782, 0.2351, 1.6175, -0.0711, 1.2397, 0.0035)


@dataclasses.dataclass
class CameraModel:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def k(self):
        return [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0]

    def p(self):
        return [self.fx, 0.0, self.cx, 0.0, 0.0, self.fy, self.cy, 0.0, 0.0, 0.0, 1.0, 0.0]


def camera_model(cfg: SceneConfig) -> CameraModel:
    """Pinhole intrinsics of the render: fx = fy = H / (2 tan(fovy/2)), principal point by renderer.
    Measured on a 7x5 grid of points (tests/test_sim_camera.py keeps it within 1 px):
    EGL ((W-1)/2, (H-1)/2) with the nominal f; the tiny renderer (W/2, H/2 - 1) and f scaled by H/(H-1)."""
    w, h = cfg.camera_width, cfg.camera_height
    f = h / (2.0 * math.tan(math.radians(cfg.camera_fovy_deg) / 2.0))
    if cfg.renderer == "egl":
        return CameraModel(w, h, f, f, (w - 1) / 2.0, (h - 1) / 2.0)
    f *= h / (h - 1.0)
    return CameraModel(w, h, f, f, w / 2.0, h / 2.0 - 1.0)


def _quat_to_matrix(q):
    return np.array(pb.getMatrixFromQuaternion(q)).reshape(3, 3)


class Scene:
    def __init__(self, cfg: Optional[SceneConfig] = None):
        self.cfg = cfg or SceneConfig()
        self.client = pb.connect(pb.GUI if self.cfg.gui else pb.DIRECT)
        if self.client < 0:
            raise SceneError("pybullet could not open its GUI (no display?); run headless")
        self._egl = None
        if self.cfg.renderer == "egl" and not self.cfg.gui:
            self._load_egl()
        self.camera = camera_model(self.cfg)
        self._tmp = tempfile.TemporaryDirectory(prefix="pincer_sim_")
        self.object_id: Optional[int] = None   # the first object: what single-object tools and tests act on
        self.bodies: list = []                 # every object in the scene: (body id, name), in the order placed
        self.slip_closes = 0      # the next this many closes of the jaws slip (tests: a grasp that fails in place)
        self._slipping = None
        self.object_name = ""
        self.marker_id: Optional[int] = None
        self.marker_body: Optional[int] = None
        self._marker_offset = None
        self.sim_time = float(self.cfg.start_time_s)
        self.steps = 0
        self._noise_rng = np.random.default_rng([0, 7919])
        self._visuals = 0          # bumped by every change a pose cannot show: a body loaded or removed, a texture
        self._render_cache = None  # (view state, body ids, visuals, clean HxWx3 BGR) of the last plain render
        self.renders = 0           # plain renders done / reused, for the bridge's diagnostics
        self.renders_reused = 0
        self._gl_frames = 0        # getCameraImage calls on this client
        self._build_world()

    # ---------------------------------------------------------------- world
    def _load_egl(self):
        import pkgutil
        egl = pkgutil.get_loader("eglRenderer")
        plugin = pb.loadPlugin(egl.get_filename(), "_eglRendererPlugin", physicsClientId=self.client) if egl else -1
        if plugin < 0:
            raise SceneError("renderer 'egl' requested but pybullet's eglRenderer plugin did not load")
        self._egl = plugin

    def visuals_changed(self):
        """Marks the scene's look as changed beyond any pose: the next frame is rendered, not reused. Scene's own
        loads, removals and re-texturing call it; code that changes pybullet's world directly must too."""
        self._visuals += 1

    def _view_state(self):
        """What a render depends on that moves: every body's base pose and joint positions, as one array, and
        the body ids."""
        c = self.client
        ids = tuple(pb.getBodyUniqueId(i, physicsClientId=c) for i in range(pb.getNumBodies(physicsClientId=c)))
        vals = []
        for b in ids:
            p, q = pb.getBasePositionAndOrientation(b, physicsClientId=c)
            vals += p
            vals += q
            n = pb.getNumJoints(b, physicsClientId=c)
            if n:
                vals += [js[0] for js in pb.getJointStates(b, range(n), physicsClientId=c)]
        return np.array(vals), ids

    def _build_world(self):
        c, cfg = self.client, self.cfg
        self.visuals_changed()
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setTimeStep(1.0 / cfg.physics_hz, physicsClientId=c)
        pb.setPhysicsEngineParameter(numSolverIterations=cfg.solver_iterations, deterministicOverlappingPairs=1, physicsClientId=c)
        bx, by, bz = cfg.base_xyz
        # floor
        self._static_box((bx + 1.0, by, -0.01), (4.0, 4.0, 0.02), (0.45, 0.45, 0.42, 1))
        # table and board, both in front of the robot
        tx, ty = cfg.table_center
        self.table_top_z = cfg.table_top_z
        self._static_box((bx + tx, by + ty, cfg.table_top_z - 0.02), (cfg.table_size[0], cfg.table_size[1], 0.04), (0.55, 0.42, 0.30, 1))
        gx, gy = cfg.board_center
        self.board_top_z = cfg.table_top_z + cfg.board_thickness
        self.board_id = self._static_box((bx + gx, by + gy, cfg.table_top_z + cfg.board_thickness / 2),
                                         (cfg.board_size[0], cfg.board_size[1], cfg.board_thickness), cfg.board_rgba)
        pb.changeDynamics(self.board_id, -1, rollingFriction=cfg.contact_rolling_friction,
                          spinningFriction=cfg.contact_spinning_friction, physicsClientId=c)
        self.robot = pb.loadURDF(ROBOT_URDF, basePosition=cfg.base_xyz, useFixedBase=True,
                                 flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        self.joint_index = {}
        self.link_index = {}
        for j in range(pb.getNumJoints(self.robot, physicsClientId=c)):
            info = pb.getJointInfo(self.robot, j, physicsClientId=c)
            self.joint_index[info[1].decode()] = j
            self.link_index[info[12].decode()] = j
        self.arm = [self.joint_index[n] for n in ARM_JOINTS]
        self.fingers = [self.joint_index[n] for n in FINGER_JOINTS]
        # each finger's opening direction in its own link frame: its prismatic joint's axis (a finger's joint
        # opens the jaws as it moves to positive values)
        self.finger_axes = [np.array(pb.getJointInfo(self.robot, f, physicsClientId=self.client)[13]) for f in self.fingers]
        self._jaw_shapes = {}   # jaw_region_hits' boxes by gap in mm, made once each
        self.arm_effort = [pb.getJointInfo(self.robot, j, physicsClientId=c)[10] for j in self.arm]
        # the fingers move together: gear constraint, pybullet ignores URDF mimic joints
        gear = pb.createConstraint(self.robot, self.fingers[0], self.robot, self.fingers[1], pb.JOINT_GEAR,
                                   [0, 1, 0], [0, 0, 0], [0, 0, 0], physicsClientId=c)
        pb.changeConstraint(gear, gearRatio=-1, erp=0.2, maxForce=200, physicsClientId=c)
        for f in self.fingers:
            pb.changeDynamics(self.robot, f, lateralFriction=1.5, spinningFriction=0.01, physicsClientId=c)
        pb.enableJointForceTorqueSensor(self.robot, self.joint_index["right_hand"], True, physicsClientId=c)
        self.arm_target = list(cfg.start_joints)
        self.gripper_target = FINGER_STROKE  # finger joint, open
        self.gripper_force_limit = cfg.gripper_max_force
        self.reset_arm(cfg.start_joints)
        self._marker_parking = [0.0, 0.0, -1.0]
        self._make_marker_plate()

    def _static_box(self, xyz, size, rgba):
        half = [s / 2 for s in size]
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=self.client)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=self.client)
        return pb.createMultiBody(0, col, vis, basePosition=xyz, physicsClientId=self.client)

    # ---------------------------------------------------------------- arm and gripper
    def reset_arm(self, joints):
        for j, q in zip(self.arm, joints):
            pb.resetJointState(self.robot, j, q, 0.0, physicsClientId=self.client)
        for f in self.fingers:
            pb.resetJointState(self.robot, f, self.gripper_target, 0.0, physicsClientId=self.client)
        self.arm_target = list(joints)

    def set_arm_target(self, joints):
        self.arm_target = list(joints)

    def set_gripper(self, opening: float, force_limit: float = 0.0):
        """opening: gap between the fingertips, metres; force_limit: N for both fingers together, 0 = max."""
        q = (opening - 2 * FINGER_INNER_GAP) / 2.0
        self.gripper_target = min(max(q, 0.0), FINGER_STROKE)
        limit = self.cfg.gripper_max_force if force_limit <= 0 else min(force_limit, self.cfg.gripper_max_force)
        self.gripper_force_limit = limit
        closing = q < FINGER_STROKE / 2
        if closing and self.slip_closes > 0 and self.object_id is not None and self._slipping is None:
            # a test's failed grasp: the fingers lose their friction until the jaws open again (the object keeps
            # its friction on the board, so the jaws do not push a frictionless object about)
            self.slip_closes -= 1
            self._slipping = [(f, pb.getDynamicsInfo(self.robot, f, physicsClientId=self.client)[1]) for f in self.fingers]
            for f, _ in self._slipping:
                pb.changeDynamics(self.robot, f, lateralFriction=0.0, physicsClientId=self.client)
        elif not closing:
            self._end_slip()

    def _end_slip(self):
        """Gives the fingers back the friction a slipping close took from them."""
        for f, mu in self._slipping or []:
            pb.changeDynamics(self.robot, f, lateralFriction=mu, physicsClientId=self.client)
        self._slipping = None

    def joint_positions(self, names=ARM_JOINTS):
        return [pb.getJointState(self.robot, self.joint_index[n], physicsClientId=self.client)[0] for n in names]

    def joint_states(self):
        names = list(ARM_JOINTS) + list(FINGER_JOINTS)
        st = [pb.getJointState(self.robot, self.joint_index[n], physicsClientId=self.client) for n in names]
        return names, [s[0] for s in st], [s[1] for s in st], [s[3] for s in st]

    def gripper_state(self):
        q = self.joint_positions(FINGER_JOINTS)
        opening = 2 * FINGER_INNER_GAP + q[0] + q[1]
        # the grip force a finger's drive feels: each contact's normal force along that finger's opening axis
        # (its joint's axis, in the world), net per finger and never below zero. A finger pressed down on
        # something or touching it with its outer face squeezes nothing and reads no force.
        force = 0.0
        for f, axis in zip(self.fingers, self.finger_axes):
            link = pb.getLinkState(self.robot, f, computeForwardKinematics=True, physicsClientId=self.client)
            opens = np.array(pb.getMatrixFromQuaternion(link[5])).reshape(3, 3) @ axis
            along = 0.0
            for body, _ in self.bodies:
                for cp in pb.getContactPoints(self.robot, body, linkIndexA=f, physicsClientId=self.client):
                    along += cp[9] * float(np.dot(cp[7], opens))   # cp[7]: the normal on the object, towards the finger
            force += max(0.0, along)
        v = max(abs(pb.getJointState(self.robot, f, physicsClientId=self.client)[1]) for f in self.fingers)
        moving = v > 1e-3 and abs(q[0] - self.gripper_target) > 5e-4
        return dict(position=opening, max_position=2 * FINGER_INNER_GAP + 2 * FINGER_STROKE, force=force,
                    max_force=self.cfg.gripper_max_force, force_limit=self.gripper_force_limit, moving=moving,
                    gripping=force > 0.1 * self.cfg.gripper_max_force and q[0] > 5e-5)

    def jaw_region_hits(self) -> list:
        """Ground truth of the jaws' grasp region: for each object (in `bodies` order), whether any part of it lies
        in the box between the two fingers' inner faces, as deep and as long as the fingers, where they are now."""
        if not self.bodies:
            return []
        q = self.joint_positions(FINGER_JOINTS)
        fx, _, fz = FINGER_SIZE
        gap = 2 * FINGER_INNER_GAP + q[0] + q[1]
        st = pb.getLinkState(self.robot, self.joint_index["right_hand"], computeForwardKinematics=True, physicsClientId=self.client)
        centre, orn = pb.multiplyTransforms(st[4], st[5], (0.0, (q[0] - q[1]) / 2, GRIPPER_BASE_Z + fz / 2), (0, 0, 0, 1))
        # one box per millimetre of gap, made once (pybullet cannot free a collision shape): at most 57
        mm = max(1, int(round(gap * 1000)))
        if mm not in self._jaw_shapes:
            self._jaw_shapes[mm] = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[fx / 2, mm / 2000, fz / 2], physicsClientId=self.client)
        return [bool(pb.getClosestPoints(bodyA=body, bodyB=-1, distance=0.0, collisionShapeB=self._jaw_shapes[mm], collisionShapePositionB=centre,
                                         collisionShapeOrientationB=orn, physicsClientId=self.client))
                for body, _ in self.bodies]

    def wrench(self):
        """Force/torque at the wrist (the right_hand joint), in the right_hand frame."""
        fx, fy, fz, tx, ty, tz = pb.getJointState(self.robot, self.joint_index["right_hand"], physicsClientId=self.client)[2]
        return (fx, fy, fz), (tx, ty, tz)

    def link_pose(self, link: str):
        """World pose (position, quaternion xyzw) of a URDF link frame."""
        st = pb.getLinkState(self.robot, self.link_index[link], computeForwardKinematics=True, physicsClientId=self.client)
        return np.array(st[4]), np.array(st[5])

    def base_pose(self):
        return np.array(self.cfg.base_xyz, dtype=float), np.array([0.0, 0.0, 0.0, 1.0])

    # ---------------------------------------------------------------- objects
    def random_board_pose(self, rng: np.random.Generator):
        gx, gy = self.cfg.board_center
        hx = self.cfg.board_size[0] / 2 - self.cfg.placement_margin
        hy = self.cfg.board_size[1] / 2 - self.cfg.placement_margin
        return gx + rng.uniform(-hx, hx), gy + rng.uniform(-hy, hy), rng.uniform(-math.pi, math.pi)

    def reset(self, seed: int = 0, obj: str = "box", pose=None, with_marker=False, marker_id=0, settle_s=0.5):
        """Re-seed the scene: arm to its start pose, gripper open, the object placed on the board.
        pose: (x, y, yaw) with x, y in the base frame, or None for a random pose from the seed.
        obj "none" leaves the board empty (the object pose is then None)."""
        urdf = None if obj == "none" else object_urdf(obj)
        if pose is not None:
            check_pose(pose)
        if with_marker:
            marker_png = os.path.join(URDF_DIR, "markers", f"aruco_4x4_50_{int(marker_id)}.png")
            if not os.path.isfile(marker_png):
                raise SceneError(f"no marker image for id {marker_id}: {marker_png}")
        rng = np.random.default_rng(seed)
        x, y, yaw = pose if pose is not None else self.random_board_pose(rng)
        self._clear(seed)
        bx, by, bz = self.cfg.base_xyz
        if urdf is None:
            self.object_name, self.marker_id = "none", None
            for _ in range(int(settle_s * self.cfg.physics_hz)):
                self.step()
            return None
        q = pb.getQuaternionFromEuler([0, 0, yaw])
        try:
            oid = pb.loadURDF(urdf, basePosition=[bx + x, by + y, self.board_top_z + 0.001], baseOrientation=q,
                              physicsClientId=self.client)
        except pb.error as e:
            raise SceneError(f"pybullet could not load {urdf}: {e}") from None
        self.visuals_changed()
        self.object_id = oid
        self.object_name = os.path.splitext(os.path.basename(urdf))[0]
        self.bodies = [(oid, self.object_name)]
        self._default_contact(oid, urdf)
        # drop it onto the board: lowest point of its AABB 1 mm above the board
        lo, hi = self._body_aabb(oid)
        pos, orn = pb.getBasePositionAndOrientation(oid, physicsClientId=self.client)
        pb.resetBasePositionAndOrientation(oid, [pos[0], pos[1], pos[2] - (lo[2] - self.board_top_z) + 0.0005], orn,
                                           physicsClientId=self.client)
        self.marker_id = int(marker_id) if with_marker else None
        if with_marker:
            self._attach_marker(marker_png)
        for _ in range(int(settle_s * self.cfg.physics_hz)):
            self.step()
        return self.object_pose()

    def _clear(self, seed: int):
        """What every reset starts with: the camera noise re-seeded, the marker plate parked under the floor, every
        object taken away, the gripper open at full force, the arm at its start pose."""
        self._noise_rng = np.random.default_rng([seed, 7919])
        self._marker_offset = None
        self.marker_id = None
        pb.resetBasePositionAndOrientation(self.marker_body, self._marker_parking, [0, 0, 0, 1], physicsClientId=self.client)
        self.remove_objects()
        self.gripper_target = FINGER_STROKE
        self.gripper_force_limit = self.cfg.gripper_max_force
        self._end_slip()
        self.reset_arm(self.cfg.start_joints)

    def remove_objects(self):
        """Takes every object off the board (an empty scene)."""
        for body, _ in self.bodies:
            pb.removeBody(body, physicsClientId=self.client)
        self.bodies, self.object_id = [], None
        self.visuals_changed()

    def reset_many(self, seed: int, objects: Sequence[str], poses=None, settle_s=0.5):
        """A scene of several objects: arm to its start pose, gripper open, each object (a built-in name or a
        URDF path, repeats allowed) dropped on the board at a seeded pose whose footprint lies on the board and
        clear of the others (SceneConfig.scene_min_gap). poses: one (x, y, yaw) per object in the base frame,
        used as given (no overlap check: tests put objects side by side). Returns [(name, position, quaternion)]."""
        cfg = self.cfg
        if not 1 <= len(objects) <= cfg.scene_max_objects:
            raise SceneError(f"a scene holds 1 to {cfg.scene_max_objects} objects, not {len(objects)}")
        if poses is not None and len(poses) != len(objects):
            raise SceneError(f"{len(poses)} poses for {len(objects)} objects: give one per object or none")
        for p in poses or []:
            check_pose(p)
        urdfs = [object_urdf(o) for o in objects]      # every name checked before the scene changes
        rng = np.random.default_rng(seed)
        self._clear(seed)
        bx, by, _ = cfg.base_xyz
        gx, gy = cfg.board_center
        feet = []   # each object's footprint in its own frame: centre offset and half sizes (its AABB at yaw 0)
        for urdf in urdfs:
            try:
                body = pb.loadURDF(urdf, basePosition=[bx + gx, by + gy, self.board_top_z + 0.5], physicsClientId=self.client)
            except pb.error as e:
                self.remove_objects()
                raise SceneError(f"pybullet could not load {urdf}: {e}") from None
            self.visuals_changed()
            self.bodies.append((body, os.path.splitext(os.path.basename(urdf))[0]))
            self._default_contact(body, urdf)
            lo, hi = self._body_aabb(body)
            pos, _ = pb.getBasePositionAndOrientation(body, physicsClientId=self.client)
            feet.append(((lo[:2] + hi[:2]) / 2 - np.array(pos[:2]), (hi[:2] - lo[:2]) / 2, lo[2] - pos[2]))
        if poses is None:
            poses = self._layout(rng, feet)
        for (body, _), (x, y, yaw), (_, _, drop) in zip(self.bodies, poses, feet):
            # lowest point 0.5 mm above the board
            pb.resetBasePositionAndOrientation(body, [bx + x, by + y, self.board_top_z - drop + 0.0005],
                                               pb.getQuaternionFromEuler([0, 0, yaw]), physicsClientId=self.client)
        self.object_id, self.object_name = self.bodies[0]
        for _ in range(int(settle_s * cfg.physics_hz)):
            self.step()
        # objects that still move (a mesh tipping over, a round part rolling) settle for up to scene_settle_max_s
        # more, until every one is slower than 1 mm/s and 0.02 rad/s (settle_s 0: no settling at all)
        for _ in range(int(cfg.scene_settle_max_s * cfg.physics_hz) if settle_s > 0 else 0):
            if all(np.linalg.norm(v) < 1e-3 and np.linalg.norm(w) < 0.02
                   for v, w in (pb.getBaseVelocity(b, physicsClientId=self.client) for b, _ in self.bodies)):
                break
            self.step()
        return self.objects_state()

    def _layout(self, rng, feet):
        """Seeded poses (x, y, yaw in the base frame) for objects with these footprints: each rectangle wholly on
        the board (scene_edge_margin inside it) and scene_min_gap clear of the others. The largest is placed first;
        when one finds no place in scene_placement_tries draws, the whole layout starts again (20 rounds)."""
        cfg = self.cfg
        gx, gy = cfg.board_center
        hx, hy = cfg.board_size[0] / 2 - cfg.scene_edge_margin, cfg.board_size[1] / 2 - cfg.scene_edge_margin
        order = sorted(range(len(feet)), key=lambda i: -feet[i][1][0] * feet[i][1][1])
        for _ in range(20):
            rects = {}
            for i in order:
                off, half, _ = feet[i]
                for _ in range(cfg.scene_placement_tries):
                    yaw = rng.uniform(-math.pi, math.pi)
                    c, sn = math.cos(yaw), math.sin(yaw)
                    axes = np.array([[c, sn], [-sn, c]])          # the footprint's x and y axes, as rows
                    ext = np.abs(axes.T) @ half                    # half sizes of its axis-aligned bound
                    x = rng.uniform(gx - hx + ext[0], gx + hx - ext[0]) if hx > ext[0] else None
                    y = rng.uniform(gy - hy + ext[1], gy + hy - ext[1]) if hy > ext[1] else None
                    if x is None or y is None:
                        break
                    centre = np.array([x, y])                    # the footprint's centre; its base is centre - R off
                    if all(_rects_apart((centre, axes, half), r, cfg.scene_min_gap) for r in rects.values()):
                        rects[i] = (centre, axes, half)
                        break
                if i not in rects:
                    break
            if len(rects) == len(feet):
                return [tuple(rects[i][0] - rects[i][1].T @ feet[i][0]) + (math.atan2(rects[i][1][0][1], rects[i][1][0][0]),)
                        for i in range(len(feet))]
        self.remove_objects()
        raise SceneError(f"could not place {len(feet)} objects on the board without overlap "
                         f"({cfg.scene_placement_tries} poses per object, 20 layouts tried): use fewer or smaller objects")

    def objects_state(self):
        """[(name, position, quaternion xyzw)] of every object in the scene, world frame, in the order placed."""
        out = []
        for body, name in self.bodies:
            pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=self.client)
            out.append((name, np.array(pos), np.array(orn)))
        return out

    def on_board(self, body) -> bool:
        """Ground truth: the body's lowest point is within 5 mm of the board top and its centre over the board."""
        lo, hi = self._body_aabb(body)
        pos, _ = pb.getBasePositionAndOrientation(body, physicsClientId=self.client)
        bx, by, _ = self.cfg.base_xyz
        gx, gy = self.cfg.board_center
        sx, sy = self.cfg.board_size
        over = abs(pos[0] - bx - gx) <= sx / 2 and abs(pos[1] - by - gy) <= sy / 2
        return bool(over and lo[2] <= self.board_top_z + 0.005)

    def board_image_polygon(self):
        """The board's top face in the hand camera's image now: its four corners' pixels (u, v), or None when a
        corner is behind the camera."""
        bx, by, _ = self.cfg.base_xyz
        gx, gy = self.cfg.board_center
        sx, sy = self.cfg.board_size
        corners = [(bx + gx + ex * sx / 2, by + gy + ey * sy / 2, self.board_top_z) for ex, ey in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        px = [self.project(c) for c in corners]
        return None if any(p is None for p in px) else np.array(px)

    def view_truth(self):
        """What the hand camera sees of each object now: [(name, visible pixels, centroid u, centroid v, board
        clearance px)] from a segmentation render. The centroid is NaN when none of it is in view; the clearance
        is the smallest distance from any of its pixels to the edge of the board's image, negative when some of
        it lies outside that image (NaN when not in view or the board is not wholly in front of the camera); the
        last entry, whether its image touches another object's (a pixel of it within 2 px of one of another)."""
        _, seg = self.render(segmentation=True)
        poly = self.board_image_polygon()
        ids = {b for b, _ in self.bodies}
        # objects with pixels within 2 px of another object's (a thinner gap of board than the camera resolves,
        # once blur and the colour threshold join them)
        touching = set()
        h, w = seg.shape
        for dy, dx in ((0, 1), (0, 2), (1, 0), (2, 0), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)):
            a = seg[0:h - dy, max(0, -dx):w - max(0, dx)]
            b = seg[dy:h, max(0, dx):w - max(0, -dx)]
            diff = (a != b) & np.isin(a, list(ids)) & np.isin(b, list(ids))
            touching |= set(np.unique(a[diff]).tolist()) | set(np.unique(b[diff]).tolist())
        out = []
        for body, name in self.bodies:
            vs, us = np.nonzero(seg == body)
            n = int(us.size)
            clear = float("nan")
            if n and poly is not None:
                pts = np.stack([us, vs], axis=1).astype(float)
                area2 = sum(poly[i, 0] * poly[(i + 1) % 4, 1] - poly[(i + 1) % 4, 0] * poly[i, 1] for i in range(4))
                d = np.full(n, np.inf)
                for i in range(4):   # signed distance to each edge line, positive inside (a convex quadrilateral)
                    a, b = poly[i], poly[(i + 1) % 4]
                    e = b - a
                    normal = np.array([-e[1], e[0]]) * (1.0 if area2 > 0 else -1.0) / np.hypot(*e)
                    d = np.minimum(d, (pts - a) @ normal)
                clear = float(d.min())
            out.append((name, n, float(us.mean()) if n else float("nan"), float(vs.mean()) if n else float("nan"), clear,
                        body in touching))
        return out

    def _default_contact(self, body, urdf):
        """Rolling and spinning friction for each link whose URDF <contact> sets none (see SceneConfig)."""
        own = urdf_contact_keys(urdf)
        links = {pb.getBodyInfo(body, physicsClientId=self.client)[0].decode(): -1}
        for j in range(pb.getNumJoints(body, physicsClientId=self.client)):
            links[pb.getJointInfo(body, j, physicsClientId=self.client)[12].decode()] = j
        for name, index in links.items():
            keys = own.get(name, set())
            kw = {}
            if "rolling_friction" not in keys:
                kw["rollingFriction"] = self.cfg.contact_rolling_friction
            if "spinning_friction" not in keys:
                kw["spinningFriction"] = self.cfg.contact_spinning_friction
            if kw:
                pb.changeDynamics(body, index, physicsClientId=self.client, **kw)

    def _body_aabb(self, body):
        lo, hi = [np.array(v) for v in pb.getAABB(body, -1, physicsClientId=self.client)]
        for j in range(pb.getNumJoints(body, physicsClientId=self.client)):
            l2, h2 = pb.getAABB(body, j, physicsClientId=self.client)
            lo, hi = np.minimum(lo, l2), np.maximum(hi, h2)
        return lo, hi

    def _make_marker_plate(self):
        """One visual-only plate for the whole session: the EGL renderer loses a texture applied to a body
        created after other bodies were removed (measured: the marker rendered plain grey after four object
        resets), so the plate is created once and only moved and re-textured."""
        side = self.cfg.marker_side * 8.0 / 6.0  # the PNG carries a one-cell white quiet zone around 6 cells
        obj_path = os.path.join(self._tmp.name, "marker_plate.obj")
        h = side / 2
        with open(obj_path, "w") as f:
            f.write(f"v {-h} {-h} 0\nv {h} {-h} 0\nv {h} {h} 0\nv {-h} {h} 0\n"
                    "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n")
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=obj_path, rgbaColor=[1, 1, 1, 1], physicsClientId=self.client)
        self.marker_body = pb.createMultiBody(0, -1, vis, basePosition=self._marker_parking, physicsClientId=self.client)
        self._textures = {}

    def _attach_marker(self, png):
        """Puts the plate with the marker texture on the object's top face; kept there every step."""
        if png not in self._textures:
            self._textures[png] = pb.loadTexture(png, physicsClientId=self.client)
        pb.changeVisualShape(self.marker_body, -1, textureUniqueId=self._textures[png], physicsClientId=self.client)
        self.visuals_changed()
        pos, _ = pb.getBasePositionAndOrientation(self.object_id, physicsClientId=self.client)
        lo, hi = self._body_aabb(self.object_id)
        self._marker_offset = (hi[2] - pos[2]) + 0.0003
        self._place_marker()

    def _place_marker(self):
        if self._marker_offset is None or self.object_id is None:
            return
        pos, orn = pb.getBasePositionAndOrientation(self.object_id, physicsClientId=self.client)
        r = _quat_to_matrix(orn)
        top = np.array(pos) + r[:, 2] * self._marker_offset
        pb.resetBasePositionAndOrientation(self.marker_body, top.tolist(), orn, physicsClientId=self.client)

    def object_pose(self):
        if self.object_id is None:
            return None
        pos, orn = pb.getBasePositionAndOrientation(self.object_id, physicsClientId=self.client)
        return np.array(pos), np.array(orn)

    def object_top_height(self, step=0.002):
        """Ground truth for the height from parallax: the highest point of the object's upper surface above
        the board, m, found by vertical rays on a `step` grid over its AABB (the AABB itself carries
        pybullet's collision margin). None without an object."""
        if self.object_id is None:
            return None
        return self.body_top_height(self.object_id, step)

    def body_top_height(self, body, step=0.002):
        """object_top_height of any object in the scene (None when no ray meets it)."""
        lo, hi = self._body_aabb(body)
        xs, ys = np.arange(lo[0], hi[0] + step, step), np.arange(lo[1], hi[1] + step, step)
        top = hi[2] + 0.05
        starts = [[x, y, top] for x in xs for y in ys]
        best = None
        for i in range(0, len(starts), 4000):
            chunk = starts[i:i + 4000]
            ends = [[x, y, self.board_top_z - 0.01] for x, y, _ in chunk]
            for hit in pb.rayTestBatch(chunk, ends, physicsClientId=self.client):
                if hit[0] == body:
                    best = hit[3][2] if best is None else max(best, hit[3][2])
        return None if best is None else float(best - self.board_top_z)

    def marker_pose(self):
        """World pose of the marker's centre (z along the plate normal), or None."""
        if self._marker_offset is None:
            return None
        pos, orn = pb.getBasePositionAndOrientation(self.marker_body, physicsClientId=self.client)
        return np.array(pos), np.array(orn)

    def displace_object(self, dx: float, dy: float, dyaw: float = 0.0):
        """Move the object on the board (tests use it to knock it aside)."""
        if self.object_id is None:
            return
        pos, orn = pb.getBasePositionAndOrientation(self.object_id, physicsClientId=self.client)
        yaw = pb.getEulerFromQuaternion(orn)[2] + dyaw
        pb.resetBasePositionAndOrientation(self.object_id, [pos[0] + dx, pos[1] + dy, pos[2]],
                                           pb.getQuaternionFromEuler([0, 0, yaw]), physicsClientId=self.client)
        self._place_marker()

    # ---------------------------------------------------------------- stepping and camera
    def step(self):
        c = self.client
        pb.setJointMotorControlArray(self.robot, self.arm, pb.POSITION_CONTROL, targetPositions=self.arm_target,
                                     forces=[e * 4 for e in self.arm_effort],
                                     positionGains=[self.cfg.arm_position_gain] * len(self.arm), physicsClientId=c)
        half = self.gripper_force_limit / 2.0
        for f in self.fingers:
            pb.setJointMotorControl2(self.robot, f, pb.POSITION_CONTROL, targetPosition=self.gripper_target, force=half,
                                     positionGain=0.2, maxVelocity=0.05, physicsClientId=c)
        pb.stepSimulation(physicsClientId=c)
        self._place_marker()
        self.steps += 1
        self.sim_time = self.cfg.start_time_s + self.steps / self.cfg.physics_hz

    def camera_pose(self):
        """World pose of right_hand_camera_optical: position and 3x3 rotation (columns x right, y down, z forward)."""
        p, q = self.link_pose("right_hand_camera_optical")
        return p, _quat_to_matrix(q)

    def render(self, segmentation: bool = False, depth: bool = False, link_index: bool = False):
        """The hand camera's image as an HxWx3 uint8 BGR array; with `segmentation`, also the HxW int32
        array of the body unique id seen at each pixel (-1 for none), for ground truth; with `depth` as well,
        the HxW float64 depth along the optical axis in metres. With `link_index` the segmentation holds
        body id + ((link index + 1) << 24), as pybullet's ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX."""
        cfg, cam = self.cfg, self.camera
        plain = not (segmentation or depth or link_index)
        cached = self._render_cache
        if plain and cfg.render_reuse_tolerance >= 0:
            state, ids = self._view_state()
            if (cached is not None and cached[1] == ids and cached[2] == self._visuals and cached[0].shape == state.shape
                    and np.max(np.abs(state - cached[0]), initial=0.0) <= cfg.render_reuse_tolerance):
                self.renders_reused += 1
                return self._sensor(cached[3])
        p, r = self.camera_pose()
        view = pb.computeViewMatrix(p.tolist(), (p + r[:, 2]).tolist(), (-r[:, 1]).tolist())
        proj = pb.computeProjectionMatrixFOV(cfg.camera_fovy_deg, cam.width / cam.height, cfg.camera_near, cfg.camera_far)
        renderer = pb.ER_BULLET_HARDWARE_OPENGL if self._egl is not None else pb.ER_TINY_RENDERER
        _, _, rgba, zbuf, seg = pb.getCameraImage(cam.width, cam.height, view, proj, renderer=renderer, shadow=0,
                                             lightDirection=list(cfg.light_direction),
                                             lightAmbientCoeff=cfg.light_ambient, lightDiffuseCoeff=cfg.light_diffuse,
                                             lightSpecularCoeff=cfg.light_specular,
                                             flags=self._render_flags(segmentation, link_index),
                                             physicsClientId=self.client)
        self._gl_frames += 1
        img = np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)
        clean = img[:, :, 2::-1]
        if plain:
            self.renders += 1
            # the first two EGL frames of a client differ from every later render of the same state (measured:
            # ~100 pixels of the box scene, whatever the flags); the tiny renderer's do not. Neither is kept.
            if cfg.render_reuse_tolerance >= 0 and self._gl_frames > _WARMUP_FRAMES:
                clean = np.ascontiguousarray(clean)
                self._render_cache = (state, ids, self._visuals, clean)
        bgr = self._sensor(clean)
        if segmentation and depth:
            n, f = cfg.camera_near, cfg.camera_far
            zb = np.asarray(zbuf, dtype=np.float64).reshape(cam.height, cam.width)
            return bgr, np.asarray(seg, dtype=np.int32).reshape(cam.height, cam.width), f * n / (f - (f - n) * zb)
        if segmentation:
            return bgr, np.asarray(seg, dtype=np.int32).reshape(cam.height, cam.width)
        return bgr

    def _sensor(self, clean):
        """The camera's image of a clean render (HxWx3 BGR, any layout): exposure and fresh sensor noise, as a
        new contiguous uint8 array."""
        cfg = self.cfg
        if cfg.exposure == 1.0 and cfg.camera_noise_std > 0:
            return add_sensor_noise(self._noise_rng, clean, cfg.camera_noise_std)
        if cfg.exposure == 1.0:
            return np.array(clean, order="C", copy=True)
        f = clean.astype(np.float32) * np.float32(cfg.exposure) + np.float32(0.5)
        if cfg.camera_noise_std > 0:
            f += sensor_noise(self._noise_rng, f.shape, cfg.camera_noise_std)
        return np.clip(f, 0, 255).astype(np.uint8)

    @staticmethod
    def _render_flags(segmentation: bool, link_index: bool) -> int:
        """pybullet renders the segmentation mask in a second pass unless told not to: skipping it when no
        mask is wanted saves a quarter of a 640x400 EGL frame here (bench/render_cost.py)."""
        if not segmentation:
            return pb.ER_NO_SEGMENTATION_MASK
        return pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX if link_index else 0

    def project(self, world_point):
        """Pixel (u, v) of a world point through the published camera model, or None behind the camera."""
        p, r = self.camera_pose()
        pc = r.T @ (np.asarray(world_point, dtype=float) - p)
        if pc[2] <= 0:
            return None
        cam = self.camera
        return cam.fx * pc[0] / pc[2] + cam.cx, cam.fy * pc[1] / pc[2] + cam.cy

    def close(self):
        if pb.isConnected(self.client):
            pb.disconnect(self.client)
        self._tmp.cleanup()
