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
NAME:N:S also its first seed. --report-only F.jsonl ... rewrites the report from earlier runs' trials. --graph brings the graph up itself (else it
must be running in this ROS_DOMAIN_ID). --report writes report.md with PNG plots (success per object,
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
from pincer_launch import BIN, ROOT, parse_overrides  # noqa: E402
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
    for o, _, _ in out:
        if o.startswith("@"):
            raise SystemExit(f"trial_runner: unknown group {o}; known: {', '.join(GROUPS)}")
        if o.endswith(".urdf") and not os.path.isfile(o):
            raise SystemExit(f"trial_runner: object URDF not found: {o}")
    return out


def is_tool(obj: str) -> bool:
    return os.path.basename(obj).startswith("tool_")


def expects_no_grasp(obj: str) -> bool:
    return os.path.splitext(os.path.basename(obj))[0] in UNGRASPABLE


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
        self.rclpy = rclpy
        self._own = not rclpy.ok()
        if self._own:
            rclpy.init()
        self.node = rclpy.create_node("trial_runner")
        rel = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.Trial, self.ResetScene, self.Pose2D = Trial, ResetScene, Pose2D
        self.trial_client = ActionClient(self.node, Trial, "/pincer/trial")
        self.goal_handle = None
        self.displace_pub = self.node.create_publisher(Pose2D, "/sim/displace_object", rel)
        self.reset_cli = self.node.create_client(ResetScene, "/sim/reset")
        self.events, self.gt, self.debug = [], None, None
        self.node.create_subscription(PoseStamped, "/sim/ground_truth/object_pose", self._on_gt, latched)
        self.node.create_subscription(CompressedImage, "/pincer/debug/image/compressed", self._on_debug, qos_profile_sensor_data)
        self.out_dir = out_dir
        self.frame_dir = None
        self.on_event = None

    def _on_gt(self, m):
        self.gt = m

    def _on_debug(self, m):
        self.debug = m

    def _on_event(self, m):
        self.events.append(m)
        if self.frame_dir and self.debug is not None:
            ext = "jpg" if "jpeg" in self.debug.format else "png"
            name = f"{len(self.events):02d}_a{m.attempt}_{m.stage}.{ext}"
            with open(os.path.join(self.frame_dir, name), "wb") as f:
                f.write(bytes(self.debug.data))
        if self.on_event:
            self.on_event(m)

    def spin(self, seconds: float, until=None):
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
            if until and until():
                return True
        return False

    def wait_ready(self, timeout=120.0, graph=None):
        t0 = time.monotonic()
        while not self.reset_cli.wait_for_service(timeout_sec=1.0):
            if graph is not None and graph.dead():
                raise RuntimeError(f"graph process died: {graph.dead()} (see its log)")
            if time.monotonic() - t0 > timeout:
                raise RuntimeError("/sim/reset did not appear")
        # grasp_exec serves the trial action: wait until it is discovered
        if not self.spin(timeout, until=lambda: self.trial_client.server_is_ready()):
            raise RuntimeError("no server of the /pincer/trial action (grasp_exec)")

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
        p = subprocess.Popen([os.path.join(BIN, "pincer_bag"), "record", "-o", bag, "-x", "/cameras/right_hand_camera/image_raw"],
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
        none = obj == "none"
        self.gt = None
        self.spin(1.0, until=lambda: none or self.gt is not None)
        z0 = self.gt_z()
        self.events.clear()
        self.frame_dir = os.path.join(self.out_dir, "frames", trial_id)
        os.makedirs(self.frame_dir, exist_ok=True)
        src = source or ("tool_id" if is_tool(obj) else "grasp_point")
        r, why = self.send_trial(self.Trial.Goal(trial_id=trial_id, grasp_source=src, max_attempts=max_attempts), timeout)
        self.frame_dir = None
        wall = time.monotonic() - t0
        if r is None:
            return dict(trial_id=trial_id, object=obj, seed=seed, success=False, verified=False, reason="runner_timeout",
                        message=why, attempts=0, wall_s=wall, sim_s=0.0, attempt_log=[], stages={})
        full = read_record(r.record_file)
        self.spin(0.3)  # the latest ground truth
        z1 = self.gt_z()
        lifted = z0 is not None and z1 is not None and z1 - z0 > LIFTED_M
        return dict(trial_id=trial_id, object=obj, object_name=reply.object_name, seed=seed, grasp_source=r.grasp_source, tool=r.tool,
                    success=bool(r.success), verified=bool(r.success) == lifted, lifted_m=(z1 - z0) if z0 is not None and z1 is not None else None,
                    reason=r.reason, message=full.get("message", r.message), attempts=int(r.attempts), used_fallback=bool(r.used_fallback),
                    attempt_log=[dict(attempt=a.attempt, source=a.pixel_source, outcome=a.outcome,
                                      message=full_attempt_message(full, i, a.message),
                                      force_closed=a.force_closed, force_lifted=a.force_lifted, yaw=a.yaw,
                                      position=[a.position.x, a.position.y, a.position.z]) for i, a in enumerate(r.attempt_log)],
                    stages=dict(zip(r.stage_names, r.stage_seconds)), sim_s=r.sim_seconds, wall_s=wall,
                    true_height=finite(reply.object_height), object_height=finite(r.object_height),
                    object_height_sigma=finite(r.object_height_sigma))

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
        try:
            if not self.spin(timeout, until=res.done):
                gh.cancel_goal_async()
                if not self.spin(60.0, until=res.done):
                    return None, f"no trial result within {timeout:.0f} s, nor after a cancel"
            return res.result().result, None
        finally:
            self.goal_handle = None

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
    bad = [r for r in rows if not r["verified"]]
    lines.append(f"ground truth disagrees with grasp_exec on {len(bad)} trials" + (": " + ", ".join(r["trial_id"] for r in bad) if bad else ""))
    return lines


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
    md += ["", "## Time per trial", "", f"- wall: median {wall[len(wall) // 2]:.1f} s, p95 {p95(wall):.1f} s, max {wall[-1]:.1f} s",
           f"- sim: median {sim[len(sim) // 2]:.1f} s", ""]
    stage_names = []
    for r in rows:
        for s in r["stages"]:
            if s not in stage_names:
                stage_names.append(s)
    md += ["| stage | median sim s |", "|---|---|"]
    for s in stage_names:
        v = sorted(r["stages"].get(s, 0.0) for r in rows)
        md.append(f"| {s} | {v[len(v) // 2]:.2f} |")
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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--objects", default="stapler", help="objects, URDF paths or groups, comma separated (default stapler)")
    ap.add_argument("--trials", type=int, default=1, help="seeded trials per object")
    ap.add_argument("--seed", type=int, default=1, help="first seed")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "trial"), help="results, frames, report")
    ap.add_argument("--graph", action="store_true", help="bring the graph up (and down) here")
    ap.add_argument("--gui", action="store_true", help="pybullet's GUI window (needs a display); default headless")
    ap.add_argument("--report", action="store_true", help="write report.md and report.png")
    ap.add_argument("--max-attempts", type=int, default=0, help="attempts before the fallback (0 = grasp_exec's default, 5)")
    ap.add_argument("--timeout", type=float, default=400.0, help="wall seconds per trial before giving up")
    ap.add_argument("--record", action="store_true", help="record each trial as a rosbag2 (MCAP) bag in OUT/bags/TRIAL_ID")
    ap.add_argument("--set", action="append", default=[], metavar="NODE:NAME:=VALUE",
                    help="a node parameter over its config/NODE.yaml value (with --graph), e.g. approach:settle_s:=0.1")
    ap.add_argument("--report-only", nargs="+", metavar="TRIALS.jsonl", help="write the report from these trial files and stop")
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
        write_report(rows, a.out, f"Grasp trials: {len(rows)} from {', '.join(os.path.basename(f) for f in a.report_only)}")
        for line in summarise(rows):
            print(f"[trial] {line}")
        print(f"[trial] report: {os.path.join(a.out, 'report.md')}")
        return 0
    extra = parse_overrides(a.set, "--set", ap.error)
    if extra and not a.graph:
        ap.error("--set needs --graph (the nodes read their parameters when they start)")
    entries = expand(a.objects, a.trials, a.seed)
    objects = [o for o, _, _ in entries]
    os.makedirs(a.out, exist_ok=True)
    graph = None
    if a.graph:
        from pincer_launch import Graph, ALL_NODES
        nodes = list(ALL_NODES)
        sets = [("projection", "pixel_source:=grasp_point"), ("grasp_exec", f"result_dir:={os.path.join(a.out, 'results')}"),
                ("sim_bridge", f"object:={objects[0].replace('*', SIZES[0])}"), ("sim_bridge", f"seed:={a.seed}")]
        if any(is_tool(o) for o in objects):
            # (a tool_* name with a '*' size is resolved per trial)
            if not os.path.isfile(os.path.join(TOOL_MODEL, "model.json")):
                raise SystemExit(f"trial_runner: hand tools need the tool_id model in {TOOL_MODEL}: run launch_scripts/tool_id_eval first")
            nodes.append("tool_id")
            sets.append(("tool_id", "max_rate_hz:=3.0"))  # grasp_exec needs a few classified frames, not all
        if a.gui:
            sets.append(("sim_bridge", "gui:=true"))
        sets += extra
        graph = Graph(nodes, log_dir=os.path.join(a.out, "logs"), overrides=sets, quiet=True).start()
    runner = None
    rows = []
    rc = 0
    try:
        if graph is not None:
            # the runner's rclpy participant joins once every node's endpoints exist (see bench/discovery_race.py)
            graph.require_up(60.0)
        runner = Runner(a.out, os.path.join(a.out, "bags") if a.record else None)
        runner.wait_ready(graph=graph)
        plan = [(o.replace("*", SIZES[k % 3]), s0 + k) for o, n, s0 in entries for k in range(n)]
        t0 = time.monotonic()
        with open(os.path.join(a.out, "trials.jsonl"), "w") as f:
            for i, (obj, seed) in enumerate(plan):
                if graph is not None and graph.dead():
                    raise RuntimeError(f"graph process died: {graph.dead()}; logs in {a.out}/logs")
                tid = f"{os.path.splitext(os.path.basename(obj))[0]}_s{seed}"
                r = runner.trial(tid, obj, seed, max_attempts=a.max_attempts, timeout=a.timeout)
                r["ended"] = time.strftime("%Y-%m-%dT%H:%M:%S")
                rows.append(r)
                f.write(json.dumps(r) + "\n")
                f.flush()
                verdict = ("grasped" if r["success"] else r["reason"]) + ("" if correct(r) else " (wrong)")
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
        if a.report:
            write_report(rows, a.out, f"Grasp trials: {a.objects} (default {a.trials} per object), seeds from {a.seed}")
            print(f"[trial] report: {os.path.join(a.out, 'report.md')}")
        print(f"[trial] results: {a.out}/trials.jsonl, per-trial JSON in {a.out}/results, debug frames in {a.out}/frames")
        rc = 0 if all(correct(r) for r in rows) else 1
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
