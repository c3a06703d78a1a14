#!/usr/bin/env python3
"""Runs grasp trials on the live graph and reports them: scene reset over /sim/reset, one goal of the Trial
action (/pincer/trial) to grasp_exec, its feedback (each stage) and its result, judged against the
simulator's ground truth (the object must end lifted above the board), the annotated debug images at every
stage transition saved.

  trial_runner.py [--help] [--objects NAME|PATH.urdf[,...]] [--trials N] [--seed S] [--out DIR] [--graph]
                  [--gui] [--report] [--max-attempts N] [--record]

--objects: built-in names (box, cylinder, screwdriver, stapler, tool_<type>_<size>, ...), URDF paths, or the
groups @objects (screwdriver, cylinder, stapler), @tools (the 7 hand tools, sizes small, medium, large in
turn over the trials), @all_tools (7 x 3 sizes), @unseen (urdf/unseen/*.urdf, objects no training used) or @hard
(urdf/hard/*.urdf: non-convex, lying round, thin, mesh, tall and too-wide objects; those in urdf/hard/ungraspable.txt
must end with no_grasp), @tall (urdf/hard/tall.txt: standing objects 50-150 mm tall) or @meshes (a fixed sample of 40 of pybullet_data's random mesh objects). Hand tools (tool_*) are grasped with tool_id's grasp region, everything else with grasp_point's.
--trials N runs N seeded trials per object (seeds S, S+1, ...); NAME:N sets N for one entry (@tools:10),
NAME:N:S also its first seed. --report-only F.jsonl ... rewrites the report from earlier runs' trials (or, given OUT/scenes.jsonl, the clear report). --graph brings the graph up itself, in
ROS_DOMAIN_ID if set (refused when another graph on this host is there), else in a domain no other graph uses;
without, the graph must be running in this ROS_DOMAIN_ID. --report writes report.md with PNG plots (success per object,
attempts per trial as the Baxter project's Table III, failure reasons, time per trial).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pincer_launch import BIN, ROOT, parse_overrides, process_resources, stamp_ns, tied_to_parent  # noqa: E402
TOOL_TYPES = ("brush", "hex_key", "open_end_wrench", "combination_wrench", "nail", "washer", "screwdriver")
SIZES = ("small", "medium", "large")
GROUPS = {
    "@objects": ["screwdriver", "cylinder", "stapler"],
    # a '*' size takes small, medium, large in turn over a tool's trials
    "@tools": [f"tool_{t}_*" for t in TOOL_TYPES],
    "@unseen": sorted(os.path.join("urdf", "unseen", f) for f in os.listdir(os.path.join(ROOT, "urdf", "unseen")) if f.endswith(".urdf")),
    # Pincer's harder set (urdf/generate_objects.py HARD): shapes nobody trained on, some ungraspable
    "@hard": sorted(os.path.join("urdf", "hard", f) for f in os.listdir(os.path.join(ROOT, "urdf", "hard")) if f.endswith(".urdf")),
}
# pybullet_data's 1000 procedurally generated mesh objects (random_urdfs/NNN/NNN.urdf), which no one here modelled:
# @meshes is a fixed seeded sample of 40 of them (run it as @meshes:1)
try:
    import numpy as _np
    import pybullet_data as _pbd
    _all = sorted(os.path.join(_pbd.getDataPath(), "random_urdfs", d, f"{d}.urdf") for d in os.listdir(os.path.join(_pbd.getDataPath(), "random_urdfs")))
    GROUPS["@meshes"] = [_all[i] for i in sorted(_np.random.default_rng(20).permutation(len(_all))[:40])]
except (ImportError, OSError):
    GROUPS["@meshes"] = []


def _names(list_file):
    return [l.strip() for l in open(os.path.join(ROOT, "urdf", "hard", list_file)) if l.strip() and not l.startswith("#")]


# objects no parallel-jaw grasp from above fits: their trial must end with no_grasp
UNGRASPABLE = set(_names("ungraspable.txt"))
# standing objects 50-150 mm tall (height from parallax, grasps below the top)
GROUPS["@tall"] = [os.path.join("urdf", "hard", f"{n}.urdf") for n in _names("tall.txt")]
GROUPS["@all_tools"] = [f"tool_{t}_{s}" for t in TOOL_TYPES for s in SIZES]
# the groups a clear-the-board scene draws from, each slot from a group chosen at random (every group is drawn)
CLUTTER_GROUPS = ("@objects", "@all_tools", "@unseen", "@hard", "@meshes")


def clear_sizes(text: str):
    """`--clear N` or `--clear A-B` (objects per scene, 2 to 6): (A, B), or None when malformed."""
    lo, dash, hi = text.partition("-")
    try:
        a, b = int(lo), int(hi if dash else lo)
    except ValueError:
        return None
    return (a, b) if 2 <= a <= b <= 6 else None


def clear_size(seed: int, sizes) -> int:
    """The number of objects of the clear-the-board scene of `seed`, drawn in sizes = (A, B)."""
    import numpy as np
    return int(np.random.default_rng([seed, 4343]).integers(sizes[0], sizes[1] + 1))


def clutter_scene(seed: int, n: int) -> list:
    """n different objects for a seeded scene of several: each from a group of CLUTTER_GROUPS drawn at random."""
    import numpy as np
    rng = np.random.default_rng([seed, 4242])
    groups = [g for g in CLUTTER_GROUPS if GROUPS.get(g)]
    out = []
    while len(out) < n:
        pool = GROUPS[groups[int(rng.integers(len(groups)))]]
        pick = pool[int(rng.integers(len(pool)))]
        if pick not in out:
            out.append(pick)
    return out


LIFTED_M = 0.05  # the object's base must end this much higher than it started
TOOL_MODEL = os.path.join(ROOT, "out", "tool_id", "model")


def expand(objects: str, trials: int, seed: int):
    """[(object, trials, first seed)]: an entry NAME:N overrides --trials for that name or group, NAME:N:S also
    the first seed."""
    out = []
    for entry in [x for x in objects.split(",") if x]:
        name, n, s = (entry.split(":") + ["", ""])[:3]
        if (n and not n.isdigit()) or (s and not s.isdigit()):
            raise SystemExit(f"trial_runner: '{entry}': NAME, NAME:TRIALS or NAME:TRIALS:SEED with numbers")
        out += [(o, int(n) if n else trials, int(s) if s else seed) for o in GROUPS.get(name, [name])]
    sys.path.insert(0, os.path.join(ROOT, "nodes", "sim_bridge"))
    from pincer_sim.scene import SceneError, object_urdf
    for o, _, _ in out:
        if o.startswith("@"):
            raise SystemExit(f"trial_runner: unknown group {o}; known: {', '.join(GROUPS)}")
        try:
            for size in SIZES if "*" in o else [""]:   # a tool_TYPE_* entry takes each size in turn
                object_urdf(o.replace("*", size))
        except SceneError as e:
            raise SystemExit(f"trial_runner: {e}") from None
    return out


def rtf_arg(v: str) -> str:
    """--rtf: sim_bridge's real_time_factor ('max' or a positive number, pincer_sim.pacing.parse_rtf), checked here
    so a typo fails before the graph starts."""
    sys.path.insert(0, os.path.join(ROOT, "nodes", "sim_bridge"))
    from pincer_sim.pacing import parse_rtf
    try:
        parse_rtf(v)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return v


def is_tool(obj: str) -> bool:
    return os.path.basename(obj).startswith("tool_")


def expects_no_grasp(obj: str) -> bool:
    return os.path.splitext(os.path.basename(obj))[0] in UNGRASPABLE


def add_cpu(a: dict, b: dict) -> dict:
    """Per-node CPU seconds of two graphs added."""
    return {n: a.get(n, 0.0) + b.get(n, 0.0) for n in {*a, *b}}


def correct(r) -> bool:
    """Grasped and lifted (ground truth agrees), or, for an object no grasp fits, ended with no_grasp untouched."""
    if expects_no_grasp(r["object"]):
        return r["reason"] == "no_grasp" and not r["success"]
    return bool(r["success"] and r["verified"])


def group_of(obj: str) -> str:
    if is_tool(obj):
        return "hand tools"
    if "random_urdfs" in obj:
        return "pybullet meshes"
    if os.path.dirname(obj).endswith("hard"):
        return "hard (ungraspable)" if expects_no_grasp(obj) else "hard"
    if os.path.dirname(obj).endswith("unseen"):
        return "never seen"
    return os.path.splitext(os.path.basename(obj))[0]


class StageFrames:
    """Which annotated debug frame each stage event of a trial is saved with: the newest one, but never one
    rendered before the last scene reset. After /sim/reset the newest debug frame is still of the scene
    before (camera, contour and projection are a few frames behind the reset), and the first stage event
    comes at once; that event waits for the first frame of the new scene. Frames count as the new scene's
    from the runner's /clock at the reset plus `margin_s` (more than the runner's view of /clock lags the
    simulator, less than check_reach's three frames)."""

    def __init__(self, margin_s: float = 0.2):
        self.margin_ns = int(margin_s * 1e9)
        self.clock_ns = 0
        self.from_ns = 0
        self.latest = None   # the newest debug frame of the current scene
        self.waiting = []    # names of event frames that wait for it

    def on_clock(self, ns: int):
        self.clock_ns = ns   # (not a max: a new simulator starts its clock at 0)

    def on_reset(self):
        self.from_ns = self.clock_ns + self.margin_ns
        self.latest, self.waiting = None, []

    def on_frame(self, ns: int, frame) -> list:
        """A debug frame stamped `ns`; returns the [(name, frame)] to write now."""
        if ns < self.from_ns:
            return []
        self.latest = frame
        out, self.waiting = [(n, frame) for n in self.waiting], []
        return out

    def on_event(self, name: str) -> list:
        """A stage event whose frame is `name`; returns the [(name, frame)] to write now."""
        if self.latest is None:
            self.waiting.append(name)
            return []
        return [(name, self.latest)]


