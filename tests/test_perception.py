"""Perception against simulator ground truth: contour, ArUco pose, projection.

1. Offline accuracy over 100 seeded scenes (every built-in object, random pose and yaw, hover views, a marker
   on half of them) plus the bad-input scenes, through `pincer_perception_eval` (no DDS: the algorithms).
2. The perception nodes in the running graph on the live camera stream, outputs read over DDS.
3. aruco_pose with missing and uncalibrated camera_info: a clear error on /diagnostics.
"""
import json
import math
import os
import struct
import subprocess
import sys

import numpy as np
import pytest

from conftest import BIN, ROOT, ik_look_down, start_graph

PERCEPTION = ["sim_bridge", "state_publisher", "camera_ingest", "contour", "aruco_pose", "projection"]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    d = tmp_path_factory.mktemp("perception")
    env = dict(os.environ, PYTHONPATH=os.path.join(ROOT, "nodes", "sim_bridge"))
    subprocess.run([sys.executable, "-m", "pincer_sim.perception_dataset", "--out", str(d), "--scenes", "100", "--seed", "1",
                    "--special", "--ik", os.path.join(BIN, "pincer_ik")], check=True, env=env, timeout=600, cwd=ROOT,
                   stdout=subprocess.DEVNULL)
    subprocess.run([os.path.join(BIN, "pincer_perception_eval"), "--dataset", str(d)], check=True, timeout=300, cwd=ROOT,
                   stdout=subprocess.DEVNULL)
    with open(d / "report.json") as f:
        return json.load(f)


def test_dataset_spans_every_object_with_enough_scenes(report):
    rows = [r for r in report["rows"] if r["kind"] == "regular" and r["status"] == "ok"]
    per = {}
    for r in rows:
        per[r["object"]] = per.get(r["object"], 0) + 1
    assert set(per) == {"box", "cylinder", "screwdriver", "stapler"} and min(per.values()) >= 20, per
    assert len(rows) >= 90, len(rows)
    # statuses of regular scenes match what the truth predicts (objects fully on the board, in view or not)
    assert not [f for f in report["status_failures"] if f.startswith("scene")], report["status_failures"]
    # the camera pose from the Rust FK of the recorded joints is the simulator's own
    assert max(r["fk_vs_sim_mm"] for r in report["rows"]) < 1.0


def test_centroid_within_3px(report):
    s = report["summary"]["centroid_error_px"]
    assert s["n"] >= 90 and s["median"] <= 3.0 and s["p95"] <= 3.0, s
    for obj, o in report["centroid_by_object"].items():
        assert o["p95"] <= 3.0, (obj, o)


def test_marker_distance_and_normal(report):
    d, n = report["summary"]["marker_distance_error_mm"], report["summary"]["marker_normal_error_deg"]
    assert d["n"] >= 40 and d["median"] <= 2.0 and d["p95"] <= 4.0, d
    assert n["median"] <= 1.0, n
    rows = [r for r in report["rows"] if "marker_distance_error_mm" in r]
    assert all(r["marker_id_ok"] for r in rows)
    assert not [r for r in report["rows"] if r.get("marker_missed")], "a marker in view was not detected"


def test_grasp_position_and_yaw(report):
    g = report["summary"]["grasp_3d_error_mm_marker"]
    assert g["n"] >= 40 and g["median"] <= 5.0, g
    y = report["summary"]["yaw_error_deg"]
    assert y["n"] >= 60 and y["p95"] <= 3.0, y


def test_height_from_parallax_and_the_grasp_without_a_marker(report):
    """Issue 25 on the dataset's sideways views: the height of the outline's top edges against the simulator's
    ray-cast top (median <= 5 mm, p95 <= 15 mm), measured in most scenes, and the grasp x-y error without a
    marker on the plane of that height (median <= 2 mm, p95 <= 4 mm), no worse than on the board plane."""
    s = report["summary"]
    h = s["height_error_mm"]
    assert h["n"] >= 70 and h["median"] <= 5.0 and h["p95"] <= 15.0, h
    par, board = s["grasp_xy_error_mm_no_marker_parallax"], s["grasp_xy_error_mm_no_marker_board"]
    assert par["n"] >= 40 and par["median"] <= 2.0 and par["p95"] <= 4.0, par
    assert par["p95"] < board["p95"], (par, board)


