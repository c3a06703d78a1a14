"""Graph-level test helpers: each graph runs in its own ROS_DOMAIN_ID so tests never see each other."""
import os
import sys
import time

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(ROOT, "launch_scripts"))
sys.path.insert(0, os.path.join(ROOT, "nodes", "sim_bridge"))

_next = [100 + (os.getpid() % 50) * 2]


def fresh_domain() -> int:
    _next[0] += 1
    return _next[0] % 200 + 20


@pytest.fixture
def domain(monkeypatch):
    d = fresh_domain()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(d))
    return d


class RosProbe:
    """An rclpy node in the test process (in the test's domain)."""

    def __init__(self, domain_id: int):
        import rclpy
        from rclpy.context import Context
        self.rclpy = rclpy
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node(f"test_probe_{os.getpid()}", context=self.ctx)
        from rclpy.executors import SingleThreadedExecutor
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)

    def spin(self, seconds: float, until=None):
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            self.ex.spin_once(timeout_sec=0.05)
            if until is not None and until():
                return True
        return until() if until is not None else True

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


@pytest.fixture
def probe(domain):
    p = RosProbe(domain)
    yield p
    p.close()


def start_graph(nodes, overrides=(), log_dir=None):
    from pincer_launch import Graph
    return Graph(nodes, log_dir=log_dir, overrides=overrides, quiet=True).start()


def ik_look_down(xyz, yaw):
    """Joint names and angles that put the hand camera straight above `xyz` (base frame) at `yaw` (Rust IK)."""
    from pincer_moves import look_down
    sol = look_down([xyz], yaw)[0]
    assert sol["ok"], sol
    return sol["joint_names"], sol["joints"]
