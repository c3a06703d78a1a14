"""Clear-the-board trials (trial_runner.py --clear N): a seeded scene of N objects (clutter_scene), then Trial
goals with `place` until the board is empty or a pick fails, each judged against the simulator's ground truth
(/sim/ground_truth/objects): which objects left the board (cleared), which moved more than 1 cm while staying
on it (disturbed), and whether one pick took two objects. grasp_exec chooses the object of each pick itself, easiest
first (every object in view planned with the others as the fingers' obstacles), so a scene ends when the board is
clear, when no object left has a grasp (`no_grasp`), or when the picks that failed with their object still on the
board are as many as the objects left. A pick that fails on an object sends its place (the last attempt's grasp point) in every later goal's
`pick_last`, so grasp_exec tries the other objects before it comes back to that one. An object counts as cleared when a pick that grasped and placed it took it, alone, off the board;
objects that left the board otherwise (knocked off, or a second one lifted with it) are counted apart."""
from __future__ import annotations

import collections
import json
import math
import os
import time

DISTURBED_M = 0.01   # a neighbour that moved this far while staying on the board was disturbed by the pick


class Board:
    """The latest ground truth of every object (a SceneObjects subscription on the runner's node)."""

    def __init__(self, node):
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from pincer_msgs.msg import SceneObjects
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.last = None
        self.in_jaws = set()   # indices of the objects seen in the jaws' grasp region since the last clear_jaws()
        node.create_subscription(SceneObjects, "/sim/ground_truth/objects", self._on, latched)

    def _on(self, m):
        self.last = m
        # only while the object rests on the board: the drop zone holds the objects placed before
        self.in_jaws |= {i for i, (j, on) in enumerate(zip(m.in_jaws, m.on_board)) if j and on}

    def clear_jaws(self):
        self.in_jaws = set()

    def snapshot(self):
        """[(name, (x, y, z), on_board)] or None before the first message."""
        m = self.last
        if m is None:
            return None
        return [(n, (p.position.x, p.position.y, p.position.z), bool(b)) for n, p, b in zip(m.names, m.poses, m.on_board)]


def judge_pick(before, after):
    """What one pick did to the scene: the objects that left the board, and those that moved more than
    DISTURBED_M while staying on it."""
    left, disturbed = [], []
    for (n, p0, on0), (_, p1, on1) in zip(before, after):
        if on0 and not on1:
            left.append(n)
        elif on0 and on1 and math.dist(p0[:2], p1[:2]) > DISTURBED_M:
            disturbed.append(n)
    return left, disturbed


