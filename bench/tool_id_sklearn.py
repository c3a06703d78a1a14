#!/usr/bin/env python3
"""Pincer's tool_id training against scikit-learn's PCA + MLPClassifier on the same preprocessed images, in one run.

Trains and evaluates Pincer's model (`pincer_tool_id train` and `evaluate` into a temporary folder), exports
the same 500x200 images with `pincer_tool_id export` (outline minus holes, area opening, turned to the long
axis, fitted into 500x200), trains scikit-learn's PCA(200) and an MLPClassifier(100 hidden, logistic units,
SGD with momentum: backprop) on the training split in its four flips (as Pincer trains), predicts with the
same four-flip average, and prints recognition per split and both training times (from the preprocessed
images to a trained model) with their ratio. scikit-learn runs with OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE
unset, so numpy uses its best kernel.

  python bench/tool_id_sklearn.py --data out/tool_id/data [--out bench.json]
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

TOOLS = ["brush", "hex_key", "open_end_wrench", "combination_wrench", "nail", "washer", "screwdriver"]


def flips(img):
    return [img, img[::-1, :], img[:, ::-1], img[::-1, ::-1]]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--data", required=True)
    ap.add_argument("--bin", default=os.path.join(os.environ.get("PINCER_BIN", os.path.expanduser("~/.cache/pincer/target/release")), "pincer_tool_id"))
    ap.add_argument("--out", help="write the comparison as JSON here")
    a = ap.parse_args(argv)
    if any(v in os.environ for v in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")):
        env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")}
        os.execve(sys.executable, [sys.executable, os.path.abspath(__file__)] + (sys.argv[1:] if argv is None else list(argv)), env)
    try:
        from sklearn.decomposition import PCA
        from sklearn.neural_network import MLPClassifier
    except ImportError:
        sys.exit("scikit-learn is not installed: run launch_scripts/setup")
    with tempfile.TemporaryDirectory() as tmp:
        print("training and evaluating Pincer's model ...", file=sys.stderr)
        model, report = os.path.join(tmp, "model"), os.path.join(tmp, "report")
        subprocess.run([a.bin, "train", "--data", a.data, "--out", model], check=True, stderr=subprocess.DEVNULL)
        subprocess.run([a.bin, "evaluate", "--data", a.data, "--model", model, "--report", report], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        ours = json.load(open(os.path.join(report, "results.json")))
        meta = json.load(open(os.path.join(model, "model.json")))
        print("exporting preprocessed images ...", file=sys.stderr)
        subprocess.run([a.bin, "export", "--data", a.data, "--out", tmp], check=True, stderr=subprocess.DEVNULL)
        rows = list(csv.DictReader(open(os.path.join(tmp, "labels.csv"))))
        imgs = np.fromfile(os.path.join(tmp, "images.u8"), np.uint8).reshape(len(rows), 200, 500).astype(np.float32) / 255.0
    split = np.array([r["split"] for r in rows])
    y = np.array([TOOLS.index(r["tool"]) for r in rows])
    tr = np.nonzero(split == "train")[0]
    X = np.stack([f.ravel() for i in tr for f in flips(imgs[i])])
    Y = np.repeat(y[tr], 4)
    t0 = time.monotonic()
    pca = PCA(n_components=min(200, len(X) - 1), random_state=1).fit(X)
    Z = pca.transform(X)
    t_pca = time.monotonic() - t0
    scale = Z[:, 0].std()
    mlp = MLPClassifier(hidden_layer_sizes=(100,), activation="logistic", solver="sgd", momentum=0.1, learning_rate_init=0.05,
                        max_iter=3000, tol=1e-6, random_state=1).fit(Z / scale, Y)
    t_train = time.monotonic() - t0
    print(f"scikit-learn: PCA + MLP trained in {t_train:.1f} s ({mlp.n_iter_} iterations)", file=sys.stderr)
    out = {"sklearn_train_seconds": t_train, "sklearn_pca_seconds": t_pca, "sklearn_iterations": int(mlp.n_iter_), "pincer_train_seconds": meta["train_seconds"],
           "pincer_iterations": meta["iterations"], "splits": {}}
    print("\n| split | images | Pincer recognition | scikit-learn recognition |\n|---|---|---|---|")
    for sp in ("train", "test", "random"):
        idx = np.nonzero(split == sp)[0]
        if not len(idx):
            continue
        prob = np.mean([mlp.predict_proba(pca.transform(np.stack([flips(imgs[i])[k].ravel() for i in idx])) / scale) for k in range(4)], axis=0)
        acc = float(np.mean(prob.argmax(1) == y[idx]))
        t = ours["totals"][sp]
        mine = t[1] / t[0]
        out["splits"][sp] = dict(images=int(len(idx)), pincer=mine, sklearn=acc)
        print(f"| {sp} | {len(idx)} | {100 * mine:.1f} % | {100 * acc:.1f} % |")
    from threadpoolctl import threadpool_info
    blas = ", ".join(f"{i['internal_api']} {i.get('architecture', '')} x{i['num_threads']}" for i in threadpool_info() if i["user_api"] == "blas")
    out["ratio"] = meta["train_seconds"] / t_train
    print(f"\ntraining time, Pincer / scikit-learn: {meta['train_seconds']:.1f} s / {t_train:.1f} s = {out['ratio']:.2f}x "
          f"(PCA: Pincer {meta['pca_seconds']:.1f} s, scikit-learn {t_pca:.1f} s; MLP: Pincer {meta['mlp_seconds']:.1f} s, "
          f"scikit-learn {t_train - t_pca:.1f} s); "
          f"iterations: Pincer {meta['iterations']}, scikit-learn {mlp.n_iter_}; scikit-learn's BLAS: {blas}")
    if a.out:
        json.dump(out, open(a.out, "w"), indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
