#!/usr/bin/env python3
"""sim_bridge: the pybullet world standing in for Baxter, bridged to ROS 2 with rclpy.

Publishes /clock, joint states, the hand camera (image + camera_info with one header), gripper state,
wrist wrench and the ground truth (the first object's pose, every object's pose and whether it is on the board);
follows joint trajectories and gripper commands; serves /sim/reset (one object or several) and
/sim/ground_truth/view (what the camera sees of each object now). Parameters: config/sim_bridge.yaml (pass --ros-args --params-file FILE).

  sim_bridge.py [--help] [--ros-args --params-file config/sim_bridge.yaml -p seed:=3]
"""
from __future__ import annotations

import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

USAGE = __doc__


def cli_overrides(argv) -> dict:
    """The `-p NAME:=VALUE` (or `--param`, or `sim_bridge:NAME:=VALUE`) assignments after --ros-args, each value
    read as YAML. rcl files them under /**, where the node's own section of a params file wins over them, and a
    params file's type cannot be changed by them: the node applies them itself, last, as ROS 2 users expect."""
    import yaml
    out = {}
    toks = argv[argv.index("--ros-args") + 1:] if "--ros-args" in argv else []
    for flag, arg in zip(toks, toks[1:]):
        if flag not in ("-p", "--param"):
            continue
        name, sep, value = arg.partition(":=")
        if not sep:
            continue
        node, _, name = name.rpartition(":")
        if node in ("", "sim_bridge", "/sim_bridge"):
            out[name] = yaml.safe_load(value) if value.strip() else ""
    return out
# the perception nodes' per-frame results (each frame's stamp in its header): the simulator's default
# keep_up_topics, so the graph is never more than keep_up_lag_frames behind the camera. tool_id is not among
# them: the trial rate-limits it (max_rate_hz), and a topic that answers some frames only would stall every frame.
KEEP_UP_TOPICS = ("/pincer/object/observation", "/pincer/grasp/candidates", "/pincer/marker/detections")


def slip_closes_ok(value) -> bool:
    """slip_closes (tests: the next N closes of the jaws slip), at start-up or set while running: 0..100."""
    return 0 <= int(value) <= 100


def render_reuse_tolerance_ok(value) -> bool:
    """render_reuse_tolerance (m and rad; negative renders every frame), at start-up or set while running."""
    return math.isfinite(float(value))


