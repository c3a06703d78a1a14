"""The whole graph across processes over real DDS: contract, camera rate, trajectory -> arm -> /tf."""

import numpy as np
import pybullet as pb
import pytest

from conftest import ROOT, action_result, ik_look_down, start_graph

CONTRACT = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/robot/joint_states": "sensor_msgs/msg/JointState",
    "/cameras/right_hand_camera/image_raw": "sensor_msgs/msg/Image",
    "/cameras/right_hand_camera/camera_info": "sensor_msgs/msg/CameraInfo",
    "/robot/limb/right/joint_command": "trajectory_msgs/msg/JointTrajectory",
    "/robot/end_effector/right_gripper/state": "pincer_msgs/msg/GripperState",
    "/robot/end_effector/right_gripper/command": "pincer_msgs/msg/GripperCommand",
    "/robot/limb/right/wrench": "geometry_msgs/msg/WrenchStamped",
    "/sim/ground_truth/object_pose": "geometry_msgs/msg/PoseStamped",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/pincer/camera/image": "sensor_msgs/msg/Image",
    "/pincer/camera/camera_info": "sensor_msgs/msg/CameraInfo",
}
NODES = ["sim_bridge", "state_publisher", "camera_ingest"]


@pytest.fixture
def graph(probe):
    # The probe's participant joins once every node is up (conftest.start_graph waits, the probe is lazy): one
    # that started with ros2-client nodes could miss their writers before their discovery settle (docs/faults.md).
    g = start_graph(NODES)
    yield g
    g.stop()
    assert not [n for n, rc in g.dead().items() if rc not in (0, -2, 130)], {n: "".join(g.lines[n][-20:]) for n in NODES}


def tf_lookup(static, dynamic, parent, child):
    """Compose TransformStamped edges (child -> (parent, 4x4)) from child up to parent."""
    edges = {**static, **dynamic}
    t = np.eye(4)
    cur = child
    while cur != parent:
        par, m = edges[cur]
        t = m @ t
        cur = par
    return t


def to_mat(tr):
    x, y, z, w = tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w
    m = np.eye(4)
    m[:3, :3] = np.array(pb.getMatrixFromQuaternion([x, y, z, w])).reshape(3, 3)
    m[:3, 3] = [tr.translation.x, tr.translation.y, tr.translation.z]
    return m


