"""Scenes of several objects (issue 23): the simulator places them seeded, on the board and clear of each other,
with ground truth for each; contour reports every object over DDS, centroids against the simulator's
segmentation of the same view, with ids that stay over a still scene and objects that touch reported as such."""
import os

import numpy as np
import pytest

from conftest import ROOT, start_graph
from trial_runner import clutter_scene

PERCEIVE = ["sim_bridge", "camera_ingest", "contour"]


def test_clutter_scenes_draw_from_every_group_and_are_seeded():
    from trial_runner import CLUTTER_GROUPS, GROUPS
    scenes = [clutter_scene(s, 4) for s in range(40)]
    assert scenes == [clutter_scene(s, 4) for s in range(40)]
    assert all(len(set(sc)) == 4 for sc in scenes)
    drawn = {g for sc in scenes for o in sc for g in CLUTTER_GROUPS if o in GROUPS.get(g, [])}
    assert drawn == {g for g in CLUTTER_GROUPS if GROUPS.get(g)}, drawn
    # `trial --clear N|A-B`: the scene sizes, seeded, every size of the range drawn
    from trial_runner import clear_size, clear_sizes
    assert clear_sizes("4") == (4, 4) and clear_sizes("3-5") == (3, 5)
    assert all(clear_sizes(t) is None for t in ("1", "7", "5-3", "x", "3-", "2-9"))
    sizes = [clear_size(s, (3, 5)) for s in range(50)]
    assert sizes == [clear_size(s, (3, 5)) for s in range(50)] and set(sizes) == {3, 4, 5}


SLAB = """<?xml version="1.0"?>
<robot name="slab"><link name="slab">
  <inertial><mass value="0.5"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
  <visual><origin xyz="0 0 0.005"/><geometry><box size="0.30 0.22 0.01"/></geometry></visual>
  <collision><origin xyz="0 0 0.005"/><geometry><box size="0.30 0.22 0.01"/></geometry></collision>
</link></robot>
"""


def test_reset_many_places_every_object_on_the_board_clear_of_the_others(tmp_path):
    import pybullet as pb
    from pincer_sim.scene import Scene, SceneError
    slab = tmp_path / "slab.urdf"        # two 300 x 220 mm slabs cannot lie apart on the 500 x 400 mm board
    slab.write_text(SLAB)
    s = Scene()
    try:
        gx, gy = s.cfg.board_center
        sx, sy = s.cfg.board_size
        for seed in range(6):
            objs = clutter_scene(seed, 3 + seed % 3)
            paths = [os.path.join(ROOT, o) if o.endswith(".urdf") and not os.path.isabs(o) else o for o in objs]
            # as placed: at least 10 mm between any two objects' shapes (footprints 20 mm apart)
            s.reset_many(seed, paths, settle_s=0.0)
            for i, (a, na) in enumerate(s.bodies):
                for b, nb in s.bodies[i + 1:]:
                    assert not pb.getClosestPoints(a, b, 0.010, physicsClientId=s.client), (seed, na, nb)
            got = s.reset_many(seed, paths)
            assert [n for n, _, _ in got] == [os.path.splitext(os.path.basename(o))[0] for o in objs]
            # settled (a mesh may tip or slide toward a neighbour): every object on the board
            for body, name in s.bodies:
                lo, hi = s._body_aabb(body)
                assert s.on_board(body), (seed, name)
                # the footprint on the board (pybullet's AABB carries a few mm of collision margin)
                assert lo[0] >= gx - sx / 2 - 0.005 and hi[0] <= gx + sx / 2 + 0.005, (seed, name, lo, hi)
                assert lo[1] >= gy - sy / 2 - 0.005 and hi[1] <= gy + sy / 2 + 0.005, (seed, name, lo, hi)
            # the same seed gives the same scene
            again = s.reset_many(seed, paths)
            assert all(np.allclose(p1, p2) for (_, p1, _), (_, p2, _) in zip(got, again))
        for bad, why in [(["box"] * 7, "1 to 6"), (["box", "no_such_thing"], "unknown object"),
                         ([str(slab), str(slab)], "without overlap")]:
            with pytest.raises(SceneError, match=why):
                s.reset_many(1, bad)
        # a pose given by hand that is not finite, or nowhere near the robot, is refused before the scene changes
        for pose, why in [((float("nan"), -0.3, 0.0), "want finite"), ((0.6, float("inf"), 0.0), "want finite"),
                          ((1e6, -0.3, 0.0), "from the robot's base")]:
            with pytest.raises(SceneError, match=why):
                s.reset_many(1, ["box"], poses=[pose])
            with pytest.raises(SceneError, match=why):
                s.reset(seed=1, obj="box", pose=pose)
        fixed = pb.getNumBodies(physicsClientId=s.client)   # a refused scene leaves no object behind
        assert s.bodies == [] and s.object_id is None
        s.reset_many(2, ["box", "cylinder"])
        s.reset(seed=3, obj="stapler")              # a single-object reset takes every object of the last scene away
        assert [n for _, n in s.bodies] == ["stapler"] and pb.getNumBodies(physicsClientId=s.client) == fixed + 1
    finally:
        s.close()


