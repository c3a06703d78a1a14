"""The free-running simulator over real DDS: at real_time_factor max, sim_bridge (real pybullet) holds each camera
frame until the perception topics have answered the last ones, so a slow node slows the simulation instead of
missing frames; a node that stops answering costs one bounded wait, shows on /diagnostics, and the clock goes on.

The slow node is this test's rclpy participant answering on contour's topic (/pincer/object/observation, one of
sim_bridge's default keep_up_topics) at most 4 times a second of wall time, slower than the simulator renders."""
import time

from conftest import start_graph

OBS = "/pincer/object/observation"
PERIOD_NS = 100_000_000  # the camera at 10 Hz of sim time (config/scene.yaml camera_hz)


def ns(t):
    """A builtin_interfaces/Time in nanoseconds."""
    return t.sec * 1_000_000_000 + t.nanosec


def sim_values(diags):
    """The newest sim_bridge status from /diagnostics as a dict of its values, with level and message."""
    for d in reversed(diags):
        for s in d.status:
            if s.name.startswith("sim_bridge: simulation"):
                level = s.level[0] if isinstance(s.level, bytes) else int(s.level)
                return dict({kv.key: kv.value for kv in s.values}, level=level, message=s.message)
    return None


def set_param(probe, name, value):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    cli = probe.node.create_client(SetParameters, "/sim_bridge/set_parameters")
    assert cli.wait_for_service(timeout_sec=10.0)
    v = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value) if isinstance(value, str) else \
        ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))
    fut = cli.call_async(SetParameters.Request(parameters=[Parameter(name=name, value=v)]))
    probe.spin(10.0, until=fut.done)
    assert fut.done()
    return fut.result().results[0]


def test_the_simulator_waits_for_a_slow_node_and_goes_on_without_a_dead_one(probe):
    g = start_graph(["sim_bridge"], overrides=[("sim_bridge", "real_time_factor:=max"), ("sim_bridge", "keep_up_timeout_s:=1.0")])
    try:
        from diagnostic_msgs.msg import DiagnosticArray
        from pincer_msgs.msg import ObjectObservation
        from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Image
        frames, diags, clock = [], [], [0]
        node = probe.node
        node.create_subscription(Image, "/cameras/right_hand_camera/image_raw", lambda m: frames.append(ns(m.header.stamp)), qos_profile_sensor_data)
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
        node.create_subscription(Clock, "/clock", lambda m: clock.__setitem__(0, ns(m.clock)), QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        pub = node.create_publisher(ObjectObservation, OBS, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))

        # answer the newest frame, one every 0.25 s of wall time at most (a slow node whose reader queue keeps the
        # newest frame, as the perception nodes' do); note how far the camera ran ahead of the answers
        answered, ahead = [], []
        next_answer = time.monotonic()
        t_end = time.monotonic() + 12.0
        while time.monotonic() < t_end:
            probe.ex.spin_once(timeout_sec=0.02)
            if frames and answered:
                ahead.append(frames[-1] - answered[-1])
            if frames and (not answered or frames[-1] > answered[-1]) and time.monotonic() >= next_answer:
                m = ObjectObservation()
                m.header.stamp.sec, m.header.stamp.nanosec = divmod(frames[-1], 1_000_000_000)
                pub.publish(m)
                answered.append(frames[-1])
                next_answer = time.monotonic() + 0.25
        assert len(answered) >= 20, f"only {len(answered)} answers: the simulator did not wait and run on"
        # once the simulator watches the topic (it subscribes when it sees its publisher), the camera stays within
        # keep_up_lag_frames (1) + 1 frames of the slow node's last answer; unpaced, the simulator renders 2-3 times
        # as fast as the node answers and runs away from it
        settled = ahead[len(ahead) // 2:]
        assert max(settled) <= 2 * PERIOD_NS + PERIOD_NS // 2, f"camera ran {max(settled) / 1e9:.2f} s ahead of the answers"
        v = sim_values(diags)
        assert v is not None and v["real_time_factor_target"] == "max", v
        assert int(v["keep_up_waits"]) > 0 and int(v["keep_up_topics_live"]) == 1, v
        # the watcher reads the topic as reliably as its publisher writes it: a best-effort reader would make a
        # reliable RustDDS writer (contour's, in the graph) keep every sample it sends (pincer_sim.qos)
        watch = [i for i in node.get_subscriptions_info_by_topic(OBS) if i.node_name == "sim_bridge"]
        assert watch and all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in watch), watch

        # the node stops answering: one wait of keep_up_timeout_s, then the clock goes on, and /diagnostics says why
        t_stop = clock[0]
        probe.spin(6.0)
        assert clock[0] - t_stop > 10 * PERIOD_NS, f"the clock moved {(clock[0] - t_stop) / 1e9:.2f} s in 6 s of wall after the node fell silent"
        v = sim_values(diags)
        assert int(v[f"keep_up_stalls{OBS}"]) >= 1 and OBS in v["message"] and v["level"] == 1, v

        # the real-time factor target changes at run time; a wrong value is refused with the reason
        r = set_param(probe, "real_time_factor", 2.0)
        assert r.successful, r.reason
        r = set_param(probe, "real_time_factor", "fast")
        assert not r.successful and "positive number or 'max'" in r.reason, r.reason
        probe.spin(3.0)
        assert sim_values(diags)["real_time_factor_target"] == "2.0"
    finally:
        g.stop()
    assert not [n for n, rc in g.dead().items() if rc not in (0, -2, 130)], "".join(g.lines["sim_bridge"][-30:])
