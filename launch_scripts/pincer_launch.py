#!/usr/bin/env python3
"""Brings the Pincer graph up: each node its own supervised process, output prefixed and logged.

  launch_scripts/launch [--help] [--nodes sim_bridge,state_publisher,camera_ingest,contour,aruco_pose,grasp_point,projection,approach,motion,grasp_exec[,tool_id]] [--log-dir DIR]
                        [--set NODE:NAME:=VALUE ...] [--remap NODE:FROM:=TO ...] [--duration S]
                        [--launch-config FILE] [--no-respawn]

Nodes read config/<node>.yaml. A node that dies is started again as config/launch.yaml says (respawn on or
off per node, a back-off that doubles from respawn_delay_s up to respawn_delay_max_s, at most
max_restarts_per_minute); each restart is logged to /rosout and counted on /diagnostics by the node
/pincer_launch. A node that dies more often than its limit, or one with respawn off, stops the graph
with a non-zero exit status; --no-respawn applies that to every node. A restarted sim_bridge starts its
clock just past the newest /clock launch saw (its start_time_s), so no node sees time run back. Ctrl-C (or
SIGTERM) stops every process cleanly.
"""
from __future__ import annotations

import argparse
import collections
import dataclasses
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

ROOT = os.environ.get("PINCER_ROOT") or os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
BIN = os.environ.get("PINCER_BIN") or os.path.join(os.path.expanduser("~/.cache/pincer/target"), "release")
ALL_NODES = ["sim_bridge", "state_publisher", "camera_ingest", "contour", "aruco_pose", "grasp_point", "projection", "approach", "motion", "grasp_exec"]
# started only when named: tool_id needs a trained model (launch_scripts/setup writes out/tool_id/model)
OPTIONAL_NODES = ["tool_id"]
# a restarted simulator's clock starts this far past the newest /clock its graph's owner saw: more than that
# view can lag the clock the nodes saw; a larger step the nodes' clock filter takes after RESTART_AGREE samples (pincer_common::clock: 0.17 s at 120 Hz)
CLOCK_RESTART_MARGIN_S = 0.2
# util-linux's setpriv: sets a process's parent-death signal, then execs the command (the pid stays the node's)
SETPRIV = shutil.which("setpriv")


def tied_to_parent(cmd: list[str]) -> list[str]:
    """`cmd` run so that the kernel sends it SIGTERM when the process that started it dies, however that one
    dies (SIGKILL of launch or of the trial runner included): no node outlives its graph and goes on
    publishing into the next one's domain. The signal follows the thread that started the process, so nodes
    are started from the main thread only. Where setpriv is missing, `cmd` as it is."""
    return [SETPRIV, "--pdeathsig", "TERM", "--"] + cmd if SETPRIV else cmd