def _reset(probe, cli, **kw):
    from pincer_msgs.srv import ResetScene
    fut = cli.call_async(ResetScene.Request(**kw))
    assert probe.spin(30, lambda: fut.done()), "no /sim/reset reply"
    return fut.result()


def _frames(probe, got, n, timeout=30):
    """The next n DetectedObjects frames."""
    got.clear()
    assert probe.spin(timeout, lambda: len(got) >= n), len(got)
    return got[:n]


def test_contour_reports_every_object_with_stable_ids_over_dds(probe):
    """A seeded slice of `clutter_eval.py` (50 scenes in docs/clutter.md): every object found, centroids within
    3 px of the simulator's segmentation of the same view, ids stable over 20 still frames."""
    import argparse
    from clutter_eval import NODES, run
    g = start_graph(NODES)
    try:
        rep = run(argparse.Namespace(scenes=3, seed=31, min_objects=3, max_objects=5, max_error_px=3.0), probe, log=lambda m: None)
        assert rep["scenes_without_error"] == 3, [r["errors"] for r in rep["rows"]]
        assert rep["objects"] >= 9 and rep["ids_stable"] == 3
        # most objects lie wholly inside the board's image, so the centroid check covers them
        assert rep["objects_inside"] >= 0.75 * rep["objects"], rep["objects_inside"]
        assert rep["centroid_error_px"]["max"] <= 3.0
        assert not g.dead(), g.dead()
    finally:
        g.stop()


def test_objects_pushed_together_are_reported_touching_and_part_with_their_ids(probe):
    """Also the focus (/pincer/focus): the observation follows the object asked for, by id."""
    from geometry_msgs.msg import Pose2D
    from pincer_msgs.msg import DetectedObject, DetectedObjects, ObjectFocus, ObjectObservation
    from pincer_msgs.srv import ResetScene
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    g = start_graph(PERCEIVE)
    try:
        got, seen = [], {}
        probe.node.create_subscription(DetectedObjects, "/pincer/objects", got.append, 10)
        probe.node.create_subscription(ObjectObservation, "/pincer/object/observation",
                                       lambda m: seen.__setitem__((m.header.stamp.sec, m.header.stamp.nanosec), m), 10)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        push = probe.node.create_publisher(Pose2D, "/sim/displace_object", reliable)
        focus = probe.node.create_publisher(ObjectFocus, "/pincer/focus", reliable)
        reset = probe.node.create_client(ResetScene, "/sim/reset")
        assert probe.spin(40, lambda: reset.service_is_ready() and got and push.get_subscription_count() > 0
                          and focus.get_subscription_count() > 0)
        # two boxes 60 x 30 mm side by side along y with a 45 mm gap; the first is pushed toward the second in 5 mm steps
        gx, gy = 0.58, -0.30
        r = _reset(probe, reset, seed=5, objects=["box", "box"],
                   object_poses=[Pose2D(x=gx, y=gy - 0.0375, theta=0.0), Pose2D(x=gx, y=gy + 0.0375, theta=0.0)])
        assert r.success, r.message
        probe.spin(1.0)
        before = _frames(probe, got, 3)[-1]
        assert len(before.objects) == 2, [o.status_text for o in before.objects]
        ids = sorted(o.id for o in before.objects)

        def observed(f):
            key = (f.header.stamp.sec, f.header.stamp.nanosec)
            assert probe.spin(5, lambda: key in seen), "no observation of the same frame"
            return seen[key]

        # each object in turn: the observation (same frame) is that object's, and DetectedObjects names it
        for fid in ids + [ids[0]]:
            focus.publish(ObjectFocus(id=fid))
            probe.spin(0.5)
            f = _frames(probe, got, 2)[-1]
            o = next(x for x in f.objects if x.id == fid)
            ob = observed(f)
            assert f.observed_id == fid and abs(ob.centroid_u - o.centroid_u) < 1e-6 and abs(ob.centroid_v - o.centroid_v) < 1e-6, \
                (fid, f.observed_id, (ob.centroid_u, ob.centroid_v), (o.centroid_u, o.centroid_v))
        # an id that is not in view is refused: the largest is reported, as with ID_NONE
        for fid in (9999, ObjectFocus.ID_NONE):
            focus.publish(ObjectFocus(id=fid))
            probe.spin(0.5)
            f = _frames(probe, got, 2)[-1]
            assert f.observed_id == f.objects[0].id, (fid, f.observed_id)

        def step(dy, k):
            for _ in range(k):
                push.publish(Pose2D(x=0.0, y=dy, theta=0.0))
                probe.spin(0.4)   # a few frames between steps: the tracker follows the box

        step(0.005, 9)            # the 45 mm gap closed
        together = _frames(probe, got, 3)[-1]
        assert len(together.objects) == 1, [(o.id, o.status_text) for o in together.objects]
        o = together.objects[0]
        assert o.status == DetectedObject.STATUS_TOUCHING and sorted(o.touching_ids) == ids, (o.status_text, list(o.touching_ids), ids)
        step(-0.005, 9)
        apart = _frames(probe, got, 3)[-1]
        assert sorted(x.id for x in apart.objects) == ids and all(x.status == DetectedObject.STATUS_OK for x in apart.objects), \
            [(x.id, x.status_text) for x in apart.objects]
        assert not g.dead(), g.dead()
    finally:
        g.stop()