def main(argv=None):
    import faulthandler
    faulthandler.enable()  # a native crash (pybullet, EGL, DDS) prints every thread's Python stack to the log
    argv = list(sys.argv if argv is None else argv)
    own = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if any(a in ("-h", "--help") for a in own):
        print(USAGE)
        return 0

    import numpy as np
    import rclpy
    from rclpy.node import Node
    from rclpy.executors import SingleThreadedExecutor, ExternalShutdownException, ShutdownException, TimeoutException
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy, DurabilityPolicy
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Image, CameraInfo, JointState
    from geometry_msgs.msg import WrenchStamped, PoseStamped, Pose2D, Pose
    from trajectory_msgs.msg import JointTrajectory
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from pincer_msgs.msg import GripperState, GripperCommand, SceneObjects
    from pincer_msgs.srv import ResetScene, ViewTruth

    from pincer_sim.scene import Scene, SceneConfig, SceneError, ARM_JOINTS, SHARED
    from pincer_sim.trajectory import TrajectoryFollower
    from pincer_sim.pacing import KeepUp, parse_rtf, rate_mismatch, steps_per_sample
    from pincer_sim.qos import topic_qos
    from rcl_interfaces.msg import ParameterDescriptor

    rclpy.init(args=argv)
    node = Node("sim_bridge", automatically_declare_parameters_from_overrides=False)
    defaults = SceneConfig()
    params = dict(seed=1, object="box", with_marker=False, marker_id=0, physics_hz=240.0, solver_iterations=defaults.solver_iterations,
                  renderer="egl", camera_width=640, camera_height=400, camera_hz=float(SHARED["camera_hz"]), camera_fovy_deg=50.0,
                  joint_state_hz=120.0, clock_hz=120.0, command_hz=48.0, gripper_state_hz=48.0, wrench_hz=48.0, ground_truth_hz=10.0,
                  diagnostics_period_s=2.0, gripper_max_force=40.0, base_xyz=list(defaults.base_xyz),
                  board_center_xy=list(defaults.board_center), board_size_xy=list(defaults.board_size),
                  board_plane_z=float(SHARED["board_plane_z"]),
                  start_joints=list(defaults.start_joints), exposure=1.0, gui=False, slip_closes=0,
                  board_rgb=list(defaults.board_rgba[:3]), keep_up_lag_frames=1, keep_up_timeout_s=1.0,
                  start_time_s=0.0, render_reuse_tolerance=defaults.render_reuse_tolerance)
    log = node.get_logger()
    from rclpy.exceptions import InvalidParameterTypeException
    try:
        P = {k: node.declare_parameter(k, v).value for k, v in params.items()}
        # a number or 'max': the YAML and `param set` may give either type
        P["real_time_factor"] = node.declare_parameter("real_time_factor", 1.0, ParameterDescriptor(dynamic_typing=True)).value
        # the per-frame results the simulator waits for before the next frame (empty: it never waits)
        P["keep_up_topics"] = node.declare_parameter("keep_up_topics", list(KEEP_UP_TOPICS)).value
    except InvalidParameterTypeException as e:
        log.fatal(f"bad parameter: {e}")
        node.destroy_node()
        rclpy.shutdown()
        return 2
    from rclpy.parameter import Parameter
    for k, v in cli_overrides(argv).items():
        if k not in P:
            continue
        if isinstance(P[k], float) and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        try:
            node.set_parameters([Parameter(k, value=v)])
        except Exception as e:  # a value of the wrong type: refused with the reason
            log.fatal(f"-p {k}:={v!r}: {e}")
            node.destroy_node()
            rclpy.shutdown()
            return 2
        P[k] = node.get_parameter(k).value

    def bad(msg):
        log.fatal(msg)
        node.destroy_node()
        rclpy.shutdown()
        return 2

    if P["renderer"] not in ("egl", "tiny"):
        return bad(f"parameter renderer must be 'egl' or 'tiny', got '{P['renderer']}'")
    rates = ("camera_hz", "joint_state_hz", "clock_hz", "command_hz", "gripper_state_hz", "wrench_hz", "ground_truth_hz")
    for k in ("physics_hz",) + rates:
        if P[k] <= 0:
            return bad(f"parameter {k} must be > 0, got {P[k]}")
    # the camera's rate is shared with the perception nodes (frame gaps): it must be the rate it runs at
    if (why := rate_mismatch(P["physics_hz"], P["camera_hz"])) is not None:
        return bad(f"parameter camera_hz: {why}")
    for k in rates[1:]:
        if (why := rate_mismatch(P["physics_hz"], P[k])) is not None:
            log.warning(f"parameter {k}: {why}")
    if P["solver_iterations"] < 1:
        return bad(f"parameter solver_iterations must be >= 1, got {P['solver_iterations']}")
    if P["camera_width"] < 16 or P["camera_height"] < 16:
        return bad("camera_width and camera_height must be at least 16")
    if not 0.0 < P["exposure"] <= 10.0:
        return bad(f"parameter exposure must be in (0, 10], got {P['exposure']}")
    if not slip_closes_ok(P["slip_closes"]):
        return bad(f"parameter slip_closes must be in [0, 100], got {P['slip_closes']}")
    if len(P["start_joints"]) != 7:
        return bad("start_joints needs 7 values (s0 s1 e0 e1 w0 w1 w2)")
    try:
        rtf = {"target": parse_rtf(P["real_time_factor"])}
    except ValueError as e:
        return bad(str(e))
    if P["keep_up_lag_frames"] < 0 or not P["keep_up_timeout_s"] > 0:
        return bad("keep_up_lag_frames must be >= 0 and keep_up_timeout_s > 0")
    if not render_reuse_tolerance_ok(P["render_reuse_tolerance"]):
        return bad(f"parameter render_reuse_tolerance must be finite, got {P['render_reuse_tolerance']}")
    if not (math.isfinite(P["start_time_s"]) and P["start_time_s"] >= 0.0):
        return bad(f"parameter start_time_s must be a finite time >= 0, got {P['start_time_s']}")
    if len(P["board_rgb"]) != 3 or not all(0.0 <= float(c) <= 1.0 for c in P["board_rgb"]):
        return bad(f"board_rgb needs three values in 0..1, got {list(P['board_rgb'])}")

    cfg = SceneConfig(physics_hz=P["physics_hz"], solver_iterations=P["solver_iterations"], base_xyz=tuple(P["base_xyz"]), board_center=tuple(P["board_center_xy"]),
                      table_center=tuple(P["board_center_xy"]), board_size=tuple(P["board_size_xy"]),
                      table_top_z=P["base_xyz"][2] + P["board_plane_z"] - SceneConfig.board_thickness,
                      camera_width=P["camera_width"], camera_height=P["camera_height"],
                      camera_fovy_deg=P["camera_fovy_deg"], renderer=P["renderer"],
                      gripper_max_force=P["gripper_max_force"], start_joints=tuple(P["start_joints"]),
                      exposure=P["exposure"], gui=bool(P["gui"]), render_reuse_tolerance=float(P["render_reuse_tolerance"]), start_time_s=float(P["start_time_s"]), board_rgba=(*[float(c) for c in P["board_rgb"]], 1.0))
    try:
        scene = Scene(cfg)
    except SceneError as e:
        if cfg.renderer != "egl":
            return bad(str(e))
        log.warning(f"{e}; falling back to the tiny renderer")
        cfg.renderer = "tiny"
        scene = Scene(cfg)
    try:
        scene.reset(seed=P["seed"], obj=P["object"], with_marker=P["with_marker"], marker_id=P["marker_id"])
    except SceneError as e:
        return bad(str(e))
    scene.slip_closes = int(P["slip_closes"])  # as set at start-up, like a later parameter set

    sensor = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub_clock = node.create_publisher(Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    pub_js = node.create_publisher(JointState, "/robot/joint_states", reliable)
    pub_img = node.create_publisher(Image, "/cameras/right_hand_camera/image_raw", sensor)
    pub_info = node.create_publisher(CameraInfo, "/cameras/right_hand_camera/camera_info", sensor)
    pub_grip = node.create_publisher(GripperState, "/robot/end_effector/right_gripper/state", reliable)
    pub_wrench = node.create_publisher(WrenchStamped, "/robot/limb/right/wrench", reliable)
    pub_gt = node.create_publisher(PoseStamped, "/sim/ground_truth/object_pose", latched)
    pub_gt_all = node.create_publisher(SceneObjects, "/sim/ground_truth/objects", latched)
    pub_diag = node.create_publisher(DiagnosticArray, "/diagnostics", reliable)

    def on_set_parameters(changes):
        from rcl_interfaces.msg import SetParametersResult
        for c in changes:
            if c.name == "exposure":
                if not 0.0 < float(c.value) <= 10.0:
                    return SetParametersResult(successful=False, reason="exposure must be in (0, 10]")
            elif c.name == "slip_closes":
                if not slip_closes_ok(c.value):
                    return SetParametersResult(successful=False, reason="slip_closes must be in [0, 100]")
            elif c.name == "render_reuse_tolerance":
                if not render_reuse_tolerance_ok(c.value):
                    return SetParametersResult(successful=False, reason="render_reuse_tolerance must be finite")
            elif c.name == "real_time_factor":
                try:
                    parse_rtf(c.value)
                except ValueError as e:
                    return SetParametersResult(successful=False, reason=str(e))
            elif c.name in P and c.value != P[c.name]:
                return SetParametersResult(successful=False, reason=f"{c.name} is read at start-up only; restart to change it")
        for c in changes:
            if c.name == "exposure":
                scene.cfg.exposure = float(c.value)  # read by the next render: the light level changes live
                log.info(f"exposure set to {scene.cfg.exposure}")
            elif c.name == "slip_closes":
                scene.slip_closes = int(c.value)  # tests: the next N closes slip (the grasp fails, the object stays)
                log.info(f"the next {scene.slip_closes} closes of the jaws slip")
            elif c.name == "render_reuse_tolerance":
                scene.cfg.render_reuse_tolerance = float(c.value)  # read by the next frame
                log.info(f"render reuse tolerance set to {scene.cfg.render_reuse_tolerance}"
                         + (" (every frame rendered)" if scene.cfg.render_reuse_tolerance < 0 else ""))
            elif c.name == "real_time_factor":
                rtf["target"] = parse_rtf(c.value)
                rtf["anchor"] = None  # the pacing restarts from this moment
                log.info(f"real-time factor target set to {rtf['target'] or 'max'}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set_parameters)

    executor = SingleThreadedExecutor()
    executor.add_node(node)

    dropped = {"n": 0}

    def pump(max_callbacks=50, wait_s=0.0):
        """Runs the callbacks that are ready now (messages, service requests, parameter sets), waiting up to
        `wait_s` for the first. A sample that cannot be taken (malformed on the wire) or a callback that fails is
        logged, counted on /diagnostics (dropped_inputs) and dropped; the simulation goes on."""
        for i in range(max_callbacks):
            try:
                handler, _, _ = executor.wait_for_ready_callbacks(timeout_sec=wait_s if i == 0 else 0.0)
            except (TimeoutException, ShutdownException):
                return
            handler()
            e = handler.exception()
            if e is not None:
                if not rclpy.ok():
                    raise e
                dropped["n"] += 1
                if dropped["n"] <= 20 or dropped["n"] % 1000 == 0:
                    log.warning(f"dropped an input ({dropped['n']} so far): {type(e).__name__}: {e}")

    follower = TrajectoryFollower(ARM_JOINTS)
    cam = scene.camera

    def stamp(t: float) -> Time:
        sec = int(t)
        return Time(sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)

    def camera_info(st) -> CameraInfo:
        ci = CameraInfo()
        ci.header.stamp, ci.header.frame_id = st, "right_hand_camera_optical"
        ci.width, ci.height = cam.width, cam.height
        ci.distortion_model = "plumb_bob"
        ci.d = [0.0] * 5
        ci.k, ci.p = cam.k(), cam.p()
        ci.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        return ci

    # Callbacks run on this thread, between physics steps (see pump() above): pybullet and the rclpy node
    # are only ever touched from one thread, and nothing is spinning when the node is destroyed.
    def reject(what):
        log.error(f"rejected {what}")
        dropped["n"] += 1

    def on_trajectory(msg: JointTrajectory):
        start = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        now = scene.sim_time
        t0 = start if start > now else now
        pts = [(p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 + (t0 - now), list(p.positions), list(p.velocities))
               for p in msg.points]
        try:
            follower.set(now, scene.joint_positions(), list(msg.joint_names), pts)
        except ValueError as e:
            reject(f"joint trajectory: {e}")

    def on_gripper(msg: GripperCommand):
        if not (math.isfinite(msg.position) and math.isfinite(msg.force_limit)):
            return reject(f"gripper command ({msg.position}, {msg.force_limit}): not finite")
        scene.set_gripper(msg.position, msg.force_limit)

    def on_displace(m: Pose2D):
        if not all(math.isfinite(v) and abs(v) < 10.0 for v in (m.x, m.y, m.theta)):
            return reject(f"displacement ({m.x}, {m.y}, {m.theta}): want finite metres and radians")
        scene.displace_object(m.x, m.y, m.theta)
        log.info(f"object displaced by ({m.x:.3f}, {m.y:.3f}) m, {math.degrees(m.theta):.1f} deg")
        publish_ground_truth(stamp(scene.sim_time))

    def fill_pose(m, pos, orn):
        m.position.x, m.position.y, m.position.z = map(float, pos)
        m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = map(float, orn)

    def on_reset(req, resp):
        try:
            if req.objects:
                poses = [(p.x, p.y, p.theta) for p in req.object_poses] or None
                got = scene.reset_many(req.seed, list(req.objects), poses=poses)
            else:
                pose = (req.object_pose.x, req.object_pose.y, req.object_pose.theta) if req.use_pose else None
                got = scene.reset(seed=req.seed, obj=req.object_urdf or req.object_type or P["object"], pose=pose,
                                  with_marker=req.with_marker, marker_id=req.marker_id)
        except SceneError as e:
            resp.success, resp.message = False, str(e)
            resp.object_height = float("nan")
            log.error(f"reset refused: {e}")
            return resp
        follower.clear()
        for (body, _), (name, pos, orn) in zip(scene.bodies, scene.objects_state()):
            resp.object_names.append(name)
            m = Pose()
            fill_pose(m, pos, orn)
            resp.poses.append(m)
            h = scene.body_top_height(body)
            resp.object_heights.append(float("nan") if h is None else h)
        got = scene.object_pose()
        names = ", ".join(resp.object_names) or scene.object_name
        resp.success, resp.message = True, f"scene reset: {names} seed {req.seed}"
        resp.object_name = scene.object_name
        resp.object_height = float("nan")
        if got is not None:
            fill_pose(resp.pose, *got)
            resp.object_height = resp.object_heights[0]
        log.info(resp.message)
        publish_ground_truth(stamp(scene.sim_time))
        return resp

    node.create_subscription(JointTrajectory, "/robot/limb/right/joint_command", on_trajectory, reliable)
    node.create_subscription(GripperCommand, "/robot/end_effector/right_gripper/command", on_gripper, reliable)
    node.create_service(ResetScene, "/sim/reset", on_reset)

    def on_view(req, resp):
        resp.stamp = stamp(scene.sim_time)
        for name, n, u, v, clear, touches in scene.view_truth():
            resp.board_clearance_px.append(clear)
            resp.touches_other.append(touches)
            resp.names.append(name)
            resp.area_px.append(n)
            resp.centroid_u.append(u)
            resp.centroid_v.append(v)
        return resp

    node.create_service(ViewTruth, "/sim/ground_truth/view", on_view)
    # tests knock the object aside through this (dx, dy in the base frame, dtheta about z)
    node.create_subscription(Pose2D, "/sim/displace_object", on_displace, reliable)

    def publish_ground_truth(st):
        every_one = SceneObjects()
        every_one.header.stamp, every_one.header.frame_id = st, "world"
        for (body, _), (name, pos, orn), jaws in zip(scene.bodies, scene.objects_state(), scene.jaw_region_hits()):
            every_one.names.append(name)
            m = Pose()
            fill_pose(m, pos, orn)
            every_one.poses.append(m)
            every_one.on_board.append(scene.on_board(body))
            every_one.in_jaws.append(jaws)
        pub_gt_all.publish(every_one)
        pose = scene.object_pose()
        if pose is None:
            return
        m = PoseStamped()
        m.header.stamp, m.header.frame_id = st, "world"
        (m.pose.position.x, m.pose.position.y, m.pose.position.z) = map(float, pose[0])
        (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w) = map(float, pose[1])
        pub_gt.publish(m)

    dt = 1.0 / cfg.physics_hz

    def every(hz):
        return steps_per_sample(cfg.physics_hz, hz)[0]

    # commands, service calls and parameter sets are read at command_hz of sim time (48 Hz: within 21 ms); each
    # read costs about 1 ms of rclpy's wait-set handling
    n_pump = every(P["command_hz"])
    n_clock, n_js, n_cam = every(P["clock_hz"]), every(P["joint_state_hz"]), every(P["camera_hz"])
    n_grip, n_wrench, n_gt = every(P["gripper_state_hz"]), every(P["wrench_hz"]), every(P["ground_truth_hz"])
    keep = KeepUp(P["keep_up_topics"], P["keep_up_lag_frames"])
    watched = {}  # topic -> its subscription, made once the topic's type is known from the graph
    live = set()  # watched topics that have a publisher now

    def stamp_ns(h) -> int:
        return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec

    def refresh_watch():
        """Subscribes each keep-up topic once a publisher shows its type, and notes which have publishers."""
        types = dict(node.get_topic_names_and_types())
        for t in keep.topics:
            if t in watched or t not in types:
                continue
            try:
                pkg, kind, name = types[t][0].split("/")
                cls = getattr(__import__(f"{pkg}.{kind}", fromlist=[name]), name)
            except (ImportError, AttributeError, ValueError) as e:
                log.warning(f"keep_up_topics: cannot watch {t} ({types[t][0]}): {e}")
                watched[t] = None
                continue
            if "header" not in cls.get_fields_and_field_types():
                log.warning(f"keep_up_topics: {t} ({types[t][0]}) has no header stamp: not watched")
                watched[t] = None
                continue
            # the publishers' own reliability: a best-effort reader makes a reliable RustDDS writer keep samples
            qos = topic_qos(node, t)
            watched[t] = node.create_subscription(cls, t, lambda m, t=t: keep.answered(t, stamp_ns(m.header)), qos)
        live.clear()
        live.update(t for t, s in watched.items() if s is not None and node.count_publishers(t) > 0)

    def keep_up():
        """Waits (callbacks running) until the graph has answered the due frame, at most keep_up_timeout_s."""
        behind = keep.behind(live)
        if not behind:
            return
        t0 = time.monotonic()
        while behind and time.monotonic() - t0 < P["keep_up_timeout_s"] and rclpy.ok():
            pump(wait_s=0.002)
            behind = keep.behind(live)
        keep.waited(time.monotonic() - t0)
        if behind:
            keep.stalled(behind)
            n = sum(keep.stalls.values())
            if n <= 20 or n % 100 == 0:
                log.warning(f"the graph did not keep up with the camera: no answer to the frame of "
                            f"{keep.due() / 1e9:.2f} s on {', '.join(behind)} within {P['keep_up_timeout_s']:.1f} s "
                            f"({n} stalls so far); not waiting on them until they catch up")

    log.info(f"sim_bridge up: {scene.object_name} seed {P['seed']}, camera {cam.width}x{cam.height} @ {P['camera_hz']} Hz "
             f"({cfg.renderer} renderer), fx={cam.fx:.2f} cx={cam.cx:.2f} cy={cam.cy:.2f}, physics {cfg.physics_hz} Hz")
    win_wall, win_sim, frames, render_s, win_wait = time.monotonic(), scene.sim_time, 0, 0.0, 0.0
    win_reused = scene.renders_reused
    next_diag = time.monotonic() + P["diagnostics_period_s"]
    next_watch = time.monotonic()
    try:
        while rclpy.ok():
            if scene.steps % n_pump == 0:
                pump()
            target = follower.sample(scene.sim_time)
            if target is not None:
                scene.set_arm_target(target)
            scene.step()
            k = scene.steps
            st = stamp(scene.sim_time)
            if k % n_clock == 0:
                pub_clock.publish(Clock(clock=st))
            if k % n_js == 0:
                names, pos, vel, eff = scene.joint_states()
                js = JointState(name=names, position=pos, velocity=vel, effort=eff)
                js.header.stamp = st
                pub_js.publish(js)
            if k % n_grip == 0:
                g = scene.gripper_state()
                gm = GripperState(**g)
                gm.header.stamp, gm.header.frame_id = st, "right_gripper"
                pub_grip.publish(gm)
            if k % n_wrench == 0:
                (fx, fy, fz), (tx, ty, tz) = scene.wrench()
                w = WrenchStamped()
                w.header.stamp, w.header.frame_id = st, "right_hand"
                w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = fx, fy, fz
                w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = tx, ty, tz
                pub_wrench.publish(w)
            if k % n_gt == 0:
                publish_ground_truth(st)
            if k % n_cam == 0:
                if time.monotonic() >= next_watch:
                    refresh_watch()
                    next_watch = time.monotonic() + 1.0
                keep_up()
                t = time.monotonic()
                bgr = scene.render()
                render_s += time.monotonic() - t
                img = Image(height=cam.height, width=cam.width, encoding="bgr8", is_bigendian=0, step=cam.width * 3)
                img.header.stamp, img.header.frame_id = st, "right_hand_camera_optical"
                img.data = bgr.tobytes()
                pub_info.publish(camera_info(st))
                pub_img.publish(img)
                keep.frame_sent(stamp_ns(img.header))
                frames += 1
            now = time.monotonic()
            if now >= next_diag:
                wall = max(1e-9, now - win_wall)
                rtf_now = (scene.sim_time - win_sim) / wall
                target = rtf["target"]
                waited = keep.wait_s - win_wait
                behind_now = [t for t in keep.topics if t in live and t in keep.skipped]
                ok = (target == 0 or rtf_now >= 0.95 * target) and not behind_now
                d = DiagnosticArray()
                d.header.stamp = st
                why = f"; not keeping up: {', '.join(behind_now)}" if behind_now else ""
                status = DiagnosticStatus(level=DiagnosticStatus.OK if ok else DiagnosticStatus.WARN,
                                          name="sim_bridge: simulation", hardware_id="pybullet",
                                          message=f"real-time factor {rtf_now:.2f} (target {target or 'max'}){why}")
                status.values = [KeyValue(key="real_time_factor", value=f"{rtf_now:.3f}"),
                                 KeyValue(key="real_time_factor_target", value=str(target or "max")),
                                 KeyValue(key="sim_time", value=f"{scene.sim_time:.3f}"),
                                 KeyValue(key="camera_frames", value=str(frames)),
                                 KeyValue(key="dropped_inputs", value=str(dropped["n"])),
                                 KeyValue(key="camera_rate_hz", value=f"{frames / max(1e-9, scene.sim_time - win_sim):.2f}"),
                                 KeyValue(key="render_ms_mean", value=f"{1000 * render_s / max(1, frames):.1f}"),
                                 KeyValue(key="frames_render_reused", value=str(scene.renders_reused - win_reused)),
                                 KeyValue(key="wall_share_render", value=f"{render_s / wall:.3f}"),
                                 KeyValue(key="wall_share_keep_up_wait", value=f"{waited / wall:.3f}"),
                                 KeyValue(key="keep_up_topics_live", value=str(len(live))),
                                 KeyValue(key="keep_up_waits", value=str(keep.waits)),
                                 KeyValue(key="renderer", value=cfg.renderer)]
                status.values += [KeyValue(key=f"keep_up_stalls{t}", value=str(n)) for t, n in keep.stalls.items()]
                d.status = [status]
                pub_diag.publish(d)
                log.info(f"real-time factor {rtf_now:.2f}, sim time {scene.sim_time:.1f} s, "
                         f"render {1000 * render_s / max(1, frames):.0f} ms/frame ({100 * render_s / wall:.0f} % of wall, "
                         f"{scene.renders_reused - win_reused} of {frames} reused), "
                         f"waiting on the graph {100 * waited / wall:.0f} %")
                win_wall, win_sim, frames, render_s, win_wait = now, scene.sim_time, 0, 0.0, keep.wait_s
                win_reused = scene.renders_reused
                next_diag = now + P["diagnostics_period_s"]
            if rtf["target"] > 0:
                if rtf.get("anchor") is None:
                    rtf["anchor"] = (time.monotonic(), scene.sim_time)
                wall0, sim0 = rtf["anchor"]
                ahead = (scene.sim_time - sim0) / rtf["target"] - (time.monotonic() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
                elif ahead < -0.5:  # fell behind: do not try to catch up in a burst
                    rtf["anchor"] = (time.monotonic() - (scene.sim_time - sim0) / rtf["target"], sim0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as e:  # a publish after Ctrl-C shut the context down ends the loop quietly
        if rclpy.ok():
            raise
        del e
    finally:
        executor.shutdown(timeout_sec=0.0)
        scene.close()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