def clear_scene(runner, board, scene_id: str, objects: list, seed: int, max_picks: int, timeout: float, poses=None):
    """One scene: reset (seeded poses, or `poses`: one (x, y, yaw) per object), picks until the board is clear or a
    pick fails. Returns the scene's row."""
    req = runner.ResetScene.Request(seed=seed, objects=[os.path.abspath(o) if o.endswith(".urdf") else o for o in objects])
    for x, y, yaw in poses or []:
        req.object_poses.append(runner.Pose2D(x=float(x), y=float(y), theta=float(yaw)))
    fut = runner.reset_cli.call_async(req)
    runner.spin(60.0, until=fut.done)
    if not fut.done() or not fut.result().success:
        return dict(scene_id=scene_id, seed=seed, objects=objects, error=f"reset failed: {fut.result().message if fut.done() else 'timed out'}",
                    picks=[], cleared=0, graspable=0)
    names = list(fut.result().object_names)
    runner.scene_reset()
    board.last = None
    runner.spin(5.0, until=lambda: board.snapshot() is not None and [n for n, _, _ in board.snapshot()] == names)
    from geometry_msgs.msg import Point
    picks, t0, pick_last = [], time.monotonic(), []
    for k in range(max_picks):
        before = board.snapshot()
        if before is None or not any(on for _, _, on in before):
            break
        tid = f"{scene_id}_pick{k + 1}"
        runner.events.clear()
        runner.event_wall.clear()
        runner.frame_dir = os.path.join(runner.out_dir, "frames", tid)
        os.makedirs(runner.frame_dir, exist_ok=True)
        t_pick = time.monotonic()
        board.clear_jaws()
        goal = runner.Trial.Goal(trial_id=tid, grasp_source="grasp_point", place=True, pick_last=[Point(x=x, y=y) for x, y in pick_last])
        r, why = runner.send_trial(goal, timeout)
        runner.frame_dir = None
        runner.spin(1.0)   # the ground truth after the place
        after = board.snapshot() or before
        left, disturbed = judge_pick(before, after)
        # the hand-tool method's second grasp-region condition, on ground truth: every object on the board that
        # was ever in the jaws' region during the pick (the fingers open on the way down, closed in the lift)
        in_jaws = [names[i] for i in sorted(board.in_jaws) if i < len(names)]
        pick = dict(trial_id=tid, wall_s=time.monotonic() - t_pick, left_board=left, disturbed=disturbed, in_jaws=in_jaws,
                    stages=[e.stage for e in runner.events])
        if r is None:
            pick.update(reason="runner_timeout", success=False, placed=False, message=why, sim_s=0.0, attempts=0)
        else:
            pick.update(reason=r.reason, success=bool(r.success), placed=bool(r.placed), message=r.message, sim_s=r.sim_seconds,
                        attempts=int(r.attempts))
        picks.append(pick)
        if not (pick["success"] and pick["placed"] and left):
            # the failed picks whose object is still on the board (a grasp that was not put down took it off)
            failed = [p for p in picks if not p["left_board"]]
            tried_at = [(a.position.x, a.position.y) for a in (r.attempt_log if r is not None else [])]
            still_on = sum(on for _, _, on in after)
            if pick["reason"] == "no_grasp" or not tried_at or len(failed) >= still_on:
                break
            pick_last.append(tried_at[-1])
    final = board.snapshot() or []
    on_board = [n for n, _, on in final if on]
    from trial_runner import expects_no_grasp
    ungraspable_names = [os.path.splitext(os.path.basename(o))[0] for o in objects if expects_no_grasp(o)]
    last = picks[-1]["reason"] if picks else None
    row = dict(scene_id=scene_id, seed=seed, objects=objects, names=names, picks=picks, left_on_board=on_board,
               ungraspable=ungraspable_names,
               # an ungraspable object still on the board at the end, and the scene's last pick said no_grasp
               ungraspable_left_no_grasp=sum(1 for n in ungraspable_names if n in on_board) if last == "no_grasp" else 0,
               disturbed=sum(len(p["disturbed"]) for p in picks), wall_s=time.monotonic() - t0)
    row.update(accounting(row))
    return row


def accounting(row) -> dict:
    """A scene's counts from its picks and its final ground truth. cleared: picks that grasped and placed an object
    they took off the board; off_at_start: objects off the board at the end that no pick took off (they slid off
    while the scene settled, before the first pick: not the picker's to clear); knocked_off: every other object
    that left the board; graspable: the objects on the board at the start that are not expected to be no_grasp;
    two_at_once: picks that took two or more objects off the board that had been in the jaws' region (lifted
    together; one pushed off the board from outside the jaws is knocked off)."""
    names, picks, on_board = row["names"], row["picks"], row["left_on_board"]
    cleared = sum(1 for p in picks if p["success"] and p["placed"] and p["left_board"])
    off = collections.Counter(names) - collections.Counter(on_board) - collections.Counter(n for p in picks for n in p["left_board"])
    off_at_start = sorted(off.elements())
    ungraspable = collections.Counter(row["ungraspable"])
    lifted = [set(p["left_board"]) & set(p.get("in_jaws", p["left_board"])) for p in picks]
    return dict(cleared=cleared, off_at_start=off_at_start, two_at_once=sum(len(t) > 1 for t in lifted),
                knocked_off=len(names) - len(on_board) - cleared - len(off_at_start),
                graspable=len(names) - sum(ungraspable.values()) - sum((collections.Counter(off_at_start) - ungraspable).values()))


def region_clear(pick) -> bool:
    """A grasped pick's region check: no object but the one it took off the board was ever in the jaws' region."""
    return len(pick["left_board"]) == 1 and pick.get("in_jaws", []) == pick["left_board"]


def tools_in(row) -> int:
    from trial_runner import is_tool
    return sum(1 for o in row["objects"] if is_tool(o))


def recount(rows) -> list:
    """The rows with their counts made anew from their picks and ground truth (rows written before off_at_start
    was counted too)."""
    return [r if r.get("error") else {**r, **accounting(r)} for r in rows]