def test_graph_contract_rate_and_trajectory(probe, graph):
    from sensor_msgs.msg import Image, JointState
    from tf2_msgs.msg import TFMessage
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from rclpy.qos import QoSProfile, DurabilityPolicy, ReliabilityPolicy, qos_profile_sensor_data

    # every node and every topic of the contract with the right type
    def missing():
        names = {n for n, _ in probe.node.get_node_names_and_namespaces()}
        topics = dict(probe.node.get_topic_names_and_types())
        return (sorted(set(NODES) - names), {t: (ty, topics.get(t)) for t, ty in CONTRACT.items() if ty not in topics.get(t, [])})
    assert probe.spin(30, lambda: missing() == ([], {})), (missing(), {n: "".join(graph.lines[n][-10:]) for n in NODES})

    # camera rate, measured on sim time stamps (the contract: 10 Hz) on both the raw and the checked stream
    raw, checked = [], []
    probe.node.create_subscription(Image, "/cameras/right_hand_camera/image_raw", lambda m: raw.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9), qos_profile_sensor_data)
    probe.node.create_subscription(Image, "/pincer/camera/image", lambda m: checked.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.width, m.height, m.encoding)), qos_profile_sensor_data)
    probe.spin(20, lambda: len(raw) >= 31 and len(checked) >= 31)
    assert len(raw) >= 31 and len(checked) >= 31, (len(raw), len(checked))
    rate = (len(raw) - 1) / (raw[-1] - raw[0])
    assert abs(rate - 10.0) < 0.5, rate
    crate = (len(checked) - 1) / (checked[-1][0] - checked[0][0])
    assert abs(crate - 10.0) < 1.0, crate
    assert checked[-1][1:] == (640, 400, "bgr8")

    # a trajectory over DDS moves the arm; /tf follows (compared with pybullet FK at the reported joint state)
    static, dynamic, js = {}, {}, []
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    probe.node.create_subscription(TFMessage, "/tf_static", lambda m: static.update({t.child_frame_id: (t.header.frame_id, to_mat(t.transform)) for t in m.transforms}), latched)
    probe.node.create_subscription(TFMessage, "/tf", lambda m: dynamic.update({t.child_frame_id: (t.header.frame_id, to_mat(t.transform)) for t in m.transforms}), 50)
    probe.node.create_subscription(JointState, "/robot/joint_states", lambda m: js.append(m), 10)
    pub = probe.node.create_publisher(JointTrajectory, "/robot/limb/right/joint_command", 10)
    probe.spin(3, lambda: "base" in static and js)
    assert js and "right_hand" in static
    start = dict(zip(js[-1].name, js[-1].position))
    target = [start["right_s0"] - 0.25, start["right_s1"] + 0.15, start["right_e0"], start["right_e1"] - 0.2,
              start["right_w0"], start["right_w1"] + 0.2, start["right_w2"] + 0.5]
    names = ["right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2"]
    tr = JointTrajectory(joint_names=names)
    pt = JointTrajectoryPoint(positions=target)
    pt.time_from_start.sec = 2
    tr.points = [pt]
    probe.spin(1.0)
    pub.publish(tr)
    probe.spin(12, lambda: js and max(abs(dict(zip(js[-1].name, js[-1].position))[n] - t) for n, t in zip(names, target)) < 0.01)
    last = dict(zip(js[-1].name, js[-1].position))
    assert max(abs(last[n] - t) for n, t in zip(names, target)) < 0.01, (last, target)
    # let /tf catch up with the latest joint state, then compare with pybullet's FK at those joints
    js.clear(); probe.spin(1.0, lambda: len(js) > 5)
    q = dict(zip(js[-1].name, js[-1].position))
    probe.spin(0.3)
    c = pb.connect(pb.DIRECT)
    try:
        rob = pb.loadURDF(f"{ROOT}/urdf/baxter_right_arm.urdf", basePosition=[0, 0, 0.93], useFixedBase=True, physicsClientId=c)
        index = {pb.getJointInfo(rob, j, physicsClientId=c)[12].decode(): j for j in range(pb.getNumJoints(rob, physicsClientId=c))}
        for j in range(pb.getNumJoints(rob, physicsClientId=c)):
            n = pb.getJointInfo(rob, j, physicsClientId=c)[1].decode()
            if n in q:
                pb.resetJointState(rob, j, q[n], physicsClientId=c)
        for link in ["right_gripper", "right_hand_camera_optical"]:
            want = np.array(pb.getLinkState(rob, index[link], computeForwardKinematics=True, physicsClientId=c)[4])
            got = tf_lookup(static, dynamic, "world", link)[:3, 3]
            assert np.linalg.norm(got - want) < 1e-3, (link, got, want)
    finally:
        pb.disconnect(c)


def clock_at(ns):
    """A rosgraph_msgs/Clock message at `ns` nanoseconds of sim time."""
    from rosgraph_msgs.msg import Clock
    c = Clock()
    c.clock.sec, c.clock.nanosec = divmod(ns, 1_000_000_000)
    return c


def tick_clock_and_arm(probe, also=lambda stamp: None):
    """The probe as a simulator that runs but drives nothing: /clock at real time from 1 s and the arm's joint
    states (the camera straight down over (0.6, -0.2) at 0.3 m) every 10 ms; `also(stamp)` publishes more."""
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    names, q = ik_look_down((0.6, -0.2, 0.3), 0.0)
    t = {"ns": 1_000_000_000}
    clock = probe.node.create_publisher(Clock, "/clock", 10)
    joints = probe.node.create_publisher(JointState, "/robot/joint_states", 10)

    def tick():
        t["ns"] += 10_000_000
        c = clock_at(t["ns"])
        clock.publish(c)
        js = JointState(name=names, position=q)
        js.header.stamp = c.clock
        joints.publish(js)
        also(c.clock)
    probe.node.create_timer(0.01, tick)


def send_goal_spinning(probe, action, kind, goal):
    """The result of `launch_scripts/ros2 action send_goal` (as YAML), the probe spinning (its timers publishing)
    until it ends, at most 120 s."""
    import subprocess

    cmd = [f"{ROOT}/launch_scripts/ros2", "action", "send_goal", action, kind, goal]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    probe.spin(120, lambda: p.poll() is not None)
    if p.poll() is None:
        p.kill()
    out, err = p.communicate(timeout=10)
    assert p.returncode == 0, (out[-2000:], err[-2000:])
    return action_result(out)


def test_motion_without_the_arms_driver_says_what_is_missing(probe):
    """motion with joint states and a clock but no subscriber on the trajectory topic (no sim_bridge): a goal
    fails naming the topic nobody reads, instead of sending a trajectory that is lost."""
    g = start_graph(["motion"])
    try:
        tick_clock_and_arm(probe)
        probe.spin(2.0)
        # the camera is straight down over (0.6, -0.2) at 0.3 m; the goal is 5 cm above (without the check the
        # trajectory goes out to nobody and the goal ends "did not arrive")
        goal = "{frame_id: base, tip: right_hand_camera_optical, pose: {position: {x: 0.6, y: -0.2, z: 0.35}, orientation: {x: 1.0, y: 0.0, z: 0.0, w: 0.0}}}"
        res = send_goal_spinning(probe, "/pincer/motion", "pincer_msgs/action/Motion", goal)
        assert res["outcome"] == "failed", res
        assert "nothing subscribes to /robot/limb/right/joint_command" in res["message"], res
    finally:
        g.stop()


