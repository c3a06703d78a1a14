"""Grasp-point classification (issue 5): a small seeded slice of the dataset, trained and evaluated end to end,
the committed models on images they never saw, and the grasp_point node over DDS on the live camera stream.

The full evaluation (630 images, Tables I and II) is `launch_scripts/grasp_point_eval`; this is its seeded slice."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import BIN, ROOT, ik_look_down, start_graph
from pincer_scene import SCENE

TOOL = os.path.join(BIN, "pincer_grasp_point")
MODELS = os.path.join(ROOT, "config", "grasp_point")


def run(cmd, **kw):
    return subprocess.run(cmd, check=True, cwd=ROOT, timeout=900, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


@pytest.fixture(scope="module")
def slice_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("grasp_data")
    env = dict(os.environ, PYTHONPATH=os.path.join(ROOT, "nodes", "sim_bridge"))
    run([sys.executable, "-m", "pincer_sim.grasp_dataset", "--out", str(d), "--seed", "7", "--train", "10", "--test", "3",
         "--novel", "5", "--standing-train", "5", "--standing-test", "3", "--ik", os.path.join(BIN, "pincer_ik")], env=env)
    return d


def results(d):
    with open(d / "results.json") as f:
        r = json.load(f)
    return {(k, x["split"], x["object"]): x for k in ("lr", "svm") for x in r[k]}


def test_masks_follow_the_grasp_region_rule(slice_dir):
    recs = [json.loads(l) for l in open(slice_dir / "manifest.jsonl")]
    assert {r["split"] for r in recs} == {"train", "test", "novel"}
    assert {r["object"] for r in recs if r["split"] == "novel"} == {"screwdriver", "cylinder", "stapler"}
    for r in recs:
        assert 0 < r["grasp_px"] < r["object_px"], r
        share = r["grasp_px"] / r["object_px"]
        if r["object"] in ("pencil", "thick_pencil") and r["split"] != "train":
            # a 40 mm band of a ~160 mm pencil, seen from above
            assert 0.15 < share < 0.35, r
        if r["object"] == "cylinder":
            # inner 60 % of the radius of the top face, plus no side wall: (0.6)^2 of the top disc at most
            assert share < 0.40, r


def test_training_objects_are_rendered_at_their_randomised_size(tmp_path):
    """With `--size-spread` each training image scales its object (`scale`: length, cross-section); the render
    must show that size, not the first one pybullet loaded (it caches a URDF by its path): the object's pixel
    area, divided by its scaled top face and multiplied by the squared distance to that face, is the same in
    every image."""
    env = dict(os.environ, PYTHONPATH=os.path.join(ROOT, "nodes", "sim_bridge"))
    run([sys.executable, "-m", "pincer_sim.grasp_dataset", "--out", str(tmp_path), "--seed", "5", "--train", "6", "--test", "0",
         "--novel", "0", "--objects", "pencil,eraser", "--size-spread", "0.3", "--ik", os.path.join(BIN, "pincer_ik")], env=env)
    recs = [json.loads(l) for l in open(tmp_path / "manifest.jsonl")]
    for obj, (length, width, top) in {"pencil": (0.155, 0.007, 0.007), "eraser": (0.056, 0.022, 0.014)}.items():
        rr = [r for r in recs if r["object"] == obj and r["split"] == "train"]
        scales = [r["scale"][0] * r["scale"][1] for r in rr]
        assert max(scales) / min(scales) > 1.3, scales  # the sizes do vary
        k = [r["object_px"] * (r["height"] - top * r["scale"][1]) ** 2 / (length * width * r["scale"][0] * r["scale"][1]) for r in rr]
        assert max(k) / min(k) < 1.25, (obj, k)


def test_a_render_that_is_not_the_labelled_object_is_refused(tmp_path):
    sys.path.insert(0, os.path.join(ROOT, "nodes", "sim_bridge"))
    from pincer_sim.grasp_dataset import check_rendered
    from pincer_sim.perception_dataset import object_parts
    from pincer_sim.scene import Scene, SceneConfig
    scene = Scene(SceneConfig(renderer="tiny"))
    try:
        scene.reset(seed=1, obj="eraser")
        check_rendered(scene, object_parts("eraser"))
        shape, size, xyz = object_parts("eraser")[0]
        with pytest.raises(SystemExit, match="not the object the labels describe"):
            check_rendered(scene, [(shape, (size[0] * 1.2, size[1], size[2]), xyz)])
        with pytest.raises(SystemExit, match="not the object the labels describe"):
            check_rendered(scene, object_parts("pencil"))
    finally:
        scene.close()


def test_the_compact_rule_and_the_export(tmp_path):
    """A compact footprint's region is the inner 60 % of its radius, an elongated one's a band; `export` writes
    each patch's pixel, label and footprint."""
    env = dict(os.environ, PYTHONPATH=os.path.join(ROOT, "nodes", "sim_bridge"))
    d = tmp_path / "data"
    run([sys.executable, "-m", "pincer_sim.grasp_dataset", "--out", str(d), "--seed", "3", "--train", "0", "--test", "0", "--novel", "2",
         "--novel-objects", "cylinder,stapler", "--standing-train", "0", "--standing-test", "0",
         "--ik", os.path.join(BIN, "pincer_ik")], env=env)
    recs = [json.loads(l) for l in open(d / "manifest.jsonl")]
    for r in recs:
        share = r["grasp_px"] / r["object_px"]
        if r["object"] == "cylinder":
            # 30 % of the 35 mm diameter: 10.5 mm of the top face's 17.5 mm radius, (0.6)^2 of the top disc at most
            assert r["region"][0] == "disc" and abs(r["region"][3] - 0.0105) < 1e-9 and 0.15 < share < 0.4, r
        else:
            assert r["region"][0] == "band" and 0.15 < share < 0.45, r
    for opts in ([],):
        out = tmp_path / "f.csv"
        run([TOOL, "export", "--data", str(d), "--out", str(out)] + opts)
        rows = [l.split(",") for l in open(out).read().splitlines()]
        assert rows[0][:4] == ["split", "object", "image", "label"]
        assert rows[0][-8:] == ["u", "v", "x", "y", "grasp_fraction", "footprint", "group", "shown_as"] and len(rows[0]) == 72
        # no training images here, so no compact model: the cylinder's patches are still marked as a compact footprint
        assert {r[69] for r in rows[1:] if r[1] == "cylinder"} == {"compact"} and {r[69] for r in rows[1:] if r[1] == "stapler"} == {"elongated"}
        assert all(r[70] == "-1" and r[71] == r[1] for r in rows[1:])
        test = [r for r in rows[1:] if r[0] != "balanced_train"]
        assert len(test) > 20 and all(0 <= float(r[64]) < 640 and 0 <= float(r[65]) < 400 for r in test)
        # the patch's pixel (the mean of its object pixels) lies in its 10x10 cell
        assert all(int(r[66]) <= float(r[64]) < int(r[66]) + 10 and int(r[67]) <= float(r[65]) < int(r[67]) + 10 for r in test)
        # the label is the grasp share's threshold; both classes and patches between 0 and 1 occur
        frac = [float(r[68]) for r in test]
        assert all(0 <= f <= 1 and int(r[3]) == (f >= 0.5) for r, f in zip(test, frac)), "label is not grasp_fraction >= 0.5"
        assert any(f == 0 for f in frac) and any(f >= 0.5 for f in frac) and any(0 < f < 1 for f in frac)
    p = subprocess.run([TOOL, "export", "--data", str(d), "--out", str(tmp_path / "x.csv"), "--folds", "1"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 1 and "--folds must be >= 2" in p.stderr and "panicked" not in p.stderr


def test_a_standing_martini_glass_is_a_compact_training_pose(tmp_path):
    """`--standing-train N --standing-test M` add images of the martini glass standing on its foot after all the
    others, which stay as they were (image for image); a standing glass is a compact footprint labelled by the
    disc rule, with round parts. `--upright-share` (docs/history.md) instead turns that share of its
    lying images into standing ones; never-trained objects are untouched, and a share with size randomisation
    is refused."""
    env = dict(os.environ, PYTHONPATH=os.path.join(ROOT, "nodes", "sim_bridge"))
    base = ["--seed", "3", "--train", "2", "--test", "2", "--novel", "1", "--objects", "martini_glass", "--novel-objects", "cylinder",
            "--ik", os.path.join(BIN, "pincer_ik")]
    gen = lambda d, *extra: run([sys.executable, "-m", "pincer_sim.grasp_dataset", "--out", str(d), *base, *extra], env=env)
    gen(tmp_path / "lying", "--standing-train", "0", "--standing-test", "0")
    gen(tmp_path / "added", "--standing-train", "2", "--standing-test", "1")
    gen(tmp_path / "share", "--standing-train", "0", "--standing-test", "0", "--upright-share", "0.5")
    man = lambda d: [json.loads(l) for l in open(tmp_path / d / "manifest.jsonl")]
    lying, added, share = man("lying"), man("added"), man("share")
    assert [(r["split"], r["urdf"]) for r in added[len(lying):]] == [("train", "martini_glass_upright")] * 2 + [("test", "martini_glass_upright")]
    for a, b in zip(lying, added):
        assert a == b
        for f in (a["image"], a["mask"]):
            assert open(tmp_path / "lying" / f, "rb").read() == open(tmp_path / "added" / f, "rb").read(), f
    glass = [r for r in share if r["object"] == "martini_glass"]
    assert [r["urdf"] for r in glass] == ["martini_glass", "martini_glass_upright"] * 2, glass
    for r in glass + added[len(lying):]:
        if r["urdf"] == "martini_glass_upright":  # the 72 mm bowl from above: the inner 60 % of its radius
            assert r["region"][0] == "disc" and abs(r["region"][3] - 0.3 * 0.072) < 1e-9, r
        else:
            assert r["region"][0] == "band", r
        assert 0.05 < r["grasp_px"] / r["object_px"] < 0.5, r
    assert [r["urdf"] for r in share if r["object"] == "cylinder"] == ["cylinder"]
    urdf = open(os.path.join(ROOT, "urdf", "objects", "martini_glass_upright.urdf")).read()
    assert urdf.count("<cylinder") == 2 * 7 and "<box" not in urdf, "foot, stem and 5 bowl steps are discs (visual + collision)"
    p = subprocess.run([sys.executable, "-m", "pincer_sim.grasp_dataset", "--out", str(tmp_path / "x"), "--upright-share", "0.5",
                        "--size-spread", "0.3"], env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "--upright-share needs --size-spread 0" in p.stderr


def test_a_slice_trains_both_classifiers_and_they_generalise(slice_dir, tmp_path):
    models, report = tmp_path / "models", tmp_path / "report"
    out = run([TOOL, "train", "--data", str(slice_dir), "--out", str(models), "--max-per-class", "400"])
    assert "grid search: C 5/5 done" in out.stderr and "leave-one-object-out" in out.stderr
    svm = json.load(open(models / "svm.json"))
    # the standing glasses (the disc rule's 5 training images) train the compact-footprint models, 5 folds by image
    assert "5 images labelled by the compact footprints' disc rule" in out.stderr and "40 labelled by the band rule" in out.stderr
    compact = json.load(open(models / "svm_compact.json"))
    assert compact["footprint"] == "compact" and "footprint" not in svm and (models / "lr_compact.json").is_file()
    assert svm["train_samples"] <= 800 and compact["train_samples"] <= 800
    assert svm["c"] in [0.1 * 10 ** k for k in range(5)] or any(abs(svm["c"] - 0.1 * 10 ** k) < 1e-9 for k in range(5))
    run([TOOL, "evaluate", "--data", str(slice_dir), "--models", str(models), "--report", str(report)])
    r = results(report)
    held = [r[("svm", "test", o)]["balanced_accuracy"] for o in ("pencil", "thick_pencil", "eraser", "martini_glass")]
    assert np.mean(held) > 0.85, held
    novel = [r[("svm", "novel", o)]["balanced_accuracy"] for o in ("screwdriver", "cylinder", "stapler")]
    assert np.mean(novel) > 0.65, novel  # 40 training images here (the full run: 89-95 %); chance is 0.5
    assert (report / "examples.png").stat().st_size > 10000
    md = open(report / "report.md").read()
    assert "Table I" in md and "Table II" in md and "77.34 %" in md and "compact-footprint models" in md
    # the cylinder (a disc from above) is routed to the compact model, the stapler and screwdriver are not
    routed = {o: r[("svm", "novel", o)]["compact_images"] for o in ("screwdriver", "cylinder", "stapler")}
    assert routed == {"screwdriver": 0, "cylinder": 5, "stapler": 0}, routed
    assert r[("svm", "test", "martini_glass_standing")]["compact_images"] >= 2
    # scikit-learn on the same rows (the bench): within 1 point at Pincer's C and gamma, both timed here
    sk = tmp_path / "sklearn.json"
    run([sys.executable, os.path.join(ROOT, "bench", "grasp_point_sklearn.py"), "--data", str(slice_dir), "--models", str(models),
         "--results", str(report / "results.json"), "--out", str(sk)])
    sk = json.load(open(sk))
    assert sk["max_svm_accuracy_gap_points"] <= 1.0 and len(sk["rows"]) == 8, sk
    assert sk["max_lr_accuracy_gap_points"] <= 0.5, sk  # Pincer's Newton LR and scikit-learn's lbfgs: one optimum
    assert set(sk["sklearn_svm_params_by_footprint"]) == {"elongated", "compact"}, sk
    assert sk["pincer_times"] == "this run" and sk["pincer_svm_seconds"] > 0 and sk["sklearn_svm_seconds"] > 0


def test_committed_models_on_images_they_never_saw(slice_dir, tmp_path):
    """config/grasp_point was trained on seed 1's training split; seed 7's held-out and novel images are new."""
    run([TOOL, "evaluate", "--data", str(slice_dir), "--models", MODELS, "--report", str(tmp_path)])
    r = results(tmp_path)
    for o in ("pencil", "thick_pencil", "eraser", "martini_glass", "martini_glass_standing", "screwdriver", "cylinder", "stapler"):
        split = "novel" if o in ("screwdriver", "cylinder", "stapler") else "test"
        assert r[("svm", split, o)]["balanced_accuracy"] > 0.80, (o, r[("svm", split, o)])
    hits = sum(r[("svm", "novel", o)]["grasp_hits"] for o in ("screwdriver", "cylinder", "stapler"))
    assert hits >= 14, f"grasp pixel in the true grasp region on {hits} of 15 never-trained images"


def test_bad_inputs_give_clear_errors(tmp_path):
    p = subprocess.run([TOOL, "evaluate", "--data", str(tmp_path), "--models", MODELS, "--report", str(tmp_path / "r")],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 1 and "manifest.jsonl" in p.stderr and "panicked" not in p.stderr
    p = subprocess.run([TOOL, "score", str(tmp_path / "missing.png"), "--models", MODELS], capture_output=True, text=True, timeout=60)
    assert p.returncode == 1 and "cannot read image" in p.stderr
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "svm.json").write_text(open(os.path.join(MODELS, "svm.json")).read().replace('"feature_version": 1', '"feature_version": 99'))
    p = subprocess.run([TOOL, "score", os.path.join(ROOT, "urdf", "markers", "aruco_4x4_50_0.png"), "--models", str(tmp_path / "m")],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 1 and "retrain" in p.stderr


def test_grasp_point_node_on_the_live_stream(probe):
    """Over DDS: grasp_point scores the live frames and projection back-projects its best candidate; the grasp
    lands in the object's true grasp region (judged in the object's own frame from the simulator's pose). The
    cylinder, a compact footprint, is scored by the compact-footprint model (the node's diagnostics count it)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from pincer_msgs.msg import GraspCandidates, GraspTarget
    from pincer_msgs.srv import ResetScene
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory
    from pincer_moves import reached, trajectory
    from pincer_sim.perception_dataset import generate_objects, mat, object_parts

    nodes = ["sim_bridge", "state_publisher", "camera_ingest", "contour", "aruco_pose", "grasp_point", "projection"]
    g = start_graph(nodes, overrides=[("projection", "pixel_source:=grasp_point"), ("projection", "debug_image:=false")])
    try:
        cands, targets, js = [], [], []
        probe.node.create_subscription(GraspCandidates, "/pincer/grasp/candidates", cands.append, 10)
        probe.node.create_subscription(GraspTarget, "/pincer/grasp/target", targets.append, 10)
        probe.node.create_subscription(JointState, "/robot/joint_states", js.append, 10)
        compact = []  # grasp_point's count of frames its compact-footprint model scored, as its diagnostics report it
        probe.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: compact.extend(
            int(dict((v.key, v.value) for v in st.values)["compact_frames"]) for st in m.status if st.name == "grasp_point: candidates"), 50)
        pub = probe.node.create_publisher(JointTrajectory, "/robot/limb/right/joint_command", 10)
        reset = probe.node.create_client(ResetScene, "/sim/reset")
        assert probe.spin(40, lambda: reset.service_is_ready() and len(cands) > 0), {n: "".join(g.lines[n][-8:]) for n in nodes}
        errors = []
        for seed, obj in [(21, "screwdriver"), (22, "stapler"), (23, "cylinder")]:
            fut = reset.call_async(ResetScene.Request(seed=seed, object_type=obj))
            assert probe.spin(20, lambda: fut.done()) and fut.result().success, fut.result()
            js.clear()  # the reset sent the arm to its start pose: judge only joint states from now on
            p = fut.result().pose
            r = mat([p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w])
            parts = object_parts(obj)
            link = np.array([p.position.x, p.position.y, p.position.z - 0.93]) - r @ np.array(parts[0][2])
            region = generate_objects().grasp_region(parts)
            x0, x1, _, _ = generate_objects().footprint_box(parts)
            mid = link + r @ np.array([(x0 + x1) / 2, 0.0, 0.0])
            names, joints = ik_look_down((mid[0], mid[1], SCENE["board_plane_z"] + 0.32), math.atan2(r[1, 0], r[0, 0]) + 0.4)
            pub.publish(trajectory(names, joints, 2.0))
            assert probe.spin(15, lambda: reached(js, names, joints)), f"{obj}: arm did not reach the view"
            probe.spin(1.0)
            cands.clear(); targets.clear(); compact.clear()
            assert probe.spin(10, lambda: len(targets) >= 3 and len(cands) >= 3), (len(targets), len(cands))
            if obj == "cylinder":
                assert probe.spin(5, lambda: len(compact) >= 2 and compact[-1] > compact[0]), f"no frame scored by the compact model: {compact}"
            c, t = cands[-1], targets[-1]
            assert c.classifier == "svm" and c.patch_px == 10 and c.patches > 5 and len(c.candidates) == 5
            assert all(a.score >= b.score for a, b in zip(c.candidates, c.candidates[1:]))
            same = [x for x in cands if (x.header.stamp.sec, x.header.stamp.nanosec) == (t.header.stamp.sec, t.header.stamp.nanosec)]
            assert t.pixel_source == "svm" and same and c.consensus_k == 5
            assert math.hypot(t.pixel_u - same[0].grasp_u, t.pixel_v - same[0].grasp_v) < 1e-6, "projection used the frame's grasp pixel"
            local = r.T @ (np.array([t.pose.position.x, t.pose.position.y, t.pose.position.z]) - link)
            tol = 0.006  # the pixel is projected onto the board plane + grasp_height, not the object's true top
            inside = (math.hypot(local[0] - region[1], local[1] - region[2]) <= region[3] + tol) if region[0] == "disc" \
                else (region[1] - tol <= local[0] <= region[2] + tol)
            if not inside:
                errors.append(dict(obj=obj, local_mm=(local * 1e3).round(1).tolist(), region=region, pixel=(t.pixel_u, t.pixel_v)))
        assert not errors, errors
        assert not g.dead(), g.dead()
    finally:
        g.stop()