@pytest.mark.parametrize("kind,expected", [("no_object", "no_object"), ("no_board", "no_board"), ("several_blobs", "several_blobs"),
                                           ("board_edge", "touches_edge"), ("light_0.5", "ok"), ("light_1.6", "ok")])
def test_bad_input_scenes_give_their_documented_result(report, kind, expected):
    rows = [r for r in report["rows"] if r["kind"] == kind]
    assert len(rows) == 1, kind
    r = rows[0]
    assert r["status"] == expected, r
    if expected == "several_blobs":
        assert r["blob_count"] == 2 and r["centroid_error_px"] < 3.0  # the largest blob (the box) is reported
    if kind.startswith("light"):
        assert r["centroid_error_px"] < 3.0, r  # found where it is after the light change


def jpeg_size(data: bytes):
    """(width, height) from a JPEG's SOF marker."""
    assert data[:2] == b"\xff\xd8", "not a JPEG"
    i = 2
    while i < len(data):
        assert data[i] == 0xFF
        marker, length = data[i + 1], struct.unpack(">H", data[i + 2:i + 4])[0]
        if marker in (0xC0, 0xC1, 0xC2):
            h, w = struct.unpack(">HH", data[i + 5:i + 9])
            return w, h
        i += 2 + length
    raise AssertionError("no SOF marker")