def process_cpu_seconds(pid) -> float | None:
    """CPU seconds (user + system, every thread) a process has used so far, from /proc/<pid>/stat (utime and
    stime, its fields 14 and 15), or None when it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def exited_unreaped(pid) -> bool:
    """Whether a child process has exited and not yet been reaped (its /proc entry still holds its totals)."""
    try:
        return os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is not None
    except ChildProcessError:
        return False


def process_resources(pid) -> dict | None:
    """{rss_kb, fds, threads} of a process from /proc, or None when it is gone."""
    try:
        status = open(f"/proc/{pid}/status").read()
        vals = {line.split(":")[0]: line.split(":")[1].split() for line in status.splitlines() if ":" in line}
        return dict(rss_kb=int(vals["VmRSS"][0]), threads=int(vals["Threads"][0]), fds=len(os.listdir(f"/proc/{pid}/fd")))
    except (OSError, KeyError, IndexError, ValueError):
        return None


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


@dataclasses.dataclass
class Respawn:
    """How launch supervises one node (config/launch.yaml)."""
    respawn: bool = True
    respawn_delay_s: float = 0.5
    respawn_delay_max_s: float = 4.0
    max_restarts_per_minute: int = 5

    def delay(self, recent: int) -> float:
        """The wait before a restart when the node has already restarted `recent` times in the last minute."""
        return min(self.respawn_delay_max_s, self.respawn_delay_s * 2 ** recent)


def load_policy(path=None) -> dict[str, Respawn]:
    """Per-node supervision from a launch config: its `defaults`, then each `nodes: {name: {...}}` entry."""
    import yaml
    path = path or os.path.join(ROOT, "config", "launch.yaml")
    try:
        with open(path) as f:
            doc = yaml.safe_load(f) or {}
    except (OSError, yaml.YAMLError) as e:
        raise ValueError(f"launch config {path}: {e}") from None
    fields = {f.name for f in dataclasses.fields(Respawn)}

    def one(where, d, base):
        if not isinstance(d, dict):
            raise ValueError(f"launch config {path}: {where} must be a mapping")
        bad = set(d) - fields
        if bad:
            raise ValueError(f"launch config {path}: {where} has unknown keys {sorted(bad)}; known: {sorted(fields)}")
        r = dataclasses.replace(base, **d)
        if not isinstance(r.respawn, bool):
            raise ValueError(f"launch config {path}: {where}.respawn must be true or false")
        for k in ("respawn_delay_s", "respawn_delay_max_s"):
            v = getattr(r, k)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0.0 <= v <= 600.0:
                raise ValueError(f"launch config {path}: {where}.{k} must be a number of seconds in [0, 600]")
        if not isinstance(r.max_restarts_per_minute, int) or r.max_restarts_per_minute < 0:
            raise ValueError(f"launch config {path}: {where}.max_restarts_per_minute must be a whole number >= 0")
        return r

    unknown = set(doc) - {"defaults", "nodes"}
    if unknown:
        raise ValueError(f"launch config {path}: unknown sections {sorted(unknown)}; known: defaults, nodes")
    base = one("defaults", doc.get("defaults") or {}, Respawn())
    nodes = doc.get("nodes") or {}
    if not isinstance(nodes, dict):
        raise ValueError(f"launch config {path}: nodes must be a mapping of node name to settings")
    out = collections.defaultdict(lambda: base)
    for n, d in nodes.items():
        if n not in ALL_NODES + OPTIONAL_NODES:
            raise ValueError(f"launch config {path}: unknown node {n!r}; known: {ALL_NODES + OPTIONAL_NODES}")
        out[n] = one(f"nodes.{n}", d or {}, base)
    return out


def parse_overrides(items, flag, error):
    """`NODE:NAME:=VALUE` strings as (node, "NAME:=VALUE") pairs for Graph; `error` reports a malformed one."""
    out = []
    for s in items:
        node, _, rest = s.partition(":")
        if not node or not rest or ":=" not in rest or rest.startswith(":="):
            error(f"{flag} wants NODE:NAME:=VALUE, got {s!r}")
        out.append((node, rest))
    return out


class Graph:
    """A set of node processes, started together and stopped together. With a `respawn` policy
    (load_policy()), `supervise()` starts a dead node again; without one, a dead node stays dead."""

    def __init__(self, nodes, log_dir=None, overrides=(), env=None, quiet=False, remaps=(), respawn=None, on_event=None):
        self.nodes, self.log_dir, self.overrides, self.remaps = list(nodes), log_dir, list(overrides), list(remaps)
        self.env = dict(os.environ if env is None else env)
        self.procs: dict[str, subprocess.Popen] = {}
        # every process's CPU seconds as last read (pid -> (node, s)): a restarted node's earlier processes count
        self._cpu: dict[int, tuple[str, float]] = {}
        self.quiet = quiet
        self._threads = []
        self.lines: dict[str, list[str]] = {n: [] for n in self.nodes}
        self.respawn = respawn
        self.on_event = on_event or (lambda level, node, text: None)
        self.restarts: dict[str, list[float]] = {n: [] for n in self.nodes}  # monotonic times of each restart
        self.exits: list[tuple[float, str, int]] = []  # (monotonic time, node, exit code) of every death seen
        self.given_up: dict[str, str] = {}  # node -> why supervision stopped restarting it
        self.ups: list[tuple[float, str]] = []  # (monotonic time, node) of every "<node> up" line
        self._spawned: dict[str, float] = {}  # node -> monotonic time its current process started
        self._due: dict[str, float] = {}  # node -> monotonic time of its pending restart
        self.clock_s = None  # the newest /clock time the graph's owner saw (saw_clock), s of sim time
        self.sim_start_s = None  # the clock's start of the last restarted simulator

    def saw_clock(self, t_s):
        """The owner's /clock subscription: a simulator restarted under this graph carries on from this time."""
        if math.isfinite(t_s) and (self.clock_s is None or t_s > self.clock_s):
            self.clock_s = t_s

    def restart_sets(self, n):
        """Parameter overrides a restart of `n` adds to the graph's own: a new simulator's clock starts
        CLOCK_RESTART_MARGIN_S past the newest /clock seen, so every node's clock goes on forward."""
        if n == "sim_bridge" and self.clock_s is not None:
            self.sim_start_s = round(self.clock_s + CLOCK_RESTART_MARGIN_S, 3)
            return [(n, f"start_time_s:={self.sim_start_s:.3f}")]
        return []

    def start(self, append_logs=False):
        """Starts every node; its log file in log_dir is started afresh, or appended to with `append_logs`."""
        if self.log_dir:
            os.makedirs(self.log_dir, exist_ok=True)
        for n in self.nodes:
            self._spawn(n, "a" if append_logs else "w")
        return self

    def _spawn(self, n, mode, extra=()):
        p = subprocess.Popen(tied_to_parent(command(n, self.overrides + list(extra), self.remaps)), cwd=ROOT, env=self.env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True, bufsize=1, start_new_session=True)
        self._spawned[n] = time.monotonic()
        self.procs[n] = p
        t = threading.Thread(target=self._pump, args=(n, p, mode), daemon=True)
        t.start()
        self._threads.append(t)

    def supervise(self, now=None):
        """Notes every node that died since the last call and restarts it when its policy allows (after its
        back-off). Returns {node: reason} for the nodes that supervision gave up on (the caller stops the graph)."""
        now = time.monotonic() if now is None else now
        for n, p in list(self.procs.items()):
            if n in self.given_up:
                continue
            if p.returncode is None and exited_unreaped(p.pid) and (c := process_cpu_seconds(p.pid)) is not None:
                self._cpu[p.pid] = (n, c)  # its final CPU time, read before poll() reaps it
            if p.poll() is None:
                continue
            if n not in self._due:
                rc = p.returncode
                self.exits.append((now, n, rc))
                pol = self.respawn[n] if self.respawn is not None else None
                recent = [t for t in self.restarts[n] if now - t < 60.0]
                if pol is None or not pol.respawn:
                    self.given_up[n] = f"exited with {rc} (respawn off)"
                elif len(recent) >= pol.max_restarts_per_minute:
                    self.given_up[n] = (f"exited with {rc} after {len(recent)} restarts in the last minute "
                                        f"(max_restarts_per_minute {pol.max_restarts_per_minute})")
                else:
                    d = pol.delay(len(recent))
                    self._due[n] = now + d
                    self.on_event("warn", n, f"{n} exited with {rc}; restarting it in {d:.1f} s")
                    continue
                self.on_event("error", n, f"{n} {self.given_up[n]}; not restarting it")
            elif now >= self._due[n]:
                del self._due[n]
                self.restarts[n].append(now)
                extra = self.restart_sets(n)
                self._spawn(n, "a", extra)
                self.on_event("info", n, f"{n} restarted (restart {len(self.restarts[n])}, pid {self.procs[n].pid})"
                              + "".join(f", {v}" for _, v in extra))
        return dict(self.given_up)

    def restarting(self):
        """The nodes waiting for their restart's back-off."""
        return list(self._due)

    def back_after(self, n, t):
        """Seconds from `t` until `n` next logged its "up" line (None: not yet)."""
        return next((u - t for u, m in self.ups if m == n and u >= t), None)

    def status(self, n):
        """(state, pid, restarts, last exit code) of one node: state is running, restarting or stopped."""
        p = self.procs.get(n)
        last = next((rc for _, m, rc in reversed(self.exits) if m == n), None)
        state = "restarting" if n in self._due else "stopped" if (p is None or p.poll() is not None) else "running"
        return state, (p.pid if p else 0), len(self.restarts[n]), last

    def _pump(self, name, p, mode="w"):
        f = open(os.path.join(self.log_dir, f"{name}.log"), mode) if self.log_dir else None
        for line in p.stdout:
            if line.startswith(("b3Warning", "b3Printf")) or "inertial" in line:
                continue  # pybullet's URDF importer chatter
            self.lines[name].append(line)
            if f"{name} up" in line:
                self.ups.append((time.monotonic(), name))
            if f:
                f.write(line)
                f.flush()
            if not self.quiet:
                sys.stdout.write(f"[{name}] {line}")
        if f:
            f.close()

    def not_up(self):
        """Nodes whose current process has not yet logged its "<node> up: ..." line (each logs it once its
        endpoints exist)."""
        return [n for n in self.nodes if self.back_after(n, self._spawned.get(n, 0.0)) is None]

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
            why = (f"nodes that died before they were up (exit codes): {dead}; not up: {late}" if dead
                   else f"nodes not up after {timeout:.0f} s: {late}")
            raise RuntimeError(f"{why}; their last log lines: " + str({n: "".join(self.lines[n][-6:]) for n in late}))
        return self

    def dead(self):
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def sample_cpu(self):
        """Reads each running process's CPU seconds (process_cpu_seconds) into the tally cpu_seconds sums."""
        for n, p in self.procs.items():
            if (c := process_cpu_seconds(p.pid)) is not None:
                self._cpu[p.pid] = (n, c)

    def cpu_seconds(self) -> dict:
        """CPU seconds each node has used so far over all its processes: the running one now, and each one that
        ended (a restart) as of the last sample_cpu() before it ended (resources() samples too)."""
        self.sample_cpu()
        out: dict[str, float] = {}
        for n, c in self._cpu.values():
            out[n] = out.get(n, 0.0) + c
        return out

    def resources(self) -> dict:
        """Each running node's resident memory (kB), open file descriptors and threads, from /proc: what a soak
        samples to show nothing grows. Samples the CPU tally too."""
        self.sample_cpu()
        return {n: r for n, p in self.procs.items() if (r := process_resources(p.pid))}

    def stop(self, timeout=8.0):
        self.sample_cpu()
        self._due.clear()
        self.given_up.update({n: "stopped" for n in self.nodes})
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