def test_a_trial_without_the_grippers_driver_names_the_command_nobody_reads(probe):
    """grasp_exec with a clock, joint states and gripper states but nothing subscribed to the gripper's commands
    (a gripper driver that is gone): the trial ends node_lost naming the command topic, instead of commands that
    are lost and read as a gripper that did as it was told."""
    from pincer_msgs.msg import GripperState

    g = start_graph(["grasp_exec"])
    try:
        state = probe.node.create_publisher(GripperState, "/robot/end_effector/right_gripper/state", 10)

        def gripper(stamp):
            # an open, resting gripper: what sim_bridge reports when no command reaches it
            m = GripperState(position=0.056, max_position=0.056, max_force=40.0, force_limit=40.0)
            m.header.stamp = stamp
            state.publish(m)
        tick_clock_and_arm(probe, gripper)
        probe.spin(2.0)
        res = send_goal_spinning(probe, "/pincer/trial", "pincer_msgs/action/Trial", "{trial_id: no_gripper}")
        assert res["reason"] == "node_lost", res
        assert "nothing subscribes to /robot/end_effector/right_gripper/command" in res["message"], res
        assert "stage check_reach" in res["message"], res
        # the safe stop does not claim an opening that no command reached
        assert "gripper open" not in res["message"], res
    finally:
        g.stop()


def test_a_reader_that_hears_nothing_from_a_discovered_simulator_stream_subscribes_again(probe):
    """A node's reader of a stream the simulator always publishes (/clock, the camera) that hears nothing for 5 s
    of wall time while discovery knows a publisher of it is made again (a reader that missed a simulator's writer
    never hears it otherwise), and not while none is known; the new readers work: camera_ingest's /diagnostics
    stamps follow the clock published afterwards, and a frame published afterwards is forwarded."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import CameraInfo, Image

    again = "subscribing to /clock again"
    g = start_graph(["camera_ingest"])
    try:
        log = lambda: "".join(g.lines["camera_ingest"])  # noqa: E731
        probe.spin(7.0)
        assert again not in log(), log()[-2000:]
        clock = probe.node.create_publisher(Clock, "/clock", 10)  # discovered, silent
        assert probe.spin(20.0, lambda: again in log()), log()[-2000:]
        stamps = []
        probe.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: stamps.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9), 10)
        t = {"ns": 50_000_000_000}

        def tick():
            t["ns"] += 10_000_000
            clock.publish(clock_at(t["ns"]))
        probe.node.create_timer(0.01, tick)
        assert probe.spin(15.0, lambda: stamps and stamps[-1] >= 50.0), (stamps[-5:], log()[-2000:])
        # the camera: a silent publisher pair, then one good frame
        again = "subscribing to /cameras/right_hand_camera/image_raw again"
        assert again not in log(), log()[-2000:]
        pimg = probe.node.create_publisher(Image, "/cameras/right_hand_camera/image_raw", qos_profile_sensor_data)
        pinfo = probe.node.create_publisher(CameraInfo, "/cameras/right_hand_camera/camera_info", qos_profile_sensor_data)
        assert probe.spin(20.0, lambda: again in log()), log()[-2000:]
        out = []
        probe.node.create_subscription(Image, "/pincer/camera/image", out.append, qos_profile_sensor_data)
        assert probe.spin(15, lambda: pimg.get_subscription_count() > 0 and pinfo.get_subscription_count() > 0)
        probe.spin(1.0)
        w, h = 64, 40
        ci = CameraInfo(width=w, height=h, distortion_model="plumb_bob")
        ci.header.stamp, ci.header.frame_id = clock_at(t["ns"]).clock, "right_hand_camera_optical"
        ci.k = [50.0, 0.0, 32.0, 0.0, 50.0, 20.0, 0.0, 0.0, 1.0]
        im = Image(width=w, height=h, encoding="bgr8", step=w * 3, data=bytes([7]) * (w * 3 * h))
        im.header = ci.header
        pinfo.publish(ci)
        probe.spin(0.05)
        pimg.publish(im)
        assert probe.spin(5.0, lambda: out), log()[-2000:]
        assert out[0].header.stamp == ci.header.stamp and out[0].data[0] == 7
    finally:
        g.stop()