def test_perception_nodes_on_the_live_stream(probe):
    """Reset the scene over DDS, send the arm to hover 20 cm above the marker, and check what the nodes publish
    against the ground truth: grasp position and yaw, marker pose and its /tf frame, the debug image."""
    from rclpy.qos import qos_profile_sensor_data
    from pincer_msgs.msg import GraspTarget, MarkerDetections, ObjectObservation
    from pincer_msgs.srv import ResetScene
    from sensor_msgs.msg import CompressedImage, JointState
    from tf2_msgs.msg import TFMessage
    from trajectory_msgs.msg import JointTrajectory
    from pincer_moves import reached, trajectory
    from pincer_sim.perception_dataset import truth_from_com_pose

    g = start_graph(PERCEPTION)
    try:
        targets, obs, dets, dbg, tfs, js = [], [], [], [], {}, []
        probe.node.create_subscription(GraspTarget, "/pincer/grasp/target", targets.append, 10)
        probe.node.create_subscription(ObjectObservation, "/pincer/object/observation", obs.append, 10)
        probe.node.create_subscription(MarkerDetections, "/pincer/marker/detections", dets.append, 10)
        probe.node.create_subscription(CompressedImage, "/pincer/debug/image/compressed", dbg.append, qos_profile_sensor_data)
        probe.node.create_subscription(TFMessage, "/tf", lambda m: tfs.update({t.child_frame_id: t for t in m.transforms}), 50)
        probe.node.create_subscription(JointState, "/robot/joint_states", js.append, 10)
        pub = probe.node.create_publisher(JointTrajectory, "/robot/limb/right/joint_command", 10)
        reset = probe.node.create_client(ResetScene, "/sim/reset")
        # every stream flowing before the first scene (two CI runs got targets but no detections, or no
        # observations: the discovery race in bench/discovery_race.py, avoided since the probe joins late)
        assert probe.spin(40, lambda: reset.service_is_ready() and targets and dets and obs), \
            (len(targets), len(dets), len(obs), {n: "".join(g.lines[n][-8:]) for n in PERCEPTION})
        errors = []
        for seed, obj, marker_id in [(11, "box", 3), (12, "stapler", 7), (13, "cylinder", 1)]:
            req = ResetScene.Request(seed=seed, object_type=obj, with_marker=True, marker_id=marker_id)
            fut = reset.call_async(req)
            assert probe.spin(20, lambda: fut.done()) and fut.result().success, fut.result()
            p = fut.result().pose
            com = np.array([p.position.x, p.position.y, p.position.z - 0.93])  # world -> base
            truth = truth_from_com_pose(obj, com, [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w], True)
            top, r = truth["top_centre"], truth["rotation"]
            yaw = math.atan2(r[1, 0], r[0, 0])
            names, joints = ik_look_down((top[0], top[1], top[2] + 0.20), yaw)
            pub.publish(trajectory(names, joints, 2.0))
            assert probe.spin(15, lambda: reached(js, names, joints)), f"{obj}: arm did not reach the hover pose"
            probe.spin(1.0)  # settle
            targets.clear(); dets.clear(); obs.clear()
            assert probe.spin(10, lambda: len(targets) >= 5 and len(dets) >= 5 and obs), (obj, len(targets), len(dets), len(obs))
            t = targets[-1]
            got = np.array([t.pose.position.x, t.pose.position.y, t.pose.position.z])
            err = float(np.linalg.norm(got - top)) * 1e3
            yaw_err = abs(math.degrees(math.remainder(t.yaw - yaw, math.pi)))
            ok_status = obs[-1].status == ObjectObservation.STATUS_OK
            marker = [m for m in dets[-1].markers if m.id == marker_id]
            dist_err = abs(math.dist((0, 0, 0), (marker[0].pose.position.x, marker[0].pose.position.y, marker[0].pose.position.z)) - 0.20) * 1e3 if marker else None
            if not (ok_status and t.depth_source == "marker" and err < 5.0 and yaw_err < 3.0 and marker and dist_err < 4.0):
                errors.append(dict(obj=obj, status=obs[-1].status_text, source=t.depth_source, err_mm=err, yaw_err_deg=yaw_err, marker=bool(marker), dist_err_mm=dist_err))
            assert f"aruco_{marker_id}" in tfs and tfs[f"aruco_{marker_id}"].header.frame_id == "right_hand_camera_optical"
        assert not errors, errors
        assert dbg and dbg[-1].format == "jpeg" and jpeg_size(bytes(dbg[-1].data)) == (640, 400)
        # a run-time parameter: the debug image's encoding changes from the next frame
        r = subprocess.run([os.path.join(ROOT, "launch_scripts", "ros2"), "param", "set", "/projection", "debug_format", "png"],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        dbg.clear()
        assert probe.spin(10, lambda: dbg and dbg[-1].format == "png"), [m.format for m in dbg[-3:]]
        assert bytes(dbg[-1].data[:8]) == b"\x89PNG\r\n\x1a\n"
        # aruco_pose told the marker is twice as large: the same image puts it twice as far (0.40 m, not 0.20)
        r = subprocess.run([os.path.join(ROOT, "launch_scripts", "ros2"), "param", "set", "/aruco_pose", "marker_side", "0.06"],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        dets.clear()
        assert probe.spin(10, lambda: dets and dets[-1].markers and dets[-1].markers[0].side == 0.06), len(dets)
        p = dets[-1].markers[0].pose.position
        assert abs(math.dist((0, 0, 0), (p.x, p.y, p.z)) - 0.40) < 0.008, p
        assert not g.dead(), g.dead()
    finally:
        g.stop()


def test_aruco_pose_reports_missing_and_uncalibrated_camera_info(probe):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import CameraInfo, Image

    g = start_graph(["aruco_pose"], overrides=[("aruco_pose", "use_sim_time:=false")])
    try:
        diags = []
        probe.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diags.extend(m.status), 50)
        pimg = probe.node.create_publisher(Image, "/pincer/camera/image", qos_profile_sensor_data)
        pinfo = probe.node.create_publisher(CameraInfo, "/pincer/camera/camera_info", qos_profile_sensor_data)
        assert probe.spin(15, lambda: pimg.get_subscription_count() > 0 and pinfo.get_subscription_count() > 0)
        probe.spin(0.5)
        w, h = 64, 40
        img = Image(width=w, height=h, encoding="bgr8", step=w * 3, data=bytes(w * h * 3))
        img.header.frame_id = "right_hand_camera_optical"
        img.header.stamp.sec = 1
        pimg.publish(img)
        # diagnostic_msgs level is a 'byte' field: rclpy gives it as bytes
        errors = lambda text: [s for s in diags if s.level in (2, b"\x02") and text in s.message]
        assert probe.spin(5, lambda: errors("no camera_info")), [s.message for s in diags]
        ci = CameraInfo(width=w, height=h)  # K all zero: uncalibrated
        ci.header = img.header
        pinfo.publish(ci)
        probe.spin(0.3)
        img.header.stamp.sec = 2
        pimg.publish(img)
        assert probe.spin(5, lambda: errors("uncalibrated")), [s.message for s in diags]
        assert not g.dead(), "aruco_pose must keep running"
    finally:
        g.stop()