def own_domain(tool: str, auto: bool = True):
    """The ROS_DOMAIN_ID for a graph that `tool` brings up (launch_scripts/pincer_domain.py). Unset and `auto`: a
    domain that no participant on this host uses and no other Pincer tool holds, set in os.environ and held for
    the process's life (the lease is returned). Set (or unset without `auto`: domain 0, as in ROS 2): used as
    given; when a participant already listens there, `auto` tools stop with the reason (their simulator would
    mix with the other graph's clock, joint states and services) and the others warn."""
    import pincer_domain
    given = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if not given and auto:
        try:
            lease = pincer_domain.claim()
        except RuntimeError as e:
            raise SystemExit(f"{tool}: {e}")
        os.environ["ROS_DOMAIN_ID"] = str(lease.id)
        return lease
    try:
        d = int(given or "0")
    except ValueError:
        raise SystemExit(f"{tool}: ROS_DOMAIN_ID must be an integer from 0 to {pincer_domain.MAX_DOMAIN}, not {given!r}")
    if not 0 <= d <= pincer_domain.MAX_DOMAIN:
        raise SystemExit(f"{tool}: ROS_DOMAIN_ID {d} is not within 0..{pincer_domain.MAX_DOMAIN}")
    if pincer_domain.in_use(d):
        why = (f"ROS_DOMAIN_ID {d} already has DDS participants on this host (its discovery port "
               f"{pincer_domain.discovery_port(d)} is bound)")
        if auto:
            raise SystemExit(f"{tool}: {why}; a second graph there would mix two simulators. Stop that graph, "
                             "choose another ROS_DOMAIN_ID, or unset it to take a free one.")
        print(f"[{tool}] warning: {why}; nodes of another graph there see this one's topics", file=sys.stderr, flush=True)
    return None


