"""Pincer's grasp-point features as arrays, for the scikit-learn benches: `pincer_grasp_point export` into a
CSV (kept at `keep` when given, else in a temporary directory) and read back by column name."""
import csv
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass

import numpy as np


@dataclass
class Rows:
    split: np.ndarray  # balanced_train | test | novel
    obj: np.ndarray
    img: np.ndarray    # the image index in the manifest
    lab: np.ndarray
    fx: np.ndarray     # the 60 features
    uv: np.ndarray     # the patch's pixel (the mean of its object pixels)
    cell: np.ndarray   # the top-left corner of the patch's 10x10 cell
    frac: np.ndarray   # the share of the patch's object pixels in the grasp region (lab is frac >= 0.5)
    footprint: np.ndarray  # elongated | compact: which of Pincer's two models scores the patch
    group: np.ndarray  # a training row's cross-validation group (object index, or fold for compact rows); -1 others
    shown: np.ndarray  # the object as Pincer's report names it (martini_glass_standing for the standing glass)

    @property
    def train(self):
        return self.split == "balanced_train"

    def footprints(self):
        """The footprints with training rows: elongated, and compact when Pincer trained a compact model."""
        return [f for f in ("elongated", "compact") if (self.train & (self.footprint == f)).any()]

    def route(self):
        """The model that scores each row, as Pincer's Classifier picks it: its footprint's, or the elongated
        model when no compact one was trained."""
        return np.where(np.isin(self.footprint, self.footprints()), self.footprint, "elongated")


def export(tool, data, extra=(), keep=None):
    """Rows of `tool export --data data` (extra: more export options, e.g. --max-per-class, --compact-ratio)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = keep or os.path.join(tmp, "features.csv")
        subprocess.run([tool, "export", "--data", data, "--out", path, *extra], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=1800)
        with open(path) as f:
            rd = csv.reader(f)
            head = next(rd)
            rows = list(rd)
    col = {n: i for i, n in enumerate(head)}
    feats = [col[n] for n in head if n.startswith("f") and n[1:].isdigit()]
    pick = lambda name, conv: np.array([conv(r[col[name]]) for r in rows])
    return Rows(split=pick("split", str), obj=pick("object", str), img=pick("image", int), lab=pick("label", int),
                fx=np.array([[float(r[i]) for i in feats] for r in rows], dtype=np.float64),
                uv=np.array([[float(r[col["u"]]), float(r[col["v"]])] for r in rows]),
                cell=np.array([[int(r[col["x"]]), int(r[col["y"]])] for r in rows]),
                frac=pick("grasp_fraction", float), footprint=pick("footprint", str), group=pick("group", int),
                shown=pick("shown_as", str))


def balanced(t, p):
    """Balanced accuracy: the mean of the two classes' recalls."""
    return 0.5 * ((p[t == 1] == 1).mean() + (p[t == 0] == 0).mean())


def standardiser(x):
    """Pincer's standardisation (model.rs): the training rows' mean and deviation, the deviation at least 1e-3."""
    mu, sd = x.mean(0), np.maximum(x.std(0), 1e-3)
    return lambda m: (m - mu) / sd


def export_options(meta):
    """The export options that reproduce a saved model's training rows (its svm.json / lr.json): its
    cap per class (models saved before it was recorded: its positives) and its folds (the compact-footprint rows'
    groups)."""
    o = meta.get("options", {})
    return ["--max-per-class", str(o.get("max_per_class", meta["train_positives"])), "--folds", str(o.get("folds", 5))]


def load_models(models):
    """{footprint: {"svm": svm.json, "lr": lr.json}} of a saved model directory: elongated, plus compact when
    svm_compact.json is there (the compact-footprint model)."""
    out = {}
    for fp, suffix in (("elongated", ""), ("compact", "_compact")):
        if os.path.exists(os.path.join(models, f"svm{suffix}.json")):
            out[fp] = {k: json.load(open(os.path.join(models, f"{k}{suffix}.json"))) for k in ("svm", "lr")}
    if "elongated" not in out:
        sys.exit(f"missing {os.path.join(models, 'svm.json')} (train with pincer_grasp_point train)")
    return out


def svm_grid(options):
    """The C and gamma values of a saved model's grid search (its `options`: c_min * c_step^k, k < grid_points)."""
    return ([options["c_min"] * options["c_step"] ** k for k in range(options["grid_points"])],
            [options["gamma_min"] * options["gamma_step"] ** k for k in range(options["grid_points"])])
