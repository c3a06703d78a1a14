#!/usr/bin/env python3
"""Brings the Pincer graph up: each node its own supervised process, output prefixed and logged.

  launch_scripts/launch [--help] [--nodes sim_bridge,state_publisher,camera_ingest,contour,aruco_pose,grasp_point,projection,approach,motion,grasp_exec[,tool_id]] [--log-dir DIR]
                        [--set NODE:NAME:=VALUE ...] [--remap NODE:FROM:=TO ...] [--duration S]

Ctrl-C (or SIGTERM) stops every process cleanly; if any process dies, the rest are stopped and the
exit status is non-zero. Nodes read config/<node>.yaml.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time

ROOT = os.environ.get("PINCER_ROOT") or os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
BIN = os.environ.get("PINCER_BIN") or os.path.join(os.path.expanduser("~/.cache/pincer/target"), "release")
ALL_NODES = ["sim_bridge", "state_publisher", "camera_ingest", "contour", "aruco_pose", "grasp_point", "projection", "approach", "motion", "grasp_exec"]
# started only when named: tool_id needs a trained model (launch_scripts/tool_id_eval writes out/tool_id/model)
OPTIONAL_NODES = ["tool_id"]


def command(node: str, overrides, remaps=()):
    cfg = os.path.join(ROOT, "config", f"{node}.yaml")
    # the shared scene values first (ROS 2's /** section: each node takes what it declares), then the node's own
    shared = os.path.join(ROOT, "config", "scene.yaml")
    sets = [o for n, o in overrides if n == node]
    maps = [["-r", r] for n, r in remaps if n == node]
    if node == "sim_bridge":
        cmd = [sys.executable, "-u", os.path.join(ROOT, "nodes", "sim_bridge", "sim_bridge.py"), "--ros-args", "--params-file", shared, "--params-file", cfg]
        for s in sets:
            cmd += ["-p", s]
        return cmd + sum(maps, [])
    exe = os.path.join(BIN, node)
    if not os.path.exists(exe):
        raise SystemExit(f"launch: {exe} not built (run launch_scripts/setup)")
    cmd = [exe, "--params-file", shared, "--params-file", cfg]
    for s in sets:
        cmd += ["-p", s]
    return cmd + sum(maps, [])


def parse_overrides(items, flag, error):
    """`NODE:NAME:=VALUE` strings as (node, "NAME:=VALUE") pairs for Graph; `error` reports a malformed one."""
    out = []
    for s in items:
        node, _, rest = s.partition(":")
        if not node or not rest or ":=" not in rest:
            error(f"{flag} wants NODE:NAME:=VALUE, got {s!r}")
        out.append((node, rest))
    return out


class Graph:
    """A set of node processes, started together and stopped together."""

    def __init__(self, nodes, log_dir=None, overrides=(), env=None, quiet=False, remaps=()):
        self.nodes, self.log_dir, self.overrides, self.remaps = list(nodes), log_dir, list(overrides), list(remaps)
        self.env = dict(os.environ if env is None else env)
        self.procs: dict[str, subprocess.Popen] = {}
        self.quiet = quiet
        self._threads = []
        self.lines: dict[str, list[str]] = {n: [] for n in self.nodes}

    def start(self):
        if self.log_dir:
            os.makedirs(self.log_dir, exist_ok=True)
        for n in self.nodes:
            p = subprocess.Popen(command(n, self.overrides, self.remaps), cwd=ROOT, env=self.env, stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, text=True, bufsize=1, start_new_session=True)
            self.procs[n] = p
            t = threading.Thread(target=self._pump, args=(n, p), daemon=True)
            t.start()
            self._threads.append(t)
        return self

    def _pump(self, name, p):
        f = open(os.path.join(self.log_dir, f"{name}.log"), "w") if self.log_dir else None
        for line in p.stdout:
            if line.startswith(("b3Warning", "b3Printf")) or "inertial" in line:
                continue  # pybullet's URDF importer chatter
            self.lines[name].append(line)
            if f:
                f.write(line)
                f.flush()
            if not self.quiet:
                sys.stdout.write(f"[{name}] {line}")
        if f:
            f.close()

    def not_up(self):
        """Nodes that have not yet logged their "<node> up: ..." line (each logs it once its endpoints exist)."""
        return [n for n in self.nodes if not any(f"{n} up" in line for line in list(self.lines[n]))]

    def wait_up(self, timeout=30.0):
        """Blocks until every node is up, one has died, or `timeout` s pass; returns the nodes not up."""
        t0 = time.monotonic()
        while self.not_up() and not self.dead() and time.monotonic() - t0 < timeout:
            time.sleep(0.05)
        return self.not_up()

    def require_up(self, timeout=40.0):
        """wait_up(); when a node is not up, stops the graph and raises RuntimeError naming it (last log lines
        too). Returns the graph, for `Graph(...).start().require_up()`."""
        late = self.wait_up(timeout)
        if late:
            dead = self.dead()
            self.stop()
            raise RuntimeError(f"nodes not up after {timeout:.0f} s: {late}; dead: {dead}; "
                               + str({n: "".join(self.lines[n][-6:]) for n in late}))
        return self

    def dead(self):
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def stop(self, timeout=8.0):
        for p in self.procs.values():
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        t0 = time.monotonic()
        for p in self.procs.values():
            try:
                p.wait(max(0.1, timeout - (time.monotonic() - t0)))
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        for t in self._threads:
            t.join(1.0)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--nodes", default=",".join(ALL_NODES), help="comma-separated nodes to start (default: all)")
    ap.add_argument("--log-dir", default=os.path.join(ROOT, "out", "logs"), help="per-node log files")
    ap.add_argument("--set", action="append", default=[], metavar="NODE:NAME:=VALUE", help="parameter override")
    ap.add_argument("--remap", action="append", default=[], metavar="NODE:FROM:=TO", help="topic or action name remapping")
    ap.add_argument("--duration", type=float, default=0.0, help="stop after S seconds (0 = until Ctrl-C)")
    a = ap.parse_args(argv)
    nodes = [n for n in a.nodes.split(",") if n]
    unknown = [n for n in nodes if n not in ALL_NODES + OPTIONAL_NODES]
    if unknown:
        ap.error(f"unknown nodes {unknown}; known: {ALL_NODES + OPTIONAL_NODES}")
    overrides = parse_overrides(a.set, "--set", ap.error)
    g = Graph(nodes, a.log_dir, overrides, remaps=parse_overrides(a.remap, "--remap", ap.error))
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    g.start()
    print(f"[launch] up: {', '.join(nodes)} in ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID', '0')}; logs in {a.log_dir}", flush=True)
    t0 = time.monotonic()
    rc = 0
    while not stop.wait(0.2):
        d = g.dead()
        if d:
            print(f"[launch] process died: {d}; stopping the graph", flush=True)
            rc = 1
            break
        if a.duration and time.monotonic() - t0 > a.duration:
            break
    g.stop()
    print("[launch] stopped", flush=True)
    return rc


if __name__ == "__main__":
    sys.exit(main())
