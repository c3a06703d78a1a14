"""The simulator's pacing (pincer_sim.pacing): the real-time factor parameter and the keep-up rule that holds
the next camera frame until the perception nodes have answered the last ones, and the QoS a watching subscriber
asks for. No ROS graph: the stamps and publisher profiles are fed in."""
import math

import pytest

from pincer_sim.pacing import KeepUp, parse_rtf, rate_mismatch, steps_per_sample

MS = 1_000_000
OBS, TOOL = "/pincer/object/observation", "/pincer/tool/classification"


@pytest.mark.parametrize("hz, n, runs_at", [(120, 2, 120.0), (100, 2, 120.0), (48, 5, 48.0), (50, 5, 48.0), (10, 24, 10.0),
                                             (7, 34, 240 / 34), (1000, 1, 240.0)])
def test_a_stream_goes_out_every_nth_step_at_the_rate_that_gives(hz, n, runs_at):
    assert steps_per_sample(240.0, hz) == (n, pytest.approx(runs_at))
    mismatch = rate_mismatch(240.0, hz)
    assert (mismatch is None) == (runs_at == hz)
    if mismatch is not None:
        assert f"runs at {runs_at:g} Hz" in mismatch


@pytest.mark.parametrize("value, want", [("max", 0.0), ("MAX ", 0.0), (0, 0.0), (0.0, 0.0), (1, 1.0), (2.5, 2.5), ("3", 3.0)])
def test_rtf_parses_numbers_and_max(value, want):
    assert parse_rtf(value) == want


@pytest.mark.parametrize("value", ["fast", "", -1.0, math.nan, math.inf, True, None, [1.0]])
def test_rtf_refuses_anything_else_with_the_reason(value):
    with pytest.raises(ValueError, match="real_time_factor must be a positive number or 'max'"):
        parse_rtf(value)


def frames(k, n, period=100):
    for i in range(n):
        k.frame_sent((i + 1) * period * MS)


def test_the_next_frame_waits_for_the_frame_lag_before_the_last():
    k = KeepUp([OBS], lag_frames=1)
    k.frame_sent(100 * MS)
    assert k.behind({OBS}) == []  # one frame out: nothing due yet
    k.frame_sent(200 * MS)
    assert k.due() == 100 * MS and k.behind({OBS}) == [OBS]
    k.answered(OBS, 100 * MS)
    assert k.behind({OBS}) == []  # the node works on frame 2 while frame 3 renders
    assert k.behind(set()) == []  # a topic with no publisher is not waited on
    k0 = KeepUp([OBS], lag_frames=0)
    k0.frame_sent(100 * MS)
    assert k0.behind({OBS}) == [OBS]


def test_a_stalled_topic_is_skipped_until_it_catches_up():
    k = KeepUp([OBS, TOOL], lag_frames=1)
    frames(k, 2)
    k.answered(TOOL, 100 * MS)
    assert k.behind({OBS, TOOL}) == [OBS]
    k.stalled([OBS])
    assert k.stalls[OBS] == 1 and k.stalls[TOOL] == 0
    k.frame_sent(300 * MS)
    k.answered(TOOL, 200 * MS)
    assert k.behind({OBS, TOOL}) == []  # skipped: the simulator does not wait on it at every frame
    k.answered(OBS, 100 * MS)  # it answers the frame it missed: waited on again
    assert OBS not in k.skipped and k.behind({OBS, TOOL}) == [OBS]


def test_command_line_assignments_are_read_for_the_node_itself():
    """sim_bridge applies `-p` last (rcl would let its params file's section win, and keep the file's type)."""
    from sim_bridge import cli_overrides
    argv = ["sim_bridge.py", "--ros-args", "--params-file", "f.yaml", "-p", "real_time_factor:=max", "--param", "seed:=3",
            "-p", "sim_bridge:camera_hz:=5.0", "-p", "other_node:seed:=9", "-p", "keep_up_topics:=[/a, /b]", "-r", "x:=y"]
    assert cli_overrides(argv) == {"real_time_factor": "max", "seed": 3, "camera_hz": 5.0, "keep_up_topics": ["/a", "/b"]}
    assert cli_overrides(["sim_bridge.py", "-p", "seed:=3"]) == {}  # not ROS arguments


@pytest.mark.parametrize("arg, why", [("real_time_factor:=fast", "positive number or 'max'"), ("seed:=abc", "expecting type 'INTEGER'"),
                                      ("camera_hz:=7.0", "camera_hz: 7 Hz does not divide physics_hz 240")])
def test_a_bad_assignment_stops_the_simulator_with_the_reason(arg, why):
    import os
    import subprocess
    import sys
    from conftest import ROOT, fresh_domain
    p = subprocess.run([sys.executable, os.path.join(ROOT, "nodes", "sim_bridge", "sim_bridge.py"), "--ros-args", "--params-file",
                        os.path.join(ROOT, "config", "sim_bridge.yaml"), "-p", arg],
                       capture_output=True, text=True, timeout=60, env=dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain())))
    assert p.returncode == 2 and why in p.stderr + p.stdout, (p.returncode, p.stderr[-2000:])
    assert "Traceback" not in p.stderr, p.stderr[-2000:]


def test_a_watching_subscriber_asks_for_what_every_publisher_offers():
    """pincer_sim.qos.matching_qos: reliable only when every publisher is (a best-effort reader of a reliable
    RustDDS writer makes it keep its samples), transient local only when every publisher is."""
    from rclpy.qos import DurabilityPolicy as D, QoSProfile, ReliabilityPolicy as R
    from pincer_sim.qos import matching_qos

    def pub(r, d=D.VOLATILE):
        return QoSProfile(depth=10, reliability=r, durability=d)

    q = matching_qos([pub(R.RELIABLE), pub(R.RELIABLE)], depth=7)
    assert (q.reliability, q.durability, q.depth) == (R.RELIABLE, D.VOLATILE, 7)
    assert matching_qos([pub(R.RELIABLE), pub(R.BEST_EFFORT)]).reliability == R.BEST_EFFORT
    assert matching_qos([pub(R.RELIABLE, D.TRANSIENT_LOCAL)]).durability == D.TRANSIENT_LOCAL
    assert matching_qos([pub(R.RELIABLE, D.TRANSIENT_LOCAL), pub(R.RELIABLE)]).durability == D.VOLATILE
    none = matching_qos([])
    assert (none.reliability, none.durability) == (R.BEST_EFFORT, D.VOLATILE)