def run_probed(run, tool: str, nodes=None, overrides=()):
    """`run(probe)` with an rclpy probe (tests/conftest.RosProbe): with `nodes`, in a graph of those nodes that this
    brings up in a fresh ROS_DOMAIN_ID and stops afterwards (the probe's participant joins once every node's
    endpoints exist); without, in the running graph of this ROS_DOMAIN_ID. A graph that does not come up ends
    the tool with the reason."""
    sys.path.insert(0, os.path.join(ROOT, "tests"))
    from conftest import RosProbe
    lease = None
    if nodes:
        os.environ.pop("ROS_DOMAIN_ID", None)  # a fresh one, free on this host
        lease = own_domain(tool)
    probe = RosProbe(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    g = None
    try:
        if nodes:
            try:
                g = Graph(list(nodes), quiet=True, overrides=list(overrides)).start().require_up(60.0)
            except RuntimeError as e:
                raise SystemExit(f"{tool}: {e}")
        return run(probe)
    finally:
        if g:
            g.stop()
        probe.close()
        if lease:
            lease.release()


def stamp_ns(t) -> int:
    """A builtin_interfaces/Time as integer nanoseconds."""
    return t.sec * 10**9 + t.nanosec


class Reporter:
    """The node /pincer_launch: each supervision event to /rosout, each node's state on /diagnostics (1 Hz)."""

    def __init__(self, graph):
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from diagnostic_msgs.msg import DiagnosticArray
        self.rclpy, self.graph = rclpy, graph
        rclpy.init(args=[])
        self.node = rclpy.create_node("pincer_launch")
        self.log = self.node.get_logger()
        self.pub = self.node.create_publisher(DiagnosticArray, "/diagnostics",
                                              QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        # the graph's clock, so that a restarted simulator carries on from it (Graph.restart_sets)
        from rclpy.qos import qos_profile_sensor_data
        from rosgraph_msgs.msg import Clock
        self.node.create_subscription(Clock, "/clock", lambda m: graph.saw_clock(stamp_ns(m.clock) * 1e-9),
                                      qos_profile_sensor_data)
        self.next = 0.0

    def event(self, level, node, text):
        print(f"[launch] {text}", flush=True)
        # (rclpy's logger wants one severity per call site)
        if level == "error":
            self.log.error(text)
        elif level == "warn":
            self.log.warning(text)
        else:
            self.log.info(text)

    def tick(self, seconds):
        """Handles what arrives for `seconds` (each /clock sample among it, about 100 a second), then
        publishes /diagnostics when its second is up: the caller's loop runs once per tick, not per message."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.rclpy.spin_once(self.node, timeout_sec=left)
        if time.monotonic() >= self.next:
            self.next = time.monotonic() + 1.0
            self.publish()

    def publish(self):
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        d = DiagnosticArray()
        d.header.stamp = self.node.get_clock().now().to_msg()
        for n in self.graph.nodes:
            state, pid, restarts, last = self.graph.status(n)
            level = (DiagnosticStatus.ERROR if n in self.graph.given_up else
                     DiagnosticStatus.WARN if state != "running" else DiagnosticStatus.OK)
            s = DiagnosticStatus(level=level, name=f"pincer_launch: {n}", hardware_id="process",
                                 message=f"{state}, {restarts} restarts" + (f", last exit {last}" if last is not None else ""))
            s.values = [KeyValue(key="state", value=state), KeyValue(key="pid", value=str(pid)),
                        KeyValue(key="restarts", value=str(restarts)),
                        KeyValue(key="last_exit_code", value="" if last is None else str(last))]
            d.status.append(s)
        self.pub.publish(d)

    def close(self):
        self.node.destroy_node()
        if self.rclpy.ok():
            self.rclpy.shutdown()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--nodes", default=",".join(ALL_NODES), help="comma-separated nodes to start (default: all)")
    ap.add_argument("--log-dir", default=os.path.join(ROOT, "out", "logs"), help="per-node log files")
    ap.add_argument("--set", action="append", default=[], metavar="NODE:NAME:=VALUE", help="parameter override")
    ap.add_argument("--remap", action="append", default=[], metavar="NODE:FROM:=TO", help="topic or action name remapping")
    ap.add_argument("--duration", type=float, default=0.0, help="stop after S seconds (0 = until Ctrl-C)")
    ap.add_argument("--launch-config", default=os.path.join(ROOT, "config", "launch.yaml"), metavar="FILE",
                    help="respawn policy per node (default: config/launch.yaml)")
    ap.add_argument("--no-respawn", action="store_true", help="stop the whole graph when any node dies")
    a = ap.parse_args(argv)
    nodes = [n for n in a.nodes.split(",") if n]
    unknown = [n for n in nodes if n not in ALL_NODES + OPTIONAL_NODES]
    if unknown:
        ap.error(f"unknown nodes {unknown}; known: {ALL_NODES + OPTIONAL_NODES}")
    overrides = parse_overrides(a.set, "--set", ap.error)
    try:
        policy = None if a.no_respawn else load_policy(a.launch_config)
    except ValueError as e:
        ap.error(str(e))
    own_domain("launch", auto=False)
    g = Graph(nodes, a.log_dir, overrides, remaps=parse_overrides(a.remap, "--remap", ap.error), respawn=policy)
    stop = threading.Event()
    g.start()
    rep = Reporter(g)  # after the nodes: its participant joins a graph whose nodes are starting (docs/graph.md)
    g.on_event = rep.event
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    print(f"[launch] up: {', '.join(nodes)} in ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID', '0')}; logs in {a.log_dir}"
          + ("" if policy is not None else "; --no-respawn: any node's death stops the graph"), flush=True)
    t0 = time.monotonic()
    rc = 0
    try:
        while not stop.is_set():
            rep.tick(0.1)
            gone = g.supervise()
            if gone:
                print(f"[launch] stopping the graph: {gone}", flush=True)
                rc = 1
                break
            if a.duration and time.monotonic() - t0 > a.duration:
                break
        rep.publish()
    finally:
        g.stop()  # whatever went wrong here, no node is left running
        rep.close()
    print("[launch] stopped", flush=True)
    return rc


if __name__ == "__main__":
    sys.exit(main())