class Runner:
    """An rclpy node that resets scenes, starts trials and collects what they publish."""

    def __init__(self, out_dir: str, record_dir: str | None = None):
        self.record_dir = record_dir
        import rclpy
        from rclpy.qos import QoSProfile, DurabilityPolicy, ReliabilityPolicy, qos_profile_sensor_data
        from geometry_msgs.msg import PoseStamped, Pose2D
        from sensor_msgs.msg import CompressedImage
        from rclpy.action import ActionClient
        from pincer_msgs.action import Trial
        from pincer_msgs.srv import ResetScene
        from pincer_msgs.msg import ObjectObservation
        self.rclpy = rclpy
        self._own = not rclpy.ok()
        if self._own:
            # the command line is this tool's, not ROS arguments; SIGINT and SIGTERM stay the runner's (they end
            # the batch with its results kept): rclpy's own handlers would shut the context down under it, and a
            # signal while the runner starts then failed as "rcl node's context is invalid"
            from rclpy.signals import SignalHandlerOptions
            rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("trial_runner")
        rel = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.Trial, self.ResetScene, self.Pose2D = Trial, ResetScene, Pose2D
        self.trial_client = ActionClient(self.node, Trial, "/pincer/trial")
        self.goal_handle = None
        self.displace_pub = self.node.create_publisher(Pose2D, "/sim/displace_object", rel)
        self.reset_cli = self.node.create_client(ResetScene, "/sim/reset")
        self.events, self.gt = [], None
        self.event_wall = []  # monotonic time of each event's arrival: wall time per stage
        self.node.create_subscription(PoseStamped, "/sim/ground_truth/object_pose", self._on_gt, latched)
        self.node.create_subscription(CompressedImage, "/pincer/debug/image/compressed", self._on_debug, qos_profile_sensor_data)
        from rosgraph_msgs.msg import Clock
        self.frames = StageFrames()
        self.node.create_subscription(Clock, "/clock", self._on_clock, qos_profile_sensor_data)
        self.observations = 0  # contour's, counted: a graph started elsewhere is ready once its camera reaches contour
        self.node.create_subscription(ObjectObservation, "/pincer/object/observation", self._on_observation, rel)
        self.out_dir = out_dir
        self.frame_dir = None
        self.on_event = None
        self.graph = None  # the runner's own graph (--graph): supervised from spin(), its exits seen by trials
        self.kill = None  # (node, wall s after the goal's acceptance): the fault this trial injects
        self.killed_at = None  # monotonic time of this trial's injected kill (the batch loop clears it per trial)

    def _on_observation(self, _m):
        self.observations += 1

    def _on_gt(self, m):
        self.gt = m

    def _on_clock(self, m):
        self.frames.on_clock(stamp_ns(m.clock))
        if self.graph is not None:
            self.graph.saw_clock(stamp_ns(m.clock) * 1e-9)  # a restarted simulator carries on from it

    def _on_debug(self, m):
        self._write_frames(self.frames.on_frame(stamp_ns(m.header.stamp), m))

    def _write_frames(self, frames):
        if not self.frame_dir:
            return
        for name, m in frames:
            ext = "jpg" if "jpeg" in m.format else "png"
            with open(os.path.join(self.frame_dir, f"{name}.{ext}"), "wb") as f:
                f.write(bytes(m.data))

    def scene_reset(self):
        """To be called once /sim/reset has answered: later stage frames show the new scene."""
        self.frames.on_reset()

    def _on_event(self, m):
        self.events.append(m)
        self.event_wall.append(time.monotonic())
        if self.frame_dir:
            self._write_frames(self.frames.on_event(f"{len(self.events):02d}_a{m.attempt}_{m.stage}"))
        if self.on_event:
            self.on_event(m)

    def spin(self, seconds: float, until=None):
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
            if self.graph is not None:
                gone = self.graph.supervise()
                if gone:
                    raise GraphLost(gone)
            if until and until():
                return True
        return False

    def exits_since(self, t):
        """The graph's node deaths at or after monotonic time `t`: [(node, exit code, time)]."""
        return [] if self.graph is None else [(n, rc, te) for te, n, rc in self.graph.exits if te >= t]

    def wait_graph_whole(self, timeout=60.0):
        """After a restart: waits until every node's current process is up and grasp_exec's trial server is
        discovered again. True when it is."""
        if self.graph is None:
            return True
        ok = self.spin(timeout, until=lambda: not self.graph.not_up() and not self.graph.restarting())
        start = self.graph.sim_start_s
        if ok and start is not None and self.frames.clock_ns < start * 1e9:
            # a restarted simulator: its clock reaching here says its participant is discovered; a moment more
            # for its services to match this participant's clients (a request sent before is lost)
            ok = self.spin(timeout, until=lambda: self.frames.clock_ns >= start * 1e9) and not self.spin(1.0)
        return ok and self.spin(timeout, until=self.trial_client.server_is_ready)

    def wait_ready(self, timeout=120.0, graph=None):
        t0 = time.monotonic()
        while not self.reset_cli.wait_for_service(timeout_sec=1.0):
            if graph is not None and graph.supervise():
                raise RuntimeError(f"graph process died: {graph.given_up} (see its log)")
            if time.monotonic() - t0 > timeout:
                raise RuntimeError("/sim/reset did not appear")
        # grasp_exec serves the trial action: wait until it is discovered
        if not self.spin(timeout, until=lambda: self.trial_client.server_is_ready()):
            raise RuntimeError("no server of the /pincer/trial action (grasp_exec)")
        # a graph started elsewhere (launch) may still be starting its nodes: a trial begun before the camera's
        # frames reach contour ends at once with "no camera frames"
        if not self.spin(timeout, until=lambda: self.observations > 0):
            raise RuntimeError(f"no /pincer/object/observation within {timeout:.0f} s: camera_ingest or contour is not running")

    def reset(self, obj: str, seed: int, pose=None):
        req = self.ResetScene.Request(seed=seed)
        if obj.endswith(".urdf"):
            req.object_urdf = os.path.abspath(obj)
        else:
            req.object_type = obj
        if pose is not None:
            req.use_pose = True
            req.object_pose.x, req.object_pose.y, req.object_pose.theta = pose
        fut = self.reset_cli.call_async(req)
        self.spin(60.0, until=fut.done)
        if not fut.done() or not fut.result().success:
            raise RuntimeError(f"reset failed: {fut.result().message if fut.done() else 'timed out'}")
        self.scene_reset()
        return fut.result()

    def gt_z(self):
        return None if self.gt is None else self.gt.pose.position.z

    def trial(self, trial_id: str, obj: str, seed: int, pose=None, max_attempts=0, timeout=400.0, source=None):
        """One trial; returns a dict with grasp_exec's result and the ground-truth verdict."""
        t0 = time.monotonic()
        rec = self.start_recording(trial_id) if self.record_dir else None
        try:
            return self._trial(trial_id, obj, seed, pose, max_attempts, timeout, source, t0)
        finally:
            if rec:
                self.stop_recording(rec)

    def start_recording(self, trial_id):
        """A rosbag2 (MCAP) bag of every topic but the raw camera stream (camera_ingest's checked copy of
        each frame is kept), recorded by pincer_bag for the length of the trial."""
        import subprocess
        bag = os.path.join(self.record_dir, trial_id)
        if os.path.exists(bag):
            import shutil
            shutil.rmtree(bag)
        os.makedirs(self.record_dir, exist_ok=True)
        p = subprocess.Popen(tied_to_parent([os.path.join(BIN, "pincer_bag"), "record", "-o", bag, "-x", "/cameras/right_hand_camera/image_raw"]),
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.spin(1.5)   # discovery: the recorder subscribes to each topic as it finds it
        return p, bag

    def stop_recording(self, rec):
        import signal
        p, bag = rec
        p.send_signal(signal.SIGINT)
        try:
            out = p.communicate(timeout=30)[0]
        except Exception:
            p.kill()
            out = p.communicate()[0]
        last = [l for l in out.splitlines() if "closed" in l]
        print(f"[trial] bag: {last[-1].split('] ', 1)[-1] if last else bag}")

    def _trial(self, trial_id, obj, seed, pose, max_attempts, timeout, source, t0):
        reply = self.reset(obj, seed, pose)
        # the base height at the reset, from the reset's own reply: a latched ground-truth message of the
        # scene before can still arrive after the reply (on a late match), so the topic is not asked here
        z0 = reply.pose.position.z if len(reply.object_names) else None
        self.events.clear()
        self.event_wall.clear()
        self.frame_dir = os.path.join(self.out_dir, "frames", trial_id)
        os.makedirs(self.frame_dir, exist_ok=True)
        src = source or ("tool_id" if is_tool(obj) else "grasp_point")
        r, why = self.send_trial(self.Trial.Goal(trial_id=trial_id, grasp_source=src, max_attempts=max_attempts), timeout)
        self.frame_dir = None
        t_end = time.monotonic()
        wall = t_end - t0
        if r is None:
            # grasp_exec or the simulator died with the trial: the runner records its one result
            lost = [n for n, _, _ in self.exits_since(t0) if n in RUNNER_JUDGED]
            # (verified None: no result of grasp_exec's to check against the ground truth)
            return dict(trial_id=trial_id, object=obj, seed=seed, success=False, verified=None if lost else False,
                        reason=self.Trial.Result.REASON_NODE_LOST if lost else "runner_timeout",
                        message=why, attempts=0, wall_s=wall, sim_s=0.0, attempt_log=[], stages={})
        full = read_record(r.record_file)
        self.gt = None  # a ground truth published after the result
        self.spin(2.0, until=lambda: self.gt is not None)
        z1 = self.gt_z()
        lifted = z0 is not None and z1 is not None and z1 - z0 > LIFTED_M
        return dict(trial_id=trial_id, object=obj, object_name=reply.object_name, seed=seed, grasp_source=r.grasp_source, tool=r.tool,
                    success=bool(r.success), verified=bool(r.success) == lifted, lifted_m=(z1 - z0) if z0 is not None and z1 is not None else None,
                    reason=r.reason, message=full.get("message", r.message), attempts=int(r.attempts), used_fallback=bool(r.used_fallback),
                    attempt_log=[dict(attempt=a.attempt, source=a.pixel_source, outcome=a.outcome,
                                      message=full_attempt_message(full, i, a.message),
                                      force_closed=a.force_closed, force_lifted=a.force_lifted, yaw=a.yaw,
                                      position=[a.position.x, a.position.y, a.position.z]) for i, a in enumerate(r.attempt_log)],
                    stages=dict(zip(r.stage_names, r.stage_seconds)), stages_wall=self.stage_wall(t0, t_end), sim_s=r.sim_seconds, wall_s=wall,
                    true_height=finite(reply.object_height), object_height=finite(r.object_height),
                    object_height_sigma=finite(r.object_height_sigma))

    def stage_wall(self, t0, t_end):
        """Wall seconds per stage from the arrival times of the trial's events: each stage runs from its event to
        the next one; `setup` is the scene reset and the goal's acceptance before the first event."""
        out = {}
        marks = list(zip(self.event_wall, [e.stage for e in self.events])) + [(t_end, None)]
        if marks[0][1] is not None:
            out["setup"] = marks[0][0] - t0
        for (t, s), (t_next, _) in zip(marks, marks[1:]):
            out[s] = out.get(s, 0.0) + (t_next - t)
        return out

    def send_trial(self, goal, timeout):
        """Sends a Trial action goal (its feedback to _on_event) and waits up to `timeout` s for the result.
        (result, None), or (None, why) when there was none; a trial still running at the timeout is cancelled."""
        send = self.trial_client.send_goal_async(goal, feedback_callback=lambda m: self._on_event(m.feedback))
        if not self.spin(30.0, until=send.done):
            return None, "grasp_exec did not answer the trial goal within 30 s"
        gh = send.result()
        if not gh.accepted:
            return None, "grasp_exec rejected the trial goal (busy, or invalid values: see its log)"
        self.goal_handle = gh
        res = gh.get_result_async()
        t_goal = time.monotonic()

        def done():
            if self.kill and self.killed_at is None and time.monotonic() - t_goal >= self.kill[1]:
                self.inject(self.kill[0])
            return res.done() or any(n in RUNNER_JUDGED for n, _, _ in self.exits_since(t_goal))
        try:
            if not self.spin(timeout, until=done):
                gh.cancel_goal_async()
                if not self.spin(60.0, until=res.done):
                    return None, f"no trial result within {timeout:.0f} s, nor after a cancel"
            lost = {n: rc for n, rc, _ in reversed(self.exits_since(t_goal)) if n in RUNNER_JUDGED}
            if "sim_bridge" in lost:
                # the scene is gone: the trial is cancelled, not carried on in the restarted simulator's new scene
                gh.cancel_goal_async()
                self.spin(30.0, until=res.done)
                return None, (f"sim_bridge died during the trial (exit code {lost['sim_bridge']}); the trial was cancelled, "
                              "the simulator restarted, and the trial runner recorded this result")
            if not res.done():
                return None, f"grasp_exec died during the trial (exit code {lost['grasp_exec']}); the trial runner recorded this result"
            return res.result().result, None
        finally:
            self.goal_handle = None

    def inject(self, node):
        """SIGKILL of one of the graph's nodes (the fault bench), its time in `killed_at`."""
        import signal
        self.killed_at = time.monotonic()
        try:
            os.kill(self.graph.procs[node].pid, signal.SIGKILL)
        except ProcessLookupError:
            pass

    def cancel_trial(self):
        """Asks grasp_exec to cancel the running trial (from a feedback callback); False when none runs."""
        if self.goal_handle is None:
            return False
        self.goal_handle.cancel_goal_async()
        return True

    def close(self):
        self.trial_client.destroy()
        self.node.destroy_node()
        if self._own:
            self.rclpy.shutdown()


# the nodes whose death mid-trial the runner judges itself (node_lost): grasp_exec, which would give the result,
# and the simulator, whose scene went with it
RUNNER_JUDGED = ("grasp_exec", "sim_bridge")


class GraphLost(RuntimeError):
    """A node that supervision does not restart (respawn off, or past its restart limit) died."""

    def __init__(self, gone):
        super().__init__(f"graph lost: {gone}")
        self.gone = gone


def read_record(path):
    """grasp_exec's JSON record of a trial (whole attempt messages), or {} when it cannot be read here."""
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return {}


def full_attempt_message(record, i, short):
    """Attempt i's whole message from the record, else the (possibly shortened) one of the action result."""
    attempts = record.get("attempts", [])
    return attempts[i].get("message", short) if i < len(attempts) else short


def finite(x):
    """x as a float, or None for NaN and infinities (JSON has no NaN)."""
    x = float(x)
    return x if math.isfinite(x) else None


def p95(sorted_values):
    """The 95th percentile of a sorted non-empty list (the value at index 0.95 n)."""
    return sorted_values[min(len(sorted_values) - 1, int(0.95 * len(sorted_values)))]


def height_lines(rows):
    """The parallax height against the simulator's ground truth: error median and p95 (mm), and coverage."""
    have = [r for r in rows if r.get("true_height") is not None]
    err = sorted(abs(r["object_height"] - r["true_height"]) for r in have if r.get("object_height") is not None)
    if not have:
        return []
    line = f"object height from parallax: measured in {len(err)}/{len(have)} trials"
    if err:
        line += f", |error| median {1e3 * err[len(err) // 2]:.1f} mm, p95 {1e3 * p95(err):.1f} mm, max {1e3 * err[-1]:.1f} mm"
    return [line]


def progress(i, n, t0, last):
    done = i / n
    bar = "#" * int(30 * done) + "-" * (30 - int(30 * done))
    eta = (time.monotonic() - t0) / max(i, 1) * (n - i)
    sys.stdout.write(f"\r[trial] [{bar}] {i}/{n}  eta {eta / 60:.1f} min  last: {last}   ")
    sys.stdout.flush()


def summarise(rows):
    lines = []
    by = {}
    for r in rows:
        by.setdefault(group_of(r["object"]), []).append(r)
    for g, rs in by.items():
        n = len(rs)
        nog = [r for r in rs if r["reason"] == "no_grasp"]
        if all(expects_no_grasp(r["object"]) for r in rs):
            t = sorted(r["wall_s"] for r in nog)
            lines.append(f"{g}: {len(nog)}/{n} ended no_grasp as expected" + (f" (wall median {t[len(t) // 2]:.1f} s, max {t[-1]:.1f} s)" if t else ""))
            continue
        first = sum(1 for r in rs if r["success"] and r["attempts"] == 1)
        ok = sum(1 for r in rs if r["success"])
        lines.append(f"{g}: {ok}/{n} grasped ({100 * ok / n:.1f} %), {first}/{n} on the first attempt ({100 * first / n:.1f} %)"
                     + (f", {len(nog)} no_grasp" if nog else ""))
    wall = sorted(r["wall_s"] for r in rows)
    lines.append(f"median wall time per trial {wall[len(wall) // 2]:.1f} s, p95 {p95(wall):.1f} s (headless, {len(rows)} trials)")
    lines += height_lines(rows)
    bad = [r for r in rows if r["verified"] is False]
    lines.append(f"ground truth disagrees with grasp_exec on {len(bad)} trials" + (": " + ", ".join(r["trial_id"] for r in bad) if bad else ""))
    return lines


def growth(series, warm):
    """(value at trial `warm`, last value, relative growth) of one sampled series."""
    a, b = series[min(warm, len(series) - 1)], series[-1]
    return a, b, (b - a) / a if a else 0.0


def resources_section(rows, out_dir):
    """The soak's part of the report: each process's resident memory, open descriptors and threads after every
    trial, their growth from trial 50 (or a sixth of the batch, if shorter) to the last, and report_resources.png."""
    sampled = [r for r in rows if r.get("resources")]
    if len(sampled) < 2:
        return []
    warm = min(50, len(sampled) // 6)
    procs = sorted({n for r in sampled for n, v in r["resources"].items() if v})
    md = ["", f"## Resources over the batch ({len(sampled)} trials sampled; growth from trial {warm + 1} to the last)", "",
          "| process | memory MB | growth | descriptors | growth | threads | growth |", "|---|---|---|---|---|---|---|"]
    worst = 0.0
    series = {}
    for n in procs:
        cells = []
        for key, scale in (("rss_kb", 1 / 1024), ("fds", 1), ("threads", 1)):
            s = [r["resources"][n][key] * scale for r in sampled if r["resources"].get(n)]
            series[(n, key)] = s
            a, b, g = growth(s, warm)
            worst = max(worst, g)
            cells.append(f"{a:.0f} → {b:.0f}" if key != "rss_kb" else f"{a:.1f} → {b:.1f}")
            cells.append(f"{100 * g:+.1f} %")
        md.append(f"| {n} | " + " | ".join(cells) + " |")
    md.append(f"\nLargest growth: {100 * worst:+.1f} % (the soak's bound: 10 %). A restarted node starts its series again.")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    for i, (key, label) in enumerate((("rss_kb", "resident memory MB"), ("fds", "open descriptors"), ("threads", "threads"))):
        for n in procs:
            ax[i].plot(series[(n, key)], label=n)
        ax[i].set_xlabel("trial")
        ax[i].set_title(label)
    ax[0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "report_resources.png"), dpi=80)
    plt.close(fig)
    return md + ["", "![resources](report_resources.png)"]


def write_report(rows, out_dir, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    by = {}
    for r in rows:
        by.setdefault(r["object_name"] if r.get("object_name") else r["object"], []).append(r)
    names = list(by)
    md = [f"# {title}", "", f"{len(rows)} trials, written by `launch_scripts/trial_runner.py` ({time.strftime('%Y-%m-%d %H:%M')}).",
          "A trial succeeds when grasp_exec reports the grasp (force > 10 % of max after closing and after the lift) **and** the",
          f"simulator's ground truth has the object's base more than {LIFTED_M * 100:.0f} cm above where it started.", "",
          "An object of `urdf/hard/ungraspable.txt` succeeds when its trial ends with `no_grasp`.", "",
          "## Per object", "", "| object | trials | first attempt | within the retries | with the fallback | no_grasp | failed | median wall s |",
          "|---|---|---|---|---|---|---|---|"]
    for name in names:
        rs = by[name]
        n = len(rs)
        ok = [r for r in rs if r["success"] and r["verified"]]
        first = sum(1 for r in ok if r["attempts"] == 1)
        fb = sum(1 for r in ok if r.get("used_fallback"))
        within = len(ok) - fb
        wall = sorted(r["wall_s"] for r in rs)[n // 2]
        nog = sum(1 for r in rs if r["reason"] == "no_grasp")
        bad = sum(1 for r in rs if not correct(r))
        md.append(f"| {name} | {n} | {first} ({100 * first / n:.0f} %) | {within} ({100 * within / n:.0f} %) | {len(ok)} ({100 * len(ok) / n:.0f} %) | {nog} | {bad} | {wall:.1f} |")
    groups = {}
    for r in rows:
        groups.setdefault(group_of(r["object"]), []).append(r)
    md += ["", "## Per object group (the issue's targets: at least 95 % first attempt, at least 99 % within the retries)", "",
           "| group | trials | first attempt | within the retries |", "|---|---|---|---|"]
    for g, rs in groups.items():
        n = len(rs)
        ok = [r for r in rs if r["success"] and r["verified"]]
        first = sum(1 for r in ok if r["attempts"] == 1)
        within = sum(1 for r in ok if not r.get("used_fallback"))
        md.append(f"| {g} | {n} | {100 * first / n:.1f} % | {100 * within / n:.1f} % |")
    max_a = max([r["attempts"] for r in rows] + [1])
    md += ["", "## Attempts per trial (the Baxter project's Table III)", "",
           "| object | " + " | ".join(f"{k} attempt{'s' if k > 1 else ''}" for k in range(1, max_a + 1)) + " | failed |",
           "|---|" + "---|" * (max_a + 1)]
    for name in names:
        rs = by[name]
        cells = [sum(1 for r in rs if r["success"] and r["verified"] and r["attempts"] == k) for k in range(1, max_a + 1)]
        md.append(f"| {name} | " + " | ".join(str(c) for c in cells) + f" | {sum(1 for r in rs if not (r['success'] and r['verified']))} |")
    reasons = {}
    for r in rows:
        for a in r["attempt_log"]:
            if a["outcome"] != "ok":
                reasons[a["outcome"]] = reasons.get(a["outcome"], 0) + 1
        if not r["success"]:
            reasons["trial: " + r["reason"]] = reasons.get("trial: " + r["reason"], 0) + 1
    md += ["", "## Failure reasons (failed attempts, and trials that failed)", ""]
    md += [f"- {k}: {v}" for k, v in sorted(reasons.items())] or ["- none"]
    wall = sorted(r["wall_s"] for r in rows)
    sim = sorted(r["sim_s"] for r in rows)
    rtf = [r["sim_s"] / r["wall_s"] for r in rows if r["wall_s"] > 0 and r["sim_s"] > 0]
    total_wall = max(1e-9, sum(r["wall_s"] for r in rows))
    md += ["", "## Time per trial", "", f"- wall: median {wall[len(wall) // 2]:.1f} s, p95 {p95(wall):.1f} s, max {wall[-1]:.1f} s",
           f"- sim: median {sim[len(sim) // 2]:.1f} s"]
    if rtf:
        md.append(f"- real-time factor (sim s / wall s per trial): median {sorted(rtf)[len(rtf) // 2]:.2f}, "
                  f"whole batch {sum(r['sim_s'] for r in rows) / total_wall:.2f}")
    md.append("")
    stage_names = []
    for r in rows:
        for s in list(r.get("stages_wall", {})) + list(r["stages"]):
            if s not in stage_names:
                stage_names.append(s)
    md += ["| stage | median sim s | median wall s | wall share of the batch |", "|---|---|---|---|"]
    for s in stage_names:
        v = sorted(r["stages"].get(s, 0.0) for r in rows)
        w = sorted(r.get("stages_wall", {}).get(s, 0.0) for r in rows)
        share = sum(r.get("stages_wall", {}).get(s, 0.0) for r in rows) / total_wall
        md.append(f"| {s} | {v[len(v) // 2]:.2f} | {w[len(w) // 2]:.2f} | {100 * share:.1f} % |")
    cpu_file = os.path.join(out_dir, "cpu.json")
    if os.path.isfile(cpu_file):
        c = json.load(open(cpu_file))
        sim_total = max(1e-9, c["sim_s"])
        md += ["", f"CPU of each node's process over the batch (CPU s per sim s; {os.cpu_count()} cores here):", "",
               "| node | CPU s | CPU s per sim s |", "|---|---|---|"]
        md += [f"| {n} | {s:.1f} | {s / sim_total:.2f} |" for n, s in sorted(c["cpu_s"].items(), key=lambda kv: -kv[1])]
        md.append(f"| all | {sum(c['cpu_s'].values()):.1f} | {sum(c['cpu_s'].values()) / sim_total:.2f} |")
    md += resources_section(rows, out_dir)
    bad = [r for r in rows if not correct(r)]
    if bad:
        md += ["", "## Failed trials", "", "| trial | object | seed | reason | message |", "|---|---|---|---|---|"]
        md += [f"| {r['trial_id']} | {r['object']} | {r['seed']} | {r['reason']} | {r['message']} |" for r in bad]
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    first = [sum(1 for r in by[n] if r["success"] and r["verified"] and r["attempts"] == 1) / len(by[n]) * 100 for n in names]
    allok = [sum(1 for r in by[n] if r["success"] and r["verified"]) / len(by[n]) * 100 for n in names]
    x = range(len(names))
    ax[0].bar([i - 0.2 for i in x], first, 0.4, label="first attempt")
    ax[0].bar([i + 0.2 for i in x], allok, 0.4, label="overall")
    ax[0].set_xticks(list(x), [n.replace("tool_", "") for n in names], rotation=60, ha="right", fontsize=7)
    ax[0].set_ylabel("success %")
    ax[0].set_ylim(0, 105)
    ax[0].legend(loc="lower right")
    ax[0].set_title("success per object")
    ax[1].hist([r["attempts"] for r in rows], bins=[k + 0.5 for k in range(0, max_a + 1)], rwidth=0.8)
    ax[1].set_xlabel("attempts per trial")
    ax[1].set_ylabel("trials")
    ax[1].set_title("attempts (Table III)")
    ax[2].hist(wall, bins=20)
    ax[2].set_xlabel("wall s per trial")
    ax[2].set_title(f"time per trial (median {wall[len(wall) // 2]:.1f} s)")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "report.png"), dpi=90)
    md += ["", "![success, attempts, time](report.png)", "", "Rerun: `launch_scripts/trial " + " ".join(sys.argv[1:]) + "`", ""]
    with open(os.path.join(out_dir, "report.md"), "w") as f:
        f.write("\n".join(md))


def write_faults(rows, out_dir):
    """faults.md: each faulted trial's node, kill time, result and reason, the node's time until back, and
    the next trial's result. Returns the summary lines."""
    md = ["# Fault bench: a node killed (SIGKILL) mid-trial", "",
          "| trial | node killed | at (s after goal) | result | reason | node back after (s) | next trial |",
          "|---|---|---:|---|---|---:|---|"]
    n = ended = back5 = next_ok = 0
    for i, r in enumerate(rows):
        if "kill" not in r:
            continue
        n += 1
        k = r["kill"]
        hit = [x for x in r.get("faults", []) if x["node"] == k["node"]]
        back = hit[0]["back_s"] if hit else None
        nxt = rows[i + 1] if i + 1 < len(rows) else None
        ended += 1 if r.get("reason") and r["reason"] != "runner_timeout" else 0
        back5 += 1 if back is not None and back <= 5.0 else 0
        next_ok += 1 if nxt is not None and correct(nxt) else 0
        msg = (r.get("message") or "").replace("|", "/")[:160]
        md.append(f"| {r['trial_id']} | {k['node']} | {k['at_s']:.1f} | {'grasped' if r['success'] else 'failed'} | "
                  f"{r['reason']}: {msg} | {'not killed (the trial ended first)' if not hit else ('-' if back is None else f'{back:.1f}')} | "
                  f"{'-' if nxt is None else ('grasped' if nxt['success'] else nxt['reason']) + ('' if correct(nxt) else ' (wrong)')} |")
    lines = [f"{ended}/{n} faulted trials ended with a result", f"{back5}/{n} killed nodes back within 5 s",
             f"{next_ok}/{n} next trials correct"]
    md += ["", *[f"- {x}" for x in lines], ""]
    with open(os.path.join(out_dir, "faults.md"), "w") as f:
        f.write("\n".join(md))
    return lines + [f"fault table: {os.path.join(out_dir, 'faults.md')}"]


def _terminated(signum, _frame):
    """SIGTERM (`timeout`, a supervisor, `kill`) ends a batch as Ctrl-C does: the results so far are kept and
    the graph is stopped."""
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--objects", default="stapler", help="objects, URDF paths or groups, comma separated (default stapler)")
    ap.add_argument("--trials", type=int, default=1, help="seeded trials per object")
    ap.add_argument("--seed", type=int, default=1, help="first seed")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "trial"), help="results, frames, report")
    ap.add_argument("--graph", action="store_true", help="bring the graph up (and down) here")
    ap.add_argument("--gui", action="store_true", help="pybullet's GUI window (needs a display); default headless")
    ap.add_argument("--rtf", type=rtf_arg, default=None, metavar="X|max",
                    help="(with --graph) the simulator's real-time factor target: max (as fast as the graph keeps up; "
                         "the default headless) or a number (1.0: real time, the default with --gui)")
    ap.add_argument("--report", action="store_true", help="write report.md and report.png")
    ap.add_argument("--max-attempts", type=int, default=0, help="attempts before the fallback (0 = grasp_exec's default, 5)")
    ap.add_argument("--timeout", type=float, default=400.0, help="wall seconds per trial before giving up")
    ap.add_argument("--record", action="store_true", help="record each trial as a rosbag2 (MCAP) bag in OUT/bags/TRIAL_ID")
    ap.add_argument("--set", action="append", default=[], metavar="NODE:NAME:=VALUE",
                    help="a node parameter over its config/NODE.yaml value (with --graph), e.g. approach:settle_s:=0.1")
    ap.add_argument("--report-only", nargs="+", metavar="TRIALS.jsonl", help="write the report from these trial files and stop")
    ap.add_argument("--no-respawn", action="store_true", help="(with --graph) a node's death ends the batch instead of a restart")
    ap.add_argument("--kill", metavar="NODE[,NODE...]|all",
                    help="the fault bench (with --graph): SIGKILL each node at a random moment of --kill-trials trials, each "
                         "followed by a trial without a fault; writes faults.md")
    ap.add_argument("--kill-trials", type=int, default=3, help="faulted trials per killed node (default 3)")
    ap.add_argument("--clear", default=None, metavar="N|A-B",
                    help="clear-the-board scenes of N objects (or A to B, seeded per scene; 2-6) drawn from every group, "
                         "--trials scenes from --seed: picks placed beside the board until none is left, none has a grasp "
                         "or one fails (OUT/clear.md)")
    ap.add_argument("--kill-window", default="1,12", metavar="A,B",
                    help="the kill comes uniformly A..B wall s after the trial's goal is accepted (default 1,12)")
    a = ap.parse_args(argv)
    if a.trials < 1:
        ap.error("--trials must be at least 1")
    if a.report_only:
        os.makedirs(a.out, exist_ok=True)
        rows = []
        for f in a.report_only:
            with open(f) as fh:
                rows += [json.loads(l) for l in fh if l.strip()]
        if not rows:
            ap.error("--report-only: no trials in " + ", ".join(a.report_only))
        sources = ", ".join(os.path.basename(f) for f in a.report_only)
        if all("picks" in r for r in rows):   # clear-the-board scenes (OUT/scenes.jsonl)
            import clear_board
            for line in clear_board.write_report(rows, a.out, f"Clear the board: {len(rows)} scenes from {sources}"):
                print(f"[trial] {line}")
            return 0
        write_report(rows, a.out, f"Grasp trials: {len(rows)} from {sources}")
        for line in summarise(rows):
            print(f"[trial] {line}")
        print(f"[trial] report: {os.path.join(a.out, 'report.md')}")
        return 0
    extra = parse_overrides(a.set, "--set", ap.error)
    if extra and not a.graph:
        ap.error("--set needs --graph (the nodes read their parameters when they start)")
    if a.clear is not None:
        a.clear = clear_sizes(a.clear) or ap.error(f"--clear wants N or A-B objects per scene, 2 to 6, not {a.clear!r}")
    if a.clear and a.kill:
        ap.error("--clear and --kill do not go together")
    entries = expand(a.objects, a.trials, a.seed)
    objects = [o for o, _, _ in entries]
    plan = [(o.replace("*", SIZES[k % 3]), s0 + k, None) for o, n, s0 in entries for k in range(n)]
    if a.kill:
        if not a.graph:
            ap.error("--kill needs --graph (the runner kills the nodes it started)")
        if a.no_respawn:
            ap.error("--kill needs the graph's supervision (drop --no-respawn)")
        from pincer_launch import ALL_NODES as _all
        victims = list(_all) if a.kill == "all" else [n for n in a.kill.split(",") if n]
        if [n for n in victims if n not in _all]:
            ap.error(f"--kill: unknown nodes {[n for n in victims if n not in _all]}; known: {_all}")
        try:
            lo, hi = (float(x) for x in a.kill_window.split(","))
            assert 0 <= lo <= hi
        except (ValueError, AssertionError):
            ap.error("--kill-window wants A,B seconds with 0 <= A <= B")
        import random
        rng = random.Random(a.seed)
        base, plan = plan, []
        for j, node in enumerate(v for v in victims for _ in range(a.kill_trials)):
            o1, s1, _ = base[(2 * j) % len(base)]
            o2, s2, _ = base[(2 * j + 1) % len(base)]
            plan += [(o1, s1, (node, round(rng.uniform(lo, hi), 2))), (o2, s2, None)]
    os.makedirs(a.out, exist_ok=True)
    import signal
    signal.signal(signal.SIGTERM, _terminated)
    graph = None
    cpu_before: dict = {}  # CPU seconds of the graphs a restart replaced
    if a.graph:
        from pincer_launch import Graph, ALL_NODES, own_domain
        own_domain("trial")  # held until the runner ends: no other Pincer tool takes this domain meanwhile
        print(f"[trial] ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}", flush=True)
        nodes = list(ALL_NODES)
        sets = [("projection", "pixel_source:=grasp_point"), ("grasp_exec", f"result_dir:={os.path.join(a.out, 'results')}"),
                ("sim_bridge", f"object:={objects[0].replace('*', SIZES[0])}"), ("sim_bridge", f"seed:={a.seed}")]
        if any(is_tool(o) for o in objects):
            # (a tool_* name with a '*' size is resolved per trial)
            if not os.path.isfile(os.path.join(TOOL_MODEL, "model.json")):
                raise SystemExit(f"trial_runner: hand tools need the tool_id model in {TOOL_MODEL}: run launch_scripts/setup (it trains the model)")
            nodes.append("tool_id")
            sets.append(("tool_id", "max_rate_hz:=3.0"))  # grasp_exec needs a few classified frames, not all
        if a.gui:
            sets.append(("sim_bridge", "gui:=true"))
        # headless trials run as fast as the graph keeps up; with the GUI, at real time to watch
        sets.append(("sim_bridge", f"real_time_factor:={a.rtf or ('1.0' if a.gui else 'max')}"))
        sets += extra
        from pincer_launch import load_policy
        policy = None if a.no_respawn else load_policy()

        def new_graph(again=False):
            # (a graph started again appends to the first one's logs: what led to the restart stays readable)
            return Graph(nodes, log_dir=os.path.join(a.out, "logs"), overrides=sets, quiet=True, respawn=policy,
                         on_event=lambda level, n, text: print(f"\n[trial] {text}", flush=True)).start(append_logs=again)
        graph = new_graph()
    runner = None
    rows = []
    rc = 0
    try:
        if graph is not None:
            # the runner's rclpy participant joins once every node's endpoints exist (see bench/discovery_race.py)
            graph.require_up(60.0)
        runner = Runner(a.out, os.path.join(a.out, "bags") if a.record else None)
        runner.graph = graph
        runner.wait_ready(graph=graph)
        t0 = time.monotonic()
        if a.clear:
            import clear_board
            board = clear_board.Board(runner.node)
            scenes = []
            with open(os.path.join(a.out, "scenes.jsonl"), "w") as f:
                for k in range(a.trials):
                    seed = a.seed + k
                    objs = clutter_scene(seed, clear_size(seed, a.clear))
                    row = clear_board.clear_scene(runner, board, f"scene_s{seed}", objs, seed, max_picks=2 * len(objs), timeout=a.timeout)
                    scenes.append(row)
                    f.write(json.dumps(row) + "\n")
                    f.flush()
                    progress(k + 1, a.trials, t0, f"scene_s{seed}: {row['cleared']} of {len(objs)} cleared in {len(row['picks'])} picks")
            print()
            n_text = str(a.clear[0]) if a.clear[0] == a.clear[1] else f"{a.clear[0]}-{a.clear[1]}"
            for line in clear_board.write_report(scenes, a.out, f"Clear the board: {a.trials} scenes of {n_text} objects, seeds from {a.seed}"):
                print(f"[trial] {line}")
            return 0 if all(not r.get("error") for r in scenes) else 1
        with open(os.path.join(a.out, "trials.jsonl"), "w") as f:
            for i, (obj, seed, kill) in enumerate(plan):
                tid = f"{os.path.splitext(os.path.basename(obj))[0]}_s{seed}" + (f"_kill_{kill[0]}" if kill else "")
                runner.kill, runner.killed_at = kill, None
                t_trial = time.monotonic()
                restarted, gone = None, {}
                try:
                    r = runner.trial(tid, obj, seed, max_attempts=a.max_attempts, timeout=a.timeout)
                except GraphLost as e:
                    # a node that supervision gave up on (past its restart limit) died: the whole graph again, the batch goes
                    # on; the death's time is the kill's when this trial injected one, else when supervision saw it
                    gone, t_lost = e.gone, runner.killed_at or time.monotonic()
                    if graph is None or policy is None:
                        raise
                    print(f"\n[trial] {e}; starting the graph again", flush=True)
                    runner.close()
                    cpu_before = add_cpu(cpu_before, graph.cpu_seconds())
                    graph.stop()
                    graph = new_graph(again=True)
                    graph.require_up(60.0)
                    restarted = time.monotonic()
                    runner = Runner(a.out, os.path.join(a.out, "bags") if a.record else None)
                    runner.graph = graph
                    runner.wait_ready(graph=graph)
                    r = dict(trial_id=tid, object=obj, seed=seed, success=False, verified=None,
                             reason=runner.Trial.Result.REASON_NODE_LOST,
                             message=f"{', '.join(f'{n} {why}' for n, why in gone.items())}; the graph was started again",
                             attempts=0, wall_s=time.monotonic() - t_trial, sim_s=0.0, attempt_log=[], stages={})
                runner.kill = None
                faults = runner.exits_since(t_trial) if restarted is None else [(n, None, t_lost) for n in gone]
                if faults or kill:
                    # every node's current process up again before the next trial, and how long each took
                    whole = restarted is not None or runner.wait_graph_whole(60.0)
                    r["faults"] = []
                    for n, rc, te in faults:
                        back = (restarted - te) if restarted is not None else graph.back_after(n, te) if whole else None
                        r["faults"].append(dict(node=n, exit_code=rc, after_s=round(te - t_trial, 2),
                                                back_s=None if back is None else round(back, 2)))
                    if kill:
                        r["kill"] = dict(node=kill[0], at_s=kill[1])
                r["ended"] = time.strftime("%Y-%m-%dT%H:%M:%S")
                if graph is not None:
                    # the soak's samples: each process's memory, descriptors and threads after every trial
                    r["resources"] = dict(graph.resources(), trial_runner=process_resources(os.getpid()))
                rows.append(r)
                f.write(json.dumps(r) + "\n")
                f.flush()
                verdict = ("grasped" if r["success"] else r["reason"]) + ("" if correct(r) else " (fault)" if r.get("faults") else " (wrong)")
                if len(plan) > 1:
                    progress(i + 1, len(plan), t0, f"{tid} {verdict} in {r['attempts']} ({r['wall_s']:.0f} s)")
                else:
                    print(f"[trial] {tid}: {verdict} after {r['attempts']} attempt(s), {r['wall_s']:.1f} s wall, {r['sim_s']:.1f} s sim; {r['message']}")
                    for at in r["attempt_log"]:
                        print(f"[trial]   attempt {at['attempt']} ({at['source']}): {at['outcome']}, force {at['force_closed']:.1f} / {at['force_lifted']:.1f} N; {at['message']}")
                    print("[trial]   stages (sim s): " + ", ".join(f"{k} {v:.1f}" for k, v in r["stages"].items()))
        if len(plan) > 1:
            print()
        for line in summarise(rows):
            print(f"[trial] {line}")
        if graph is not None:
            # the graphs before a restart count too: CPU over the whole batch against its whole sim time
            cpu = add_cpu(cpu_before, graph.cpu_seconds())
            sim = sum(r["sim_s"] for r in rows)
            with open(os.path.join(a.out, "cpu.json"), "w") as f:
                json.dump(dict(cpu_s=cpu, sim_s=sim, wall_s=time.monotonic() - t0), f, indent=1)
            top = sorted(cpu.items(), key=lambda kv: -kv[1])
            print("[trial] CPU s per sim s: " + ", ".join(f"{n} {c / max(sim, 1e-9):.2f}" for n, c in top) +
                  f"; all nodes {sum(cpu.values()) / max(sim, 1e-9):.2f} (this machine: {os.cpu_count()} cores)")
        if a.report:
            write_report(rows, a.out, f"Grasp trials: {a.objects} (default {a.trials} per object), seeds from {a.seed}")
            print(f"[trial] report: {os.path.join(a.out, 'report.md')}")
        if a.kill:
            for line in write_faults(rows, a.out):
                print(f"[trial] {line}")
        print(f"[trial] results: {a.out}/trials.jsonl, per-trial JSON in {a.out}/results, debug frames in {a.out}/frames")
        rc = 0 if all(correct(r) for r in rows if not r.get("faults")) else 1
    except (RuntimeError, KeyboardInterrupt) as e:
        print(f"\n[trial] stopped: {e}", file=sys.stderr)
        rc = 2
    finally:
        if runner:
            runner.close()
        if graph is not None:
            graph.stop()
    return rc


if __name__ == "__main__":
    sys.exit(main())
