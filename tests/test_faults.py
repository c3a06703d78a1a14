"""A node killed mid-trial (the fault bench's small slice): `trial --kill` SIGKILLs motion, grasp_exec, approach
and the simulator while a trial runs on the whole graph. Each faulted trial ends with exactly one result that
names the lost node (or grasps, when the restarted node answered in time), the node is restarted, and the next
trial is judged correct by the simulator's ground truth. The long run is `launch_scripts/trial --kill all` (docs/faults.md)."""
import json
import os
import subprocess
import sys
import time

import pytest

from conftest import ROOT, Launch, fresh_domain

pytestmark = pytest.mark.timeout(900)


def test_a_trial_survives_its_motion_approach_grasp_exec_and_simulator_being_killed(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain()))
    out = tmp_path / "faults"
    r = subprocess.run([sys.executable, os.path.join(ROOT, "launch_scripts", "trial_runner.py"), "--graph", "--objects", "box", "--trials", "3",
                        "--seed", "3", "--kill", "motion,grasp_exec,approach,sim_bridge", "--kill-trials", "1", "--kill-window", "3.5,5",
                        "--report", "--out", str(out)], env=env, capture_output=True, text=True, timeout=840)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    rows = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert len(rows) == 8, [x["trial_id"] for x in rows]  # one result per trial: 4 faulted, each followed by a clean one
    # the soak's samples after every trial: each node's memory, descriptors and threads, in the report too
    for x in rows:
        res = x["resources"]
        assert res["sim_bridge"]["rss_kb"] > 10_000 and res["contour"]["fds"] > 3 and res["trial_runner"]["threads"] >= 1, res
    assert "## Resources over the batch (8 trials sampled" in (out / "report.md").read_text()
    assert (out / "report_resources.png").stat().st_size > 1000
    for faulted, nxt in zip(rows[0::2], rows[1::2]):
        node = faulted["kill"]["node"]
        killed = [f for f in faulted["faults"] if f["node"] == node]
        assert killed and killed[0]["exit_code"] == -9, faulted
        assert killed[0]["back_s"] is not None, faulted  # restarted and up before the next trial
        if faulted["success"]:
            assert faulted["verified"], faulted  # the restarted node answered in time: a real grasp
        else:
            assert faulted["reason"] == "node_lost" and node in faulted["message"], (faulted["reason"], faulted["message"])
            if node == "sim_bridge":
                # the runner cancels the trial (its scene is gone) and the simulator alone is restarted
                assert "the graph was started again" not in faulted["message"], faulted["message"]
            if node == "approach":
                # noticed by the approach's silence (25 s without a step), not its 60 s result bound
                assert faulted["sim_s"] < 50, (faulted["sim_s"], faulted["message"])
        assert "faults" not in nxt and nxt["success"] and nxt["verified"], (nxt["reason"], nxt["message"])
    table = (out / "faults.md").read_text()
    assert all(f"| {n} |" in table for n in ("motion", "grasp_exec", "approach", "sim_bridge")), table
    assert "4/4 faulted trials ended with a result" in table, table
    # the restarted simulator's clock carried on from the graph's: no node saw a new clock line begin
    logs = out / "logs"
    assert "start_time_s:=" in r.stdout, r.stdout[-2000:]
    for n in ("grasp_exec", "motion", "approach", "contour"):
        text = (logs / f"{n}.log").read_text()
        assert "a new simulator" not in text, (n, [line for line in text.splitlines() if "clock" in line][:5])


