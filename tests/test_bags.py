"""Issue 8: the rosbag2 (MCAP) recorder and player over real DDS, checked with the independent `rosbags`
library: every topic, type, count and decoded message matches what rclpy published; standard types decode
with rosbags' built-in Kilted type store, project types from the schema text the bag carries; a recorder
killed with SIGKILL leaves a bag that reads up to its last complete chunk and that `reindex` repairs; the
player replays a subset of topics faster than recorded, with /clock."""
import json
import os
import signal
import struct
import subprocess
import time
from pathlib import Path

import pytest

from conftest import BIN, RosProbe, fresh_domain

BAG = os.path.join(BIN, "pincer_bag")
pytestmark = pytest.mark.timeout(300)


def recorder(out, topics=(), params=()):
    cmd = [BAG, "record", "-o", str(out), *topics]
    for p in params:
        cmd += ["-p", p]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def wait_subscribed(probe, topics, timeout=20.0):
    ok = probe.spin(timeout, until=lambda: all(probe.node.count_subscribers(t) > 0 for t in topics))
    assert ok, {t: probe.node.count_subscribers(t) for t in topics}


def mcap_chunks(path):
    """(compression, uncompressed size) of every chunk record, read with a few lines of the MCAP spec."""
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n"
    pos, chunks = 8, []
    while pos + 9 <= len(data):
        op, ln = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        body = data[pos + 9:pos + 9 + ln]
        if op == 0x06:
            usize = struct.unpack_from("<Q", body, 16)[0]
            clen = struct.unpack_from("<I", body, 28)[0]
            chunks.append((body[32:32 + clen].decode(), usize))
        if op == 0x01:
            plen = struct.unpack_from("<I", body, 0)[0]
            assert body[4:4 + plen] == b"ros2", body[:20]
        pos += 9 + ln
    return chunks


