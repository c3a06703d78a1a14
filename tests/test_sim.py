"""The simulator against itself and the Rust kinematics: camera model vs render, FK vs pybullet, generated files."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pybullet as pb
import pytest

from conftest import BIN, ROOT
from pincer_scene import SCENE
from pincer_sim.scene import Scene, SceneConfig, ARM_JOINTS, object_urdf
from pincer_sim.trajectory import TrajectoryFollower
from pincer_moves import drive_arm, scripted_lift



@pytest.mark.parametrize("renderer", ["egl", "tiny"])
def test_projection_matches_render_within_1px(renderer):
    """A 7x5 grid of small white dots on the board: each rendered centroid within 1 px of the camera_info projection."""
    s = Scene(SceneConfig(renderer=renderer))
    try:
        vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=0.002, rgbaColor=[1, 1, 1, 1], physicsClientId=s.client)
        cam, (p, r) = s.camera, s.camera_pose()
        rng = np.random.default_rng(3)
        pts = []
        for u in np.linspace(0.06 * cam.width, 0.94 * cam.width, 7):
            for v in np.linspace(0.08 * cam.height, 0.92 * cam.height, 5):
                u2, v2 = u + rng.uniform(-3, 3), v + rng.uniform(-3, 3)
                ray = r @ np.array([(u2 - cam.cx) / cam.fx, (v2 - cam.cy) / cam.fy, 1.0])
                w = p + (s.board_top_z + 0.002 - p[2]) / ray[2] * ray
                pb.createMultiBody(0, -1, vis, basePosition=w.tolist(), physicsClientId=s.client)
                pts.append(w)
        # white dots on the blue board (min channel ~17 there): intensity-weighted centroids
        weight = np.clip(s.render().min(axis=2).astype(float) - 30.0, 0.0, None)
        errs = []
        for w in pts:
            u, v = s.project(w)
            u0, v0 = int(round(u)), int(round(v))
            win = weight[v0 - 8:v0 + 9, u0 - 8:u0 + 9]
            assert np.count_nonzero(win) > 3, f"dot at ({u:.1f}, {v:.1f}) not rendered"
            ys, xs = np.mgrid[0:win.shape[0], 0:win.shape[1]]
            cu, cv = (xs * win).sum() / win.sum(), (ys * win).sum() / win.sum()
            errs.append(math.hypot(cu + u0 - 8 - u, cv + v0 - 8 - v))
        assert max(errs) < 1.0, f"max {max(errs):.2f} px, median {np.median(errs):.2f} px"
    finally:
        s.close()


def test_rust_fk_matches_pybullet_at_20_configurations():
    s = Scene(SceneConfig())
    try:
        rng = np.random.default_rng(7)
        lows = [pb.getJointInfo(s.robot, j, physicsClientId=s.client)[8] for j in s.arm]
        highs = [pb.getJointInfo(s.robot, j, physicsClientId=s.client)[9] for j in s.arm]
        configs, truth = [], []
        links = ["right_hand_camera", "right_gripper"]
        for _ in range(20):
            q = [float(rng.uniform(lo, hi)) for lo, hi in zip(lows, highs)]
            s.reset_arm(q)
            configs.append(dict(zip(ARM_JOINTS, q)))
            truth.append({l: s.link_pose(l) for l in links})
        base = np.array(s.cfg.base_xyz)
        out = subprocess.run([os.path.join(BIN, "pincer_fk"), "--urdf", os.path.join(ROOT, "urdf", "baxter_right_arm.urdf"),
                              "--links", ",".join(links)], input="\n".join(json.dumps(c) for c in configs),
                             capture_output=True, text=True, timeout=30, check=True).stdout.splitlines()
        assert len(out) == 20
        for line, t in zip(out, truth):
            got = json.loads(line)
            for l in links:
                pos, quat = t[l]
                g = np.array(got[l])
                assert np.linalg.norm(g[:3] + base - pos) < 1e-3, f"{l}: {g[:3] + base} vs {pos}"
                dot = abs(float(np.dot(g[3:], quat)))
                angle = math.degrees(2 * math.acos(min(1.0, dot)))
                assert angle < 0.1, f"{l}: {angle:.3f} deg"
    finally:
        s.close()


def test_pincer_fk_rejects_bad_input():
    r = subprocess.run([os.path.join(BIN, "pincer_fk"), "--links", "nope"], input="{}", capture_output=True, text=True, timeout=10, cwd=ROOT)
    assert r.returncode == 2 and "unknown link" in r.stderr
    r = subprocess.run([os.path.join(BIN, "pincer_fk")], input="{not json", capture_output=True, text=True, timeout=10, cwd=ROOT)
    assert r.returncode == 2 and "line 1" in r.stderr


@pytest.mark.parametrize("script", ["generate_baxter.py", "generate_objects.py"])
def test_generated_urdfs_are_current(script):
    r = subprocess.run([sys.executable, os.path.join(ROOT, "urdf", script), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_every_builtin_object_loads_and_rests_on_the_board():
    s = Scene(SceneConfig())
    try:
        for i, name in enumerate(["box", "cylinder", "screwdriver", "stapler"]):
            pos, _ = s.reset(seed=i, obj=name)
            gx, gy = s.cfg.board_center
            assert abs(pos[0] - gx) < s.cfg.board_size[0] / 2 and abs(pos[1] - gy) < s.cfg.board_size[1] / 2
            lo, _ = s._body_aabb(s.object_id)
            assert abs(lo[2] - s.board_top_z) < 3e-3, f"{name} bottom at {lo[2]:.4f}"
        with pytest.raises(ValueError):
            s.reset(obj="banana")
        with pytest.raises(ValueError):
            s.reset(obj="/nonexistent/thing.urdf")
    finally:
        s.close()


PEN_WITHOUT_CONTACT = """<?xml version="1.0"?>
<robot name="pen"><link name="pen">
  <inertial><origin xyz="0 0 0.005" rpy="0 1.5708 0"/><mass value="0.01"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1.6e-5" iyz="0" izz="1.6e-5"/></inertial>
  <visual><origin xyz="0 0 0.005" rpy="0 1.5708 0"/><geometry><cylinder radius="0.005" length="0.14"/></geometry></visual>
  <collision><origin xyz="0 0 0.005" rpy="0 1.5708 0"/><geometry><cylinder radius="0.005" length="0.14"/></geometry></collision>