def test_mutated_messages_on_every_subscribed_topic_leave_the_graph_grasping(tmp_path):
    """The live fuzz's slice: 20 s of damaged and ill-valued messages on every topic a node subscribes to,
    /clock included (each node refuses clock samples off its clock's line, pincer_common::clock), a tenth of
    them well-formed but stamped far in the future; no node dies or stops its graph, and the trial afterwards
    grasps (launch_scripts/live_fuzz.py). Without the nodes' FutureStamps filter the forged stamps fill the
    approach node's detections store and projection's and grasp_point's pairings, and the trial fails."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain()))
    out = tmp_path / "fuzz"
    r = subprocess.run([sys.executable, os.path.join(ROOT, "launch_scripts", "live_fuzz.py"), "--seconds", "20", "--rate", "200",
                        "--seed", "2", "--forged-stamps", "0.1", "--out", str(out)], env=env, capture_output=True, text=True, timeout=600)
    rep = json.loads((out / "live_fuzz.json").read_text()) if (out / "live_fuzz.json").exists() else {}
    assert r.returncode in (0, 1) and rep, (r.stdout[-3000:], r.stderr[-2000:])
    assert not rep["died"] and rep["messages"] >= 3000 and len(rep["sent"]) >= 15 and "/clock" in rep["sent"] and rep["kinds"]["huge_length"] > 100, rep
    assert rep["kinds"]["forged_stamp"] > 200, rep
    assert rep["trial"] is not None and rep["trial"]["success"] and rep["trial"]["verified"], rep
    assert r.returncode == 0, (r.stdout[-3000:], r.stderr[-2000:])


def test_a_simulator_started_again_by_hand_from_an_earlier_time_leaves_the_graph_grasping(tmp_path):
    """A graph whose simulator is started by hand, not by launch: it dies mid-trial and a new sim_bridge begins its
    clock at 0 while the nodes hold frames, transforms and stamps from 200 s on. The trial in flight ends with
    `node_lost` naming the clock's jump back; each node clears what it keeps by stamp when its clock runs back
    (pincer_common::ros::ClockJumps, as tf2 clears its buffer); and the next trial, on the new simulator, grasps.
    Without the clearing (checked once by disabling it) the next trial fails: camera_ingest refuses every new frame
    as out of stamp order, and the approach steps on what the old clock left (it ended `out_of_reach`)."""
    sys.path.insert(0, os.path.join(ROOT, "launch_scripts"))
    from pincer_launch import ALL_NODES, command
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain()))
    logs = tmp_path / "logs"
    others = [n for n in ALL_NODES if n != "sim_bridge"]
    launch = Launch(logs, others, env=env)

    def simulator(start_s):
        with open(tmp_path / f"sim_bridge_from_{start_s}.log", "w") as log:
            return subprocess.Popen(command("sim_bridge", [("sim_bridge", "real_time_factor:=max"), ("sim_bridge", f"start_time_s:={start_s}")]),
                                    env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)

    def trial(name):
        return subprocess.Popen([sys.executable, os.path.join(ROOT, "launch_scripts", "trial_runner.py"), "--objects", "box", "--trials", "1",
                                 "--seed", "4", "--timeout", "120", "--out", str(tmp_path / name)], env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)

    def result(name, p):
        out = p.communicate(timeout=400)[0]
        f = tmp_path / name / "trials.jsonl"
        rows = [json.loads(line) for line in f.read_text().splitlines()] if f.exists() else []
        assert len(rows) == 1, (name, out[-3000:])
        return rows[0]

    sim = simulator(200)
    try:
        first = trial("killed")
        t0 = time.monotonic()
        while "attempt 1: approach" not in ((logs / "grasp_exec.log").read_text() if (logs / "grasp_exec.log").exists() else ""):
            if first.poll() is not None or time.monotonic() - t0 > 120:
                first.kill()
                raise AssertionError(f"the first trial did not reach its approach: {first.communicate()[0][-3000:]}")
            time.sleep(0.1)
        sim.kill()
        sim.wait()
        sim = simulator(0)
        lost = result("killed", first)
        assert lost["reason"] == "node_lost" and "the clock ran back" in lost["message"], (lost["reason"], lost["message"])
        nxt = result("after", trial("after"))
        assert nxt["success"] and nxt["verified"], (nxt["reason"], nxt["message"])
        for n in ("camera_ingest", "grasp_point", "projection", "approach", "grasp_exec"):
            text = (logs / f"{n}.log").read_text()
            assert "the clock ran back" in text, (n, [line for line in text.splitlines() if "clock" in line][:5])
    finally:
        sim.kill()
        sim.wait()
        launch.stop()
