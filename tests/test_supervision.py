"""launch's supervision over real processes and DDS: a killed node is restarted, the restart is logged to /rosout
and counted on /diagnostics, an rclpy participant that was already running sees the new process's data, and
the restart limit and --no-respawn stop the graph."""
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from conftest import ROOT, Launch

sys.path.insert(0, os.path.join(ROOT, "launch_scripts"))
from pincer_launch import Graph, Respawn, load_policy, process_cpu_seconds  # noqa: E402

# no simulator: state_publisher's latched /tf_static is data that a new process publishes again at once
NODES = ["state_publisher", "contour"]
WALL = [f"{n}:use_sim_time:=false" for n in NODES]


def launch(tmp_path, *extra, nodes=None):
    """launch of `nodes`, or of NODES on wall time."""
    sets = [] if nodes else [a for w in WALL for a in ("--set", w)]
    return Launch(tmp_path, nodes or NODES, *sets, *extra)


def test_launch_config_is_checked(tmp_path):
    p = load_policy()
    assert isinstance(p["motion"], Respawn) and p["motion"].respawn
    f = tmp_path / "l.yaml"
    f.write_text("defaults: {respawn_delay_s: 1.0, max_restarts_per_minute: 2}\nnodes: {motion: {respawn: false}}\n")
    p = load_policy(str(f))
    assert not p["motion"].respawn and p["contour"].respawn_delay_s == 1.0 and p["contour"].max_restarts_per_minute == 2
    assert p["contour"].delay(0) == 1.0 and p["contour"].delay(1) == 2.0 and p["contour"].delay(5) == p["contour"].respawn_delay_max_s
    for bad, why in [("nodes: {motor: {}}", "unknown node"), ("defaults: {respwan: true}", "unknown keys"),
                     ("defaults: {respawn_delay_s: -1}", "respawn_delay_s"), ("defaults: {respawn: 3}", "true or false"),
                     ("other: 1", "unknown sections"), ("defaults: [", "launch config")]:
        f.write_text(bad)
        with pytest.raises(ValueError, match=why):
            load_policy(str(f))
    r = subprocess.run([os.path.join(ROOT, "launch_scripts", "launch"), "--launch-config", str(f)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "launch config" in r.stderr


def test_a_killed_node_is_restarted_and_seen_by_a_running_participant(tmp_path, probe):
    from diagnostic_msgs.msg import DiagnosticArray
    from rcl_interfaces.msg import Log
    from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy
    from tf2_msgs.msg import TFMessage
    lim = tmp_path / "launch.yaml"
    lim.write_text("defaults: {respawn_delay_s: 0.2, max_restarts_per_minute: 2}\n")
    g = launch(tmp_path, "--launch-config", str(lim))
    try:
        assert g.wait_for("state_publisher up", 60) and g.wait_for("contour up", 60), "".join(g.out[-30:])
        statics, logs, diags = [], [], {}
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        probe.node.create_subscription(TFMessage, "/tf_static", statics.append, latched)
        probe.node.create_subscription(Log, "/rosout", lambda m: logs.append(m) if m.name == "pincer_launch" else None, 50)

        def on_diag(m):
            for s in m.status:
                if s.name.startswith("pincer_launch: "):
                    diags[s.name.split(": ", 1)[1]] = {kv.key: kv.value for kv in s.values}
        probe.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
        assert probe.spin(20, lambda: statics and len(diags) == 2), (len(statics), diags)
        assert diags["state_publisher"]["state"] == "running" and diags["state_publisher"]["restarts"] == "0"
        old = int(diags["state_publisher"]["pid"])
        first = len(statics)

        # the probe is running when the node dies and when its new process starts
        os.kill(old, signal.SIGKILL)
        mark = len(g.out)
        assert g.wait_for("state_publisher restarted", 20, mark), "".join(g.out[mark:])
        assert probe.spin(20, lambda: diags["state_publisher"]["restarts"] == "1" and len(statics) > first), (diags, len(statics))
        new = int(diags["state_publisher"]["pid"])
        assert new != old and diags["state_publisher"]["last_exit_code"] == str(-signal.SIGKILL)
        assert probe.spin(10, lambda: any("restarted" in m.msg for m in logs)), [m.msg for m in logs]
        assert any("state_publisher exited with -9" in m.msg for m in logs), [m.msg for m in logs]
        # the new process's writer under its node name, as a user's `ros2 topic info` sees it
        assert probe.spin(20, lambda: "state_publisher" in {i.node_name for i in probe.node.get_publishers_info_by_topic("/tf_static")})

        # past the limit (2 restarts a minute) the graph stops with a non-zero status
        for _ in range(2):
            mark = len(g.out)
            pid = int(diags["state_publisher"]["pid"])
            os.kill(pid, signal.SIGKILL)
            assert g.wait_for("restarted", 20, mark) or g.wait_for("not restarting", 1, mark), "".join(g.out[mark:])
            probe.spin(3, lambda: diags["state_publisher"]["pid"] != str(pid))
        assert g.wait_for("stopping the graph", 20), "".join(g.out[-20:])
        assert g.p.wait(30) == 1
    finally:
        g.stop()


def test_a_restarted_simulator_carries_the_graphs_clock_on(tmp_path, probe):
    """sim_bridge killed under a running graph: launch restarts it alone, with its clock starting past the
    newest /clock (start_time_s), so a running participant never sees time go back and motion's clock filter
    takes the new clock at once rather than as a new simulator's."""
    from rosgraph_msgs.msg import Clock
    from rclpy.qos import qos_profile_sensor_data
    g = launch(tmp_path, nodes=["sim_bridge", "motion"])
    try:
        assert g.wait_for("sim_bridge up", 90) and g.wait_for("motion up", 60), "".join(g.out[-30:])
        seen = []
        probe.node.create_subscription(Clock, "/clock", lambda m: seen.append(m.clock.sec + m.clock.nanosec * 1e-9),
                                       qos_profile_sensor_data)
        assert probe.spin(30, lambda: seen and seen[-1] > 2.0), seen[-3:]
        pid = int(subprocess.run(["pgrep", "-P", str(g.p.pid), "-f", "sim_bridge.py"], capture_output=True, text=True).stdout.split()[0])
        os.kill(pid, signal.SIGKILL)
        killed_at = len(seen)
        mark = len(g.out)
        assert g.wait_for("sim_bridge restarted", 20, mark) and g.wait_for("sim_bridge up", 90, mark), "".join(g.out[mark:])
        line = next(x for x in g.out[mark:] if "sim_bridge restarted" in x)
        start = float(line.split("start_time_s:=")[1].split()[0])
        assert probe.spin(30, lambda: seen[-1] > start + 1.0), (start, seen[-3:])
        before = max(seen[:killed_at])
        after = [t for t in seen[killed_at:] if t >= start]
        assert start > before > 2.0 and after, (before, start, seen[killed_at:killed_at + 5])
        # every sample after the kill is either the old simulator's last ones or the new one's, never behind them
        assert all(t >= before for t in seen[killed_at:]), [t for t in seen[killed_at:] if t < before][:5]
        assert "a new simulator" not in (tmp_path / "motion.log").read_text()
    finally:
        g.stop()


def test_no_respawn_stops_the_graph(tmp_path):
    g = launch(tmp_path, "--no-respawn")
    try:
        assert g.wait_for("contour up", 60), "".join(g.out[-30:])
        pid = g.pid_of("contour")
        assert pid, "".join(g.out[-30:])
        os.kill(pid, signal.SIGKILL)
        assert g.p.wait(30) == 1
        assert g.wait_for("stopping the graph", 5) and g.wait_for("respawn off", 1), "".join(g.out[-20:])
    finally:
        g.stop()


def test_a_restarted_nodes_earlier_process_still_counts_in_its_cpu_seconds(tmp_path):
    # the trial report divides each node's CPU seconds by the whole batch's sim time: a restart must not drop
    # what the node's earlier process used
    import collections
    g = Graph(["state_publisher"], log_dir=tmp_path, quiet=True,
              respawn=collections.defaultdict(lambda: Respawn(respawn_delay_s=0.1))).start()
    try:
        g.require_up(40)
        old = g.procs["state_publisher"].pid
        before = g.cpu_seconds()["state_publisher"]
        assert before > 0, before
        os.kill(old, signal.SIGKILL)
        t0 = time.monotonic()
        while g.procs["state_publisher"].pid == old and time.monotonic() - t0 < 10:
            g.supervise()
            time.sleep(0.05)
        new = g.procs["state_publisher"].pid
        assert new != old and not g.wait_up(40), "not restarted"
        total, own = g.cpu_seconds()["state_publisher"], process_cpu_seconds(new)
        assert own is not None and total >= before + own - 0.01, (before, own, total)  # one clock tick
    finally:
        g.stop()


def _running(pid) -> bool:
    """Whether a process exists and has not exited (a zombie left to its new parent counts as gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _gone_within(pids, seconds) -> list:
    t0 = time.monotonic()
    while any(_running(p) for p in pids) and time.monotonic() - t0 < seconds:
        time.sleep(0.1)
    return [p for p in pids if _running(p)]


def test_no_node_outlives_a_killed_launch(tmp_path):
    # SIGKILL leaves launch no time to stop its nodes (each in a session of its own, out of reach of a
    # terminal's Ctrl-C); the kernel's parent-death signal stops them, or they would go on in the domain
    g = launch(tmp_path)
    pids = []
    try:
        assert g.wait_for("contour up", 60) and g.wait_for("state_publisher up", 5), "".join(g.out[-30:])
        pids = [g.pid_of(n) for n in NODES]
        assert all(pids), "".join(g.out[-30:])
        os.kill(g.p.pid, signal.SIGKILL)
        g.p.wait(10)
        assert _gone_within(pids, 10) == [], f"nodes left running after launch was killed: {pids}"
    finally:
        for p in pids:
            if p and _running(p):
                os.kill(p, signal.SIGKILL)
        g.stop()


def test_a_terminated_trial_batch_stops_its_graph(tmp_path):
    # `timeout` and supervisors stop with SIGTERM: the runner ends the batch as Ctrl-C does (exit 2, the
    # graph stopped), and no node process is left behind
    args = [os.path.join(ROOT, "launch_scripts", "trial"), "--object", "stapler", "--trials", "3", "--out", str(tmp_path)]
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    out: list[str] = []
    threading.Thread(target=lambda: [out.append(line) for line in p.stdout], daemon=True).start()
    pids = []
    try:
        t0 = time.monotonic()
        while not pids and time.monotonic() - t0 < 120 and p.poll() is None:
            time.sleep(0.5)
            if os.path.exists(os.path.join(tmp_path, "logs", "grasp_exec.log")):
                got = subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True, text=True).stdout.split()
                pids = [int(x) for x in got] if len(got) >= 10 else []
        assert pids, "".join(out[-30:])
        time.sleep(3.0)
        p.send_signal(signal.SIGTERM)
        assert p.wait(60) == 2, "".join(out[-30:])
        assert any("stopped: signal 15" in line for line in out), "".join(out[-30:])
        assert _gone_within(pids, 10) == [], f"nodes left running after the runner stopped: {pids}"
    finally:
        for q in pids:
            if _running(q):
                os.kill(q, signal.SIGKILL)
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