def summary(rows) -> dict:
    """The report's figures over recounted rows."""
    picks = [p for r in rows for p in r["picks"]]
    # the region check over the grasped picks, of every scene and of the scenes with two or more tools
    grasped = [p for p in picks if p["success"]]
    tool_grasped = [p for r in rows if tools_in(r) >= 2 for p in r["picks"] if p["success"]]
    good = [p for p in picks if p["success"] and p["placed"] and len(p["left_board"]) == 1]
    cleared = sum(r["cleared"] for r in rows)
    graspable = sum(r["graspable"] for r in rows)
    reasons = {}
    for p in picks:
        if not (p["success"] and p["placed"]):
            why = p["reason"] if not p["success"] else "not_placed"   # grasped, but the force stayed after opening
            reasons[why] = reasons.get(why, 0) + 1
    times = sorted(p["wall_s"] for p in good)
    return dict(scenes=len(rows), objects=sum(len(r["objects"]) for r in rows), graspable=graspable, cleared=cleared,
                cleared_share=cleared / graspable if graspable else None, picks=len(picks),
                picks_per_cleared=len(picks) / cleared if cleared else None,
                two_at_once=sum(r["two_at_once"] for r in rows), disturbed=sum(r["disturbed"] for r in rows),
                knocked_off=sum(r.get("knocked_off", 0) for r in rows),
                off_at_start=sum(len(r.get("off_at_start", [])) for r in rows),
                ungraspable=sum(len(r.get("ungraspable", [])) for r in rows),
                ungraspable_left_no_grasp=sum(r.get("ungraspable_left_no_grasp", 0) for r in rows),
                region_checked=len(grasped), region_clear=sum(region_clear(p) for p in grasped),
                tool_scenes=sum(1 for r in rows if tools_in(r) >= 2), tool_region_checked=len(tool_grasped),
                tool_region_clear=sum(region_clear(p) for p in tool_grasped),
                failures=reasons, scenes_with_error=sum(1 for r in rows if r.get("error")),
                median_pick_wall_s=times[len(times) // 2] if times else None)


def write_report(rows, out_dir, title) -> list:
    rows = recount(rows)
    s = summary(rows)
    with open(os.path.join(out_dir, "clear.json"), "w") as f:
        json.dump(dict(summary=s, scenes=rows), f, indent=1)
    fmt = (lambda x, p=2: "-" if x is None else f"{x:.{p}f}")
    lines = [f"# {title}", "",
             "| scenes | objects (graspable) | cleared | picks per cleared object | two at once | knocked off | off the board before the first pick | neighbours disturbed | ungraspable left as no_grasp | median pick (wall s) | failures |",
             "|---|---|---|---|---|---|---|---|---|---|---|",
             f"| {s['scenes']} | {s['objects']} ({s['graspable']}) | {s['cleared']} ({fmt(100 * s['cleared_share'] if s['cleared_share'] is not None else None, 1)} %) | "
             f"{fmt(s['picks_per_cleared'])} | {s['two_at_once']} | {s['knocked_off']} | {s['off_at_start']} | {s['disturbed']} | {s['ungraspable_left_no_grasp']} of {s['ungraspable']} | "
             f"{fmt(s['median_pick_wall_s'], 1)} | "
             f"{', '.join(f'{k} {v}' for k, v in sorted(s['failures'].items())) or '-'} |", "",
             f"Grasp region (nothing but the picked object in the jaws' region, simulator ground truth): "
             f"{s['region_clear']} of {s['region_checked']} grasped picks; in the {s['tool_scenes']} scenes with two or more tools "
             f"{s['tool_region_clear']} of {s['tool_region_checked']}.", "",
             "| scene | objects | cleared | picks (reason of the last) | left on the board |", "|---|---|---|---|---|"]
    for r in rows:
        last = r["picks"][-1]["reason"] if r["picks"] else r.get("error", "-")
        lines.append(f"| {r['scene_id']} | {', '.join(os.path.splitext(os.path.basename(o))[0] for o in r['objects'])} | "
                     f"{r['cleared']} / {len(r['objects'])} | {len(r['picks'])} ({last}) | {', '.join(r.get('left_on_board', [])) or '-'} |")
    with open(os.path.join(out_dir, "clear.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    return [f"{s['cleared']} of {s['graspable']} graspable objects cleared in {s['scenes']} scenes, {s['picks']} picks, "
            f"{s['two_at_once']} picks took two objects, {s['disturbed']} neighbours disturbed; failures {s['failures'] or 'none'}",
            f"report: {os.path.join(out_dir, 'clear.md')}"]
