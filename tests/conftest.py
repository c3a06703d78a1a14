"""Graph-level test helpers: each graph runs in its own ROS_DOMAIN_ID so tests never see each other."""
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(ROOT, "launch_scripts"))
sys.path.insert(0, os.path.join(ROOT, "nodes", "sim_bridge"))
from pincer_launch import BIN  # noqa: E402,F401  (re-exported: the release binaries, $PINCER_BIN or the shared target dir)

import pincer_domain  # noqa: E402

_leases: list = []  # the domains this session holds, newest last
KEEP_LEASES = 4  # a test uses at most two domains at once; older ones' graphs are stopped


def fresh_domain() -> int:
    """A ROS_DOMAIN_ID no other graph on this host uses (launch_scripts/pincer_domain.py), held by this session;
    the search goes on after the previous one, so consecutive tests never share a domain."""
    first = _leases[-1].id + 1 if _leases else None
    _leases.append(pincer_domain.claim(first=first))
    while len(_leases) > KEEP_LEASES:
        _leases.pop(0).release()
    return _leases[-1].id


@pytest.fixture
def domain(monkeypatch):
    d = fresh_domain()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(d))
    return d


class RosProbe:
    """An rclpy node in the test process (in the test's domain). Its DDS participant is created on first use, so a
    test that starts its graph first (start_graph waits for every node's "up" line) joins a graph whose endpoints
    all exist. (The Rust nodes' discovery settle, docs/faults.md, makes an earlier participant safe too: 0 of
    40 runs of `bench/discovery_race.py --join with` missed a writer, 16 of 40 with `--settle 0`.)"""

    def __init__(self, domain_id: int):
        self.domain_id = domain_id
        self._node = None

    @property
    def node(self):
        if self._node is None:
            import rclpy
            from rclpy.context import Context
            from rclpy.executors import SingleThreadedExecutor
            self.rclpy = rclpy
            self.ctx = Context()
            rclpy.init(context=self.ctx, domain_id=self.domain_id)
            self._node = rclpy.create_node(f"test_probe_{os.getpid()}", context=self.ctx)
            self.ex = SingleThreadedExecutor(context=self.ctx)
            self.ex.add_node(self._node)
        return self._node

    def spin(self, seconds: float, until=None):
        self.node  # noqa: B018 (creates the participant)
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            self.ex.spin_once(timeout_sec=0.05)
            if until is not None and until():
                return True
        return until() if until is not None else True

    def close(self):
        if self._node is None:
            return
        self.ex.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


@pytest.fixture
def probe(domain):
    p = RosProbe(domain)
    yield p
    p.close()


def start_graph(nodes, overrides=(), log_dir=None, up_timeout=40.0):
    """Starts `nodes` and waits until each has logged its "up" line (its DDS endpoints exist)."""
    from pincer_launch import Graph
    return Graph(nodes, log_dir=log_dir, overrides=overrides, quiet=True).start().require_up(up_timeout)


def action_result(out):
    """The result in the output of `launch_scripts/ros2 action send_goal`, as YAML."""
    import yaml
    return yaml.safe_load(out.split("Result:\n")[1].split("\n\nGoal finished")[0])


def ik_look_down(xyz, yaw):
    """Joint names and angles that put the hand camera straight above `xyz` (base frame) at `yaw` (Rust IK)."""
    from pincer_moves import look_down
    sol = look_down([xyz], yaw)[0]
    assert sol["ok"], sol
    return sol["joint_names"], sol["joints"]


class Launch:
    """launch_scripts/launch as a user runs it (its nodes, LOG_DIR, further arguments), in the domain of `env` or of
    the test's environment; its stdout collected."""

    def __init__(self, log_dir, nodes, *extra, env=None):
        args = [os.path.join(ROOT, "launch_scripts", "launch"), "--nodes", ",".join(nodes), "--log-dir", str(log_dir)]
        self.p = subprocess.Popen(args + list(extra), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                  start_new_session=True, env=env)
        self.out: list[str] = []
        threading.Thread(target=lambda: [self.out.append(line) for line in self.p.stdout], daemon=True).start()

    def wait_for(self, text, timeout, start=0):
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if any(text in line for line in self.out[start:]):
                return True
            if self.p.poll() is not None:
                time.sleep(0.2)  # let the last lines in
                return any(text in line for line in self.out[start:])
            time.sleep(0.05)
        return False

    def pid_of(self, node):
        """The pid of the node's process, a child of this launch."""
        out = subprocess.run(["pgrep", "-P", str(self.p.pid), "-f", f"release/{node} "], capture_output=True, text=True)
        pids = [int(x) for x in out.stdout.split()]
        return pids[0] if pids else None

    def stop(self):
        if self.p.poll() is None:
            os.killpg(self.p.pid, signal.SIGINT)
            try:
                self.p.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(self.p.pid, signal.SIGKILL)
                self.p.wait()
        return self.p.returncode
