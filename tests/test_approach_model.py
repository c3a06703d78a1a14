"""The approach MDP's transition model against the simulator: a 1 cm step of the hand shifts the object's
centroid in the image by f x 0.01 / Z px (Z: camera height above the object), in the direction the model says."""

import numpy as np
import pytest


def ik(targets):
    from pincer_moves import look_down
    sols = look_down(targets)
    assert all(s["ok"] for s in sols), sols
    return [s["joints"] for s in sols]


@pytest.mark.parametrize("height", [0.25, 0.35, 0.45])
def test_one_cm_step_shifts_the_centroid_as_the_model_predicts(height):
    from pincer_sim.scene import Scene, SceneConfig
    s = Scene(SceneConfig(camera_noise_std=0.0))
    try:
        s.reset(seed=1, obj="box", pose=(0.58, -0.30, 0.3))
        base_z = s.cfg.base_xyz[2]
        top = 0.040  # the box's height (urdf/generate_objects.py)
        z_board = s.board_top_z - base_z
        cam = (0.60, -0.28, z_board + height)
        steps = {"forward": (0.01, 0.0), "back": (-0.01, 0.0), "left": (0.0, 0.01), "right": (0.0, -0.01)}
        joints = ik([cam] + [(cam[0] + dx, cam[1] + dy, cam[2]) for dx, dy in steps.values()])

        def centroid(q):
            s.reset_arm(q)
            _, seg = s.render(segmentation=True)
            v, u = np.nonzero(seg == s.object_id)
            return np.array([u.mean(), v.mean()])

        c0 = centroid(joints[0])
        # the model: state s = image centre - centroid; a step changes s by f * 0.01 / Z along the image axes
        f = s.camera.fx
        z = height - top  # camera above the object's top face, which dominates its image seen from above
        want = {"forward": (0.0, f * 0.01 / z), "back": (0.0, -f * 0.01 / z), "left": (f * 0.01 / z, 0.0), "right": (-f * 0.01 / z, 0.0)}
        for (name, _), q in zip(steps.items(), joints[1:]):
            ds = -(centroid(q) - c0)  # state change = -(centroid change)
            w = np.array(want[name])
            assert np.linalg.norm(ds - w) < 0.05 * np.linalg.norm(w) + 0.2, (name, height, ds, w)
    finally:
        s.close()