</link></robot>
"""


@pytest.mark.parametrize("who", ["default", "board_only", "none"])
def test_lying_cylinder_rests(tmp_path, who):
    """A pen lying on its side, from a URDF that sets no contact values (a user's), stays within 2 mm over 10 s of
    sim time at 5 seeded poses; with pybullet's zero rolling friction on both sides it rolls away (the check can fail)."""
    urdf = tmp_path / "pen.urdf"
    urdf.write_text(PEN_WITHOUT_CONTACT)
    cfg = SceneConfig(renderer="tiny") if who != "none" else SceneConfig(renderer="tiny", contact_rolling_friction=0.0, contact_spinning_friction=0.0)
    s = Scene(cfg)
    try:
        drift = []
        for seed in range(5):
            s.reset(seed=seed, obj=str(urdf), settle_s=0.0)
            if who == "board_only":  # the object keeps pybullet's zero: the board's own value holds it
                pb.changeDynamics(s.object_id, -1, rollingFriction=0.0, spinningFriction=0.0, physicsClientId=s.client)
            p0 = np.array(s.object_pose()[0])
            for _ in range(int(10 * s.cfg.physics_hz)):
                s.step()
            drift.append(float(np.linalg.norm((np.array(s.object_pose()[0]) - p0)[:2])))
        if who == "none":
            assert max(drift) > 0.05, drift
        else:
            assert max(drift) < 0.002, drift
    finally:
        s.close()


def test_urdf_contact_values_are_kept(tmp_path):
    from pincer_sim.scene import urdf_contact_keys
    s = Scene(SceneConfig(renderer="tiny"))
    try:
        s.reset(seed=0, obj="cylinder")
        own = urdf_contact_keys(object_urdf("cylinder"))
        assert own["cylinder"] >= {"rolling_friction", "spinning_friction", "lateral_friction"}
        info = pb.getDynamicsInfo(s.object_id, -1, physicsClientId=s.client)
        assert info[6] == pytest.approx(0.001) and info[7] == pytest.approx(0.001)  # rolling, spinning: the URDF's
        assert pb.getDynamicsInfo(s.board_id, -1, physicsClientId=s.client)[6] == pytest.approx(s.cfg.contact_rolling_friction)
    finally:
        s.close()


def test_same_seed_same_scene_and_image():
    imgs = []
    for _ in range(2):
        s = Scene(SceneConfig())
        s.reset(seed=11, obj="stapler")
        imgs.append((s.object_pose()[0], s.render()))
        s.close()
    assert np.array_equal(imgs[0][0], imgs[1][0]) and np.array_equal(imgs[0][1], imgs[1][1])


def test_sensor_noise_is_gaussian_with_the_configured_std():
    """The quantile-table noise: zero mean, unit variance, a Gaussian's kurtosis; two frames of one still view
    differ by the noise of both (std 2 x sqrt 2 for camera_noise_std 2, plus rounding)."""
    from pincer_sim.scene import _GAUSS_LUT
    q = _GAUSS_LUT.astype(np.float64)
    assert abs(q.mean()) < 1e-6 and abs(q.std() - 1.0) < 1e-6
    assert 2.7 < np.mean(q ** 4) < 3.0   # 3 for the normal; the 256-level table trims the far tails
    s = Scene(SceneConfig(renderer="tiny", camera_noise_std=2.0))
    try:
        s.reset(seed=3, obj="box")
        a, b = s.render().astype(np.float64), s.render().astype(np.float64)
    finally:
        s.close()
    d = (a - b)[(a > 10) & (a < 245)]   # away from the clipping
    assert abs(d.mean()) < 0.05 and abs(d.std() - math.sqrt(8 + 1 / 6)) < 0.15, (d.mean(), d.std())


def _fresh(s):
    """The render of the scene as it is now, never the reused one."""
    tol, s.cfg.render_reuse_tolerance = s.cfg.render_reuse_tolerance, -1.0
    try:
        return s.render()
    finally:
        s.cfg.render_reuse_tolerance = tol


def test_a_frame_is_rendered_again_only_when_something_moved():
    """Render reuse: an unchanged view gives the fresh render's bytes; a moved arm, a swapped object or a new
    texture is rendered; a view that only crept (a resting object settles by microns) differs from the fresh
    render of the same moment in a few edge pixels at most."""
    s = Scene(SceneConfig(camera_noise_std=0.0))
    try:
        s.reset(seed=1, obj="box")
        s.render()                  # the first two EGL frames of a client differ from the later ones: never kept
        s.render()
        a = s.render()
        b = s.render()
        assert (s.renders, s.renders_reused) == (3, 1)
        assert np.array_equal(a, b) and np.array_equal(b, _fresh(s))
        b[0, 0, 0] ^= 1                                   # a caller's copy: the cached render stays as it was
        assert np.array_equal(s.render(), a)
        # the camera moves with the wrist: a new render, the fresh one
        s.set_arm_target([q + (0.05 if n == "right_w2" else 0.0) for n, q in zip(ARM_JOINTS, s.arm_target)])
        for _ in range(48):
            s.step()
        reused = s.renders_reused
        c = s.render()
        assert s.renders_reused == reused and np.count_nonzero(np.any(c != a, axis=2)) > 1000
        assert np.array_equal(c, _fresh(s))
        # a still view for 4 s: mostly reused, each reused frame within a few edge pixels of the fresh render
        before, worst = s.renders_reused, 0
        for _ in range(40):
            for _ in range(24):
                s.step()
            r = s.render()
            worst = max(worst, int(np.count_nonzero(np.any(r != _fresh(s), axis=2))))
        assert s.renders_reused - before >= 20, s.renders_reused - before
        assert worst <= 0.001 * r.shape[0] * r.shape[1], worst
        # another object at the same pose (pybullet reuses the body id), then another marker on it: rendered anew
        s.reset(seed=1, obj="cylinder", pose=(0.58, -0.30, 0.0), with_marker=True, marker_id=0)
        e = s.render()
        assert np.array_equal(e, _fresh(s))
        k = s.renders_reused
        s.render()   # the new scene's render is the one kept for reuse
        assert s.renders_reused == k + 1
        n = s.renders
        s._attach_marker(os.path.join(ROOT, "urdf", "markers", "aruco_4x4_50_1.png"))   # only a texture changes
        f = s.render()
        assert s.renders == n + 1 and np.array_equal(f, _fresh(s)) and np.count_nonzero(np.any(f != e, axis=2)) > 20
    finally:
        s.close()


def test_render_reuse_keeps_the_published_frames_of_a_still_view():
    """With sensor noise: reused frames carry fresh noise, and the frames are byte for byte those of a
    scene that renders every frame (same seed, nothing moved)."""
    frames = []
    for tol in (1e-5, -1.0):
        s = Scene(SceneConfig(camera_noise_std=2.0, render_reuse_tolerance=tol))
        try:
            s.reset(seed=4, obj="stapler")
            frames.append([s.render() for _ in range(5)])
            assert s.renders_reused == (2 if tol >= 0 else 0)   # the first two EGL frames are never reused
        finally:
            s.close()
    assert not np.array_equal(frames[0][3], frames[0][4])          # fresh noise on each reused frame
    assert all(np.array_equal(x, y) for x, y in zip(*frames))


def test_gripper_closes_on_object_and_reports_force():
    s = Scene(SceneConfig())
    try:
        s.reset(seed=0, obj="box", pose=(0.58, -0.30, 0.0))
        g = s.gripper_state()
        assert abs(g["position"] - SCENE["open_gap_m"]) < 1e-3 and g["force"] == 0.0
        # put the fingers around the box's narrow side by moving the object between them
        tcp, q = s.link_pose("right_gripper")
        import pybullet as p
        pos, orn = p.getBasePositionAndOrientation(s.object_id, physicsClientId=s.client)
        hand_rot = np.array(p.getMatrixFromQuaternion(q)).reshape(3, 3)
        yaw = math.atan2(hand_rot[1, 0], hand_rot[0, 0])  # box x along the hand's x: jaws close across y (30 mm)
        p.resetBasePositionAndOrientation(s.object_id, [tcp[0], tcp[1], tcp[2] - 0.02], p.getQuaternionFromEuler([0, 0, yaw]), physicsClientId=s.client)
        p.changeDynamics(s.object_id, -1, mass=0.0, physicsClientId=s.client)  # hold it still while the jaws close
        s.set_gripper(0.0)
        for _ in range(480):
            s.step()
        g = s.gripper_state()
        assert 0.026 < g["position"] < 0.032, g
        assert g["force"] > 0.1 * g["max_force"] and g["gripping"], g
    finally:
        s.close()


def test_a_finger_pressed_down_on_an_object_reads_no_grip_force():
    """The grip force is what the fingers' drive feels along the closing axis. The open left finger driven down
    onto the middle of the box's top presses on it harder than the gripper's maximum, yet squeezes
    nothing: the force reads zero and the gripper is not gripping."""
    from pincer_moves import look_down
    from pincer_sim.scene import FINGER_INNER_GAP, FINGER_STROKE, FINGER_SIZE
    s = Scene(SceneConfig(renderer="tiny"))
    try:
        s.reset(seed=0, obj="box", pose=(0.40, -0.45, 0.0))
        x, y, board_z = 0.58, -0.30, s.board_top_z - s.cfg.base_xyz[2]
        pre, down = look_down([(x, y, board_z + 0.10), (x, y, board_z + 0.047)], yaw=0.0, tip="right_gripper")
        assert pre["ok"] and down["ok"], (pre, down)
        s.reset_arm(pre["joints"])
        for _ in range(120):
            s.step()
        # the box under the left finger's middle (the fingers open), its long side along the finger's depth
        tcp, q = s.link_pose("right_gripper")
        rot = np.array(pb.getMatrixFromQuaternion(q)).reshape(3, 3)
        at = np.array(tcp) + (FINGER_INNER_GAP + FINGER_STROKE + FINGER_SIZE[1] / 2) * rot[:, 1]
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        pb.resetBasePositionAndOrientation(s.object_id, [at[0], at[1], s.board_top_z], pb.getQuaternionFromEuler([0, 0, yaw]),
                                           physicsClientId=s.client)
        for _ in range(60):
            s.step()
        # the fingertips' target 3 mm into the 40 mm box (the TCP is 10 mm above them)
        drive_arm(s, np.array(pre["joints"]), np.array(down["joints"]))
        pressed = sum(cp[9] for f in s.fingers for cp in pb.getContactPoints(s.robot, s.object_id, linkIndexA=f, physicsClientId=s.client))
        g = s.gripper_state()
        assert pressed > g["max_force"], pressed
        assert g["force"] < 0.02 * g["max_force"] and not g["gripping"], (g, pressed)
    finally:
        s.close()


def test_open_jaws_take_the_cylinder_7_mm_off_its_axis():
    """The 35 mm cylinder, the gripper off its axis along the jaws' closing line (base x at hand yaw 90 deg):
    the 56 mm opening still lands both fingers beside it. With the 46 mm opening of before, 5 mm off put a
    finger on the rim and tipped it over."""
    s = Scene(SceneConfig(renderer="tiny"))
    try:
        for off in (0.0, 0.004, -0.007, 0.007):
            force, rise = scripted_lift(s, "cylinder", 0.46, -0.42, 0.0, math.pi / 2, 20.0, off=(off, 0.0))
            assert rise > 0.05 and force > 4.0, (off, force, rise)
    finally:
        s.close()


def test_the_wrist_wrench_carries_the_held_objects_weight():
    """grasp_exec's lift check: the force the wrist carries (sim_bridge's wrench, the right_hand joint) gains the
    held object's weight in the lift, within 2 % (every link's mass from pybullet), and with the jaws closed on
    nothing it is where it was to within 1 mN."""
    s = Scene(SceneConfig(renderer="tiny"))
    load = lambda t: np.linalg.norm(s.wrench()[0]) - t
    try:
        for obj in ("box", "cylinder", "stapler"):
            s.reset(seed=0, obj=obj, pose=(0.46, -0.42, 0.0))
            body = s.object_id
            mass = sum(pb.getDynamicsInfo(body, i, physicsClientId=s.client)[0] for i in range(-1, pb.getNumJoints(body, physicsClientId=s.client)))
            tare = []
            force, rise = scripted_lift(s, obj, 0.46, -0.42, 0.0, math.pi / 2 if obj == "cylinder" else 0.0, 20.0, tare=tare)
            assert rise > 0.05 and force > 4.0, (obj, force, rise)
            assert abs(load(tare[0]) - mass * 9.81) < 0.02 * mass * 9.81, (obj, load(tare[0]), mass)
        # the jaws closed on nothing: the object 30 cm away
        s.reset(seed=0, obj="box", pose=(0.30, -0.70, 0.0))
        tare = []
        scripted_lift(s, None, 0.46, -0.42, 0.0, 0.0, 20.0, tare=tare)
        assert abs(load(tare[0])) < 1e-3, load(tare[0])
    finally:
        s.close()


def grip_force_n():
    """grasp_exec's grip force, from its config."""
    import yaml
    with open(os.path.join(ROOT, "config", "grasp_exec.yaml")) as f:
        return yaml.safe_load(f)["grasp_exec"]["ros__parameters"]["grip_force_n"]


def test_jaws_hold_a_thin_washer_at_the_grasp_force():
    """The washer (3 mm thick, 13 linked segments) held at grasp_exec's grip_force_n in every one of nine
    hand and washer yaws."""
    grip = grip_force_n()
    s = Scene(SceneConfig(renderer="tiny"))
    try:
        lifts = [scripted_lift(s, "tool_washer_medium", 0.465, -0.42, oy, hy, grip)
                 for oy in (0.0, 0.4, 1.0) for hy in (1.164, 1.164 - math.pi, -0.246)]
    finally:
        s.close()
    assert all(rise > 0.05 and force > 4.0 for force, rise in lifts), lifts


def test_jaws_hold_thin_light_parts_at_the_grasp_force():
    """The 2 mm strip (5 g) and the 3 mm plate held at grasp_exec's grip_force_n with the jaws off centre and
    turned against the part. With pybullet's contact solver at 80 iterations the squeeze does not converge:
    the fingers sink into the strip and it is lost in the lift (every one of these lifts). At the gripper's
    40 N maximum the strip is lost at the default iterations too, which is why grasp_exec does not close at
    full force."""
    grip = grip_force_n()
    strip, plate = (os.path.join(ROOT, "urdf", "hard", n) for n in ("thin_strip.urdf", "thin_plate.urdf"))
    cases = [(dy, math.radians(yaw)) for dy in (-0.005, 0.004) for yaw in (-10, 4)]

    def lifts(iterations, jobs):
        """(force after the lift, rise) of every case, for each (object, grip force) of `jobs`, in one scene."""
        s = Scene(SceneConfig(renderer="tiny", solver_iterations=iterations))
        try:
            return [[scripted_lift(s, obj, 0.46, -0.42, 0.0, yaw, force, off=(0.004, dy)) for dy, yaw in cases]
                    for obj, force in jobs]
        finally:
            s.close()

    held_strip, held_plate, strip_at_max = lifts(SceneConfig.solver_iterations, [(strip, grip), (plate, grip), (strip, 40.0)])
    (strip_at_80,) = lifts(80, [(strip, grip)])
    for obj, got in ((strip, held_strip), (plate, held_plate)):
        assert all(rise > 0.05 and force > 4.0 for force, rise in got), (obj, got)
    assert not any(rise > 0.05 for _, rise in strip_at_80), "80 iterations hold the strip: the reason is gone"
    assert not all(rise > 0.05 for _, rise in strip_at_max), "40 N holds the strip: grip_force_n's reason is gone"


def test_trajectory_follower_interpolates_and_validates():
    f = TrajectoryFollower(["a", "b"])
    f.set(10.0, [0.0, 0.0], ["b", "a"], [(1.0, [2.0, 1.0], []), (2.0, [4.0, 2.0], [])])
    assert f.sample(10.5) == [0.5, 1.0]
    assert f.sample(11.5) == [1.5, 3.0]
    assert f.sample(99.0) == [2.0, 4.0] and f.done(12.0)
    with pytest.raises(ValueError):
        f.set(0.0, [0, 0], ["c"], [(1.0, [1.0], [])])
    with pytest.raises(ValueError):
        f.set(0.0, [0, 0], ["a"], [(1.0, [1.0], []), (0.5, [1.0], [])])
