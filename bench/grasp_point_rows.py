"""Pincer's grasp-point features as arrays, for the scikit-learn benches: `pincer_grasp_point export` into a
CSV (kept at `keep` when given, else in a temporary directory) and read back by column name."""
import argparse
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
    """The export options that reproduce a saved model's training rows (its svm.json / lr.json): its descriptor
    options, how its rows were balanced, its cap per class (models saved before those were recorded: over all
    patches, the cap being its positives) and its folds (the compact-footprint rows' groups)."""
    f, o = meta["features"], meta.get("options", {})
    return ((["--compact-ratio", str(f["compact_ratio"])] if f.get("compact_ratio") else [])
            + (["--centred-bins"] if f.get("centred_bins") else [])
            + ["--balance", o.get("balance", "global"), "--max-per-class", str(o.get("max_per_class", meta["train_positives"])),
               "--folds", str(o.get("folds", 5))])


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


def fit_footprints(rows, metas, SVC, c=None, gamma=None):
    """Pincer's SVM of each footprint (`load_models`) fitted again with scikit-learn on its own training rows, at
    its C and gamma (or `c`, `gamma` for every footprint): the predictions for every row, each by the model its
    footprint selects, as Pincer scores it."""
    pred = np.zeros(len(rows.lab), dtype=int)
    route = rows.route()
    for fp in rows.footprints():
        meta = metas[fp]["svm"]
        t, at = rows.train & (rows.footprint == fp), route == fp
        z = standardiser(rows.fx[t])
        m = SVC(C=meta["c"] if c is None else c, gamma=meta["gamma"] if gamma is None else gamma).fit(z(rows.fx[t]), rows.lab[t])
        pred[at] = m.predict(z(rows.fx[at]))
    return pred


def svm_grid(options):
    """The C and gamma values of a saved model's grid search (its `options`: c_min * c_step^k, k < grid_points)."""
    return ([options["c_min"] * options["c_step"] ** k for k in range(options["grid_points"])],
            [options["gamma_min"] * options["gamma_step"] ** k for k in range(options["grid_points"])])


def manifest(data):
    """The dataset's manifest.jsonl as {image index: record}."""
    with open(os.path.join(data, "manifest.jsonl")) as f:
        return {r["index"]: r for r in (json.loads(line) for line in f if line.strip())}


def read_png_grey(path):
    """A grey PNG (a truth mask) as integers 0..255."""
    import matplotlib.image as mpimg
    m = mpimg.imread(path)
    if m.ndim == 3:
        m = m[..., 0]
    return (m * 255).round().astype(int) if m.dtype != np.uint8 else m.astype(int)


def bench_parser(doc, models_help):
    """The options every scikit-learn bench on a saved model takes (--data, --models, --out, --bin), the usage from
    the script's docstring."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=doc.split("\n\n", 1)[1])
    ap.add_argument("--data", required=True, help="a dataset of python -m pincer_sim.grasp_dataset")
    ap.add_argument("--models", default="config/grasp_point", help=models_help)
    ap.add_argument("--out", help="write the table as JSON here too")
    ap.add_argument("--bin", default=os.environ.get("PINCER_BIN", os.path.expanduser("~/.cache/pincer/target/release")))
    return ap


def sklearn_svc(data):
    """scikit-learn's SVC, after checking it is installed and `data` holds a dataset (else a clear exit)."""
    try:
        from sklearn.svm import SVC
    except ImportError:
        sys.exit("scikit-learn is not installed: run launch_scripts/setup")
    if not os.path.exists(os.path.join(data, "manifest.jsonl")):
        sys.exit(f"no dataset at {data} (write one with python -m pincer_sim.grasp_dataset --out {data})")
    return SVC