def image(i, w=640, h=400):
    from sensor_msgs.msg import Image
    m = Image()
    m.header.frame_id = str(i)
    m.header.stamp.sec, m.header.stamp.nanosec = 100 + i, 12345
    m.height, m.width, m.encoding, m.step = h, w, "bgr8", w * 3
    # seeded, varied content: a gradient with the frame number in it (compresses like a real frame)
    row = bytes(((x * 3 + i) % 251) for x in range(w * 3))
    m.data = row * h
    return m


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A bag recorded from rclpy publishers of a standard string, an image, a project type and a latched pose."""
    from geometry_msgs.msg import PoseStamped
    from pincer_msgs.msg import GripperState
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    d = fresh_domain()
    os.environ["ROS_DOMAIN_ID"] = str(d)
    probe = RosProbe(d)
    out = tmp_path_factory.mktemp("bags") / "rec"
    rel = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    be = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pubs = {"/t/str": probe.node.create_publisher(String, "/t/str", rel),
            "/t/img": probe.node.create_publisher(type(image(0)), "/t/img", be),
            "/t/grip": probe.node.create_publisher(GripperState, "/t/grip", rel),
            "/t/latched": probe.node.create_publisher(PoseStamped, "/t/latched", latched)}
    pose = PoseStamped()
    pose.header.frame_id = "base"
    pose.pose.position.x, pose.pose.orientation.w = 0.61, 1.0
    pubs["/t/latched"].publish(pose)   # before the recorder exists: transient local must still deliver it
    rec = recorder(out, ["/t/str", "/t/img", "/t/grip", "/t/latched"])
    sent = {k: [] for k in pubs}
    sent["/t/latched"].append(pose)
    try:
        wait_subscribed(probe, list(pubs))
        probe.spin(1.0)
        for i in range(20):
            s = String(data=f"hello {i} \u00e9")
            g = GripperState()
            g.position, g.force, g.max_force, g.gripping = 0.001 * i, 2.5 * i, 40.0, i % 2 == 0
            pubs["/t/str"].publish(s), sent["/t/str"].append(s)
            pubs["/t/grip"].publish(g), sent["/t/grip"].append(g)
            im = image(i)
            pubs["/t/img"].publish(im), sent["/t/img"].append(im)
            probe.spin(0.1)
        probe.spin(1.0)
    finally:
        rec.send_signal(signal.SIGINT)
        log = rec.communicate(timeout=30)[0]
    assert rec.returncode == 0, log
    yield out, sent, probe, log
    probe.close()


def test_bag_reads_back_in_rosbags_message_for_message(recorded):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    out, sent, _, log = recorded
    meta = (out / "metadata.yaml").read_text()
    assert "version: 9" in meta and "storage_identifier: mcap" in meta
    chunks = mcap_chunks(next(out.glob("*.mcap")))
    assert chunks and all(c == "zstd" for c, _ in chunks), chunks
    builtin = get_typestore(Stores.ROS2_KILTED)
    with Reader(out) as r:
        conns = {c.topic: c for c in r.connections}
        assert set(conns) == set(sent), conns.keys()
        types = {"/t/str": "std_msgs/msg/String", "/t/img": "sensor_msgs/msg/Image", "/t/grip": "pincer_msgs/msg/GripperState",
                 "/t/latched": "geometry_msgs/msg/PoseStamped"}
        for t, c in conns.items():
            assert c.msgtype == types[t]
            assert c.msgcount == len(sent[t]), (t, c.msgcount, len(sent[t]), log)
            assert c.msgdef.data, f"{t} carries no schema"
        # the project type from the bag's own schema text, not from any installed package
        project = get_typestore(Stores.EMPTY)
        project.register(get_types_from_msg(conns["/t/grip"].msgdef.data, "pincer_msgs/msg/GripperState"))
        got = {t: [] for t in conns}
        for c, _, raw in r.messages():
            store = project if c.msgtype.startswith("pincer_msgs/") else builtin
            got[c.topic].append(store.deserialize_cdr(raw, c.msgtype))
    assert [m.data for m in got["/t/str"]] == [m.data for m in sent["/t/str"]]
    assert [(m.position, m.force, m.max_force, m.gripping) for m in got["/t/grip"]] == \
           [(m.position, m.force, m.max_force, m.gripping) for m in sent["/t/grip"]]
    for a, b in zip(got["/t/img"], sent["/t/img"]):
        assert (a.header.frame_id, a.header.stamp.sec, a.width, a.height, a.encoding) == (b.header.frame_id, b.header.stamp.sec, b.width, b.height, b.encoding)
        assert bytes(a.data) == bytes(b.data)
    (p,) = got["/t/latched"]
    assert (p.header.frame_id, p.pose.position.x) == ("base", 0.61)


def test_player_replays_a_subset_faster_with_clock(recorded):
    from pincer_msgs.msg import GripperState
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String
    out, sent, probe, _ = recorded
    rel = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    got = {"/t/str": [], "/t/grip": [], "/t/img": [], "/clock": []}
    subs = [probe.node.create_subscription(String, "/t/str", lambda m: got["/t/str"].append((time.monotonic(), m)), rel),
            probe.node.create_subscription(GripperState, "/t/grip", lambda m: got["/t/grip"].append((time.monotonic(), m)), rel),
            probe.node.create_subscription(type(image(0)), "/t/img", lambda m: got["/t/img"].append(m), QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)),
            probe.node.create_subscription(Clock, "/clock", lambda m: got["/clock"].append((time.monotonic(), m.clock.sec * 10**9 + m.clock.nanosec)), QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))]
    p = subprocess.Popen([BAG, "play", str(out), "--topics", "/t/str", "/t/grip", "--rate", "2", "--clock-hz", "50", "--wait-for-subscribers", "10"],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        probe.spin(30.0, until=lambda: p.poll() is not None)
        probe.spin(1.0)
    finally:
        if p.poll() is None:
            p.kill()
        log = p.communicate(timeout=10)[0]
        for s in subs:
            probe.node.destroy_subscription(s)
    assert p.returncode == 0, log
    assert [m.data for _, m in got["/t/str"]] == [m.data for m in sent["/t/str"]], log
    assert [m.force for _, m in got["/t/grip"]] == [m.force for m in sent["/t/grip"]]
    assert got["/t/img"] == [], "a topic left out of --topics was replayed"
    # the replay rate is the slope of bag time (/clock) against arrival time, fitted over every clock
    # message: one late delivery moves a fitted slope little, where it moves a first-to-last span a lot
    arrivals = [(w, c) for w, c in got["/clock"]]
    n = len(arrivals)
    assert n > 10, arrivals[:5]
    mw = sum(w for w, _ in arrivals) / n
    mc = sum(c for _, c in arrivals) / n
    slope = sum((w - mw) * (c - mc) for w, c in arrivals) / sum((w - mw) ** 2 for w, _ in arrivals) / 1e9
    assert 1.5 < slope < 2.7, f"replayed at {slope:.2f}x, asked for 2x"
    span = got["/t/str"][-1][0] - got["/t/str"][0][0]   # recorded about 0.1 s apart: about 1 s at 2x
    assert 0.5 < span < 2.0, span
    info = json.loads(subprocess.run([BAG, "info", "--json", str(out)], capture_output=True, text=True, timeout=30, check=True).stdout)
    clocks = [c for _, c in arrivals]
    assert len(clocks) > 10 and clocks == sorted(clocks), clocks[:5]
    assert info["start_ns"] <= clocks[0] and clocks[-1] <= info["start_ns"] + info["duration_s"] * 1e9 + 1e8


def test_sigkill_leaves_a_bag_readable_to_its_last_chunk_and_reindex_repairs_it(tmp_path, domain, probe):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    out = tmp_path / "killed"
    pub = probe.node.create_publisher(type(image(0)), "/t/cam", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    rec = recorder(out, ["/t/cam"], params=["chunk_size_mb:=4.0", "chunk_max_age_s:=1.0"])
    wait_subscribed(probe, ["/t/cam"])
    probe.spin(0.5)
    n = 0
    t0 = time.monotonic()
    while time.monotonic() - t0 < 4.0:           # 30 Hz for 4 s, then the recorder is killed mid-stream
        pub.publish(image(n))
        n += 1
        probe.spin(max(0.0, t0 + n / 30.0 - time.monotonic()))
    rec.send_signal(signal.SIGKILL)
    rec.communicate(timeout=10)
    for _ in range(10):                         # the stream goes on after the kill
        pub.publish(image(n))
        n += 1
        probe.spin(1 / 30)
    info = json.loads(subprocess.run([BAG, "info", "--json", str(out)], capture_output=True, text=True, timeout=60, check=True).stdout)
    assert not info["complete"], info      # no summary or footer: the recorder never got to write them
    kept = info["messages"]
    # one chunk is at most 4 MB of 0.77 MB frames (6) plus the frames it was filling when killed; a chunk
    # also closes after 1 s, so nothing older than about 1 s before the kill can be lost
    lost_at_kill = (n - 10) - kept
    assert kept > 0 and lost_at_kill <= 31, (kept, n, info)
    with pytest.raises(Exception):
        with Reader(out):
            pass
    r = subprocess.run([BAG, "reindex", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    store = get_typestore(Stores.ROS2_KILTED)
    with Reader(out) as rd:
        ids = [int(store.deserialize_cdr(raw, c.msgtype).header.frame_id) for c, _, raw in rd.messages()]
        assert rd.message_count == kept == len(ids)
    # what survives is the stream from its start, without holes: only the tail was lost
    assert ids == list(range(ids[0], ids[0] + len(ids))) and ids[0] <= 3, ids[:5]


def test_bad_input_is_a_clear_error_not_a_panic(tmp_path):
    r = subprocess.run([BAG, "info", str(tmp_path / "nope")], capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and "no such bag" in r.stderr and "panicked" not in r.stderr
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "x_0.mcap").write_bytes(b"not an mcap")
    r = subprocess.run([BAG, "info", str(tmp_path / "junk")], capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and "panicked" not in r.stderr, r.stderr
    r = subprocess.run([BAG, "play", str(tmp_path / "junk"), "--rate", "0"], capture_output=True, text=True, timeout=30)
    assert r.returncode != 0 and "rate" in r.stderr and "panicked" not in r.stderr, r.stderr
    r = subprocess.run([BAG, "record", "-o", str(tmp_path / "junk")], capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and "already exists" in r.stderr, r.stderr


def test_damaged_and_foreign_bags_end_with_a_clear_answer(tmp_path, domain):
    """A real recorded bag cut, bit-flipped, and files that are not bags, through the CLI: info, play and
    reindex each end (no hang) with a status of 0 or 1 and never a panic; a cut inside the magic or a foreign
    file is a clear error. (The seeded property tests in nodes/recorder/tests/damage.rs cover every byte.)"""
    import random
    import shutil
    src = Path(__file__).parent / "bags" / "cylinder_s2"
    data = next(src.glob("*.mcap")).read_bytes()
    rng = random.Random(7)
    cases = {f"cut_{n}": data[:n] for n in (0, 4, 9, 100, len(data) // 3, len(data) // 2, len(data) - 10)}
    for k in range(6):
        b = bytearray(data)
        for _ in range(rng.randint(1, 5)):
            b[rng.randrange(len(b))] ^= rng.randint(1, 255)
        cases[f"flip_{k}"] = bytes(b)
    cases["png"] = b"\x89PNG\r\n\x1a\n" + bytes(rng.randrange(256) for _ in range(500))
    for name, b in cases.items():
        d = tmp_path / name
        shutil.copytree(src, d)
        next(d.glob("*.mcap")).write_bytes(b)
        for cmd in (["info", str(d)], ["play", str(d), "--rate", "20"], ["reindex", str(d)], ["info", str(d)]):
            r = subprocess.run([BAG, *cmd], capture_output=True, text=True, timeout=60)
            assert r.returncode in (0, 1) and "panicked" not in r.stderr, (name, cmd, r.returncode, r.stderr[-600:])
            if name in ("cut_0", "cut_4", "png"):
                assert r.returncode == 1 and ("MCAP" in r.stderr or "mcap" in r.stderr), (name, cmd, r.stderr[-300:])
    # a bag cut mid-way keeps a readable prefix after reindex
    r = subprocess.run([BAG, "info", str(tmp_path / f"cut_{len(data) // 2}")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "Messages:" in r.stdout, r.stdout + r.stderr
