#!/usr/bin/env python3
"""scikit-learn (what the Baxter project used) on exactly Pincer's grasp-point features and labels.

Exports the features with `pincer_grasp_point export` (the same balanced training rows Pincer trains on, and
every held-out / never-trained patch), fits scikit-learn's LogisticRegression and an RBF SVC whose C and gamma
come from the same 5x5 grid with the same leave-one-object-out search (GridSearchCV), evaluates the same way
(class-balanced patch accuracy per object, grasp-point success), and prints both side by side with Pincer's
`results.json` from `pincer_grasp_point evaluate`, plus the training-time ratio. Like Pincer, it fits one pair of
models per footprint (elongated, and compact when Pincer has a compact-footprint model), each scoring the patches
Pincer's export routes to it; the compact SVC's grid search folds by image as Pincer's does. Pincer's training is timed in the
same run (`pincer_grasp_point train` with the saved models' options, into a temporary directory, so the machine
and its load are the same for both); `--stored-times` uses the times saved with the models instead.

  python bench/grasp_point_sklearn.py --data out/grasp_point/data --models config/grasp_point --results docs/grasp_point/results.json
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from grasp_point_rows import export, export_options, load_models, svm_grid


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--data", required=True, help="dataset directory (pincer_sim.grasp_dataset)")
    ap.add_argument("--models", default="config/grasp_point", help="Pincer's models (their JSON gives the grid and training time)")
    ap.add_argument("--results", required=True, help="Pincer's results.json from `pincer_grasp_point evaluate` on the same data")
    ap.add_argument("--bin", default=os.path.join(os.environ.get("PINCER_BIN", os.path.expanduser("~/.cache/pincer/target/release")), "pincer_grasp_point"))
    ap.add_argument("--out", help="write the comparison as JSON here")
    ap.add_argument("--stored-times", action="store_true", help="Pincer's training times as saved with the models, "
                    "instead of training again in this run")
    a = ap.parse_args(argv)
    try:
        from sklearn.linear_model import LogisticRegression
        from sklearn.metrics import balanced_accuracy_score
        from sklearn.model_selection import GridSearchCV, LeaveOneGroupOut
        from sklearn.preprocessing import StandardScaler
        from sklearn.svm import SVC
    except ImportError:
        sys.exit("scikit-learn is not installed: run launch_scripts/setup (it is in launch_scripts/requirements.txt)")
    for p in (a.results, a.bin):
        if not os.path.exists(p):
            sys.exit(f"missing {p}")
    metas = load_models(a.models)
    svm_meta = metas["elongated"]["svm"]
    ours = json.load(open(a.results))
    o = svm_meta["options"]
    print("exporting features ...", file=sys.stderr)
    rows = export(a.bin, a.data, export_options(svm_meta))
    split, img, y, X, tr, shown = rows.split, rows.img, rows.lab, rows.fx, rows.train, rows.shown
    if set(rows.footprints()) != set(metas):
        sys.exit(f"the export has training rows for {rows.footprints()}, the models are {sorted(metas)}: trained on other data?")
    # one model per footprint, as Pincer has (model.rs, Classifier): each scores the patches its footprint routes to it
    scores = {k: np.zeros(len(y)) for k in ("lr", "svm")}
    preds = {k: np.zeros(len(y), dtype=int) for k in ("lr", "svm", "same")}
    t_lr = t_svm = 0.0
    params = {}
    route = rows.route()
    for fp in rows.footprints():
        meta = metas[fp]["svm"]
        t_fp, at = tr & (rows.footprint == fp), route == fp
        scaler = StandardScaler().fit(X[t_fp])
        Xt, Xa = scaler.transform(X[t_fp]), scaler.transform(X[at])
        cs, gs = svm_grid(meta["options"])
        t0 = time.monotonic()
        lr = LogisticRegression(max_iter=5000).fit(Xt, y[t_fp])
        t_lr += time.monotonic() - t0
        how = "leave-one-object-out" if fp == "elongated" else f"{meta['options']['folds']} folds by image"
        print(f"{fp}: sklearn LR fitted; grid search {len(cs)}x{len(gs)}, {how} ...", file=sys.stderr)
        t0 = time.monotonic()
        search = GridSearchCV(SVC(kernel="rbf"), {"C": cs, "gamma": gs}, cv=LeaveOneGroupOut(), scoring="balanced_accuracy",
                              n_jobs=1).fit(Xt, y[t_fp], groups=rows.group[t_fp])
        t_svm += time.monotonic() - t0
        params[fp] = search.best_params_
        print(f"{fp}: sklearn SVC grid search + refit (C {search.best_params_['C']}, gamma {search.best_params_['gamma']}; "
              f"Pincer's C {meta['c']}, gamma {meta['gamma']})", file=sys.stderr)
        # and at Pincer's own chosen C and gamma: the same algorithm (libsvm) on the same data should agree
        same = SVC(kernel="rbf", C=meta["c"], gamma=meta["gamma"]).fit(Xt, y[t_fp])
        scores["lr"][at], scores["svm"][at] = lr.decision_function(Xa), search.best_estimator_.decision_function(Xa)
        preds["lr"][at], preds["svm"][at], preds["same"][at] = lr.predict(Xa), search.best_estimator_.predict(Xa), same.predict(Xa)
    t_ours = {k: sum(metas[fp][k]["train_seconds"] for fp in metas) for k in ("lr", "svm")}
    if not a.stored_times:
        print("Pincer: training both classifiers again with the saved models' options, for the time ...", file=sys.stderr)
        grid_opts = [f"--{k.replace('_', '-')}={o[k]}" for k in ("c_min", "c_step", "gamma_min", "gamma_step")]
        with tempfile.TemporaryDirectory() as tmp:
            subprocess.run([a.bin, "train", "--data", a.data, "--out", tmp, *export_options(svm_meta), *grid_opts], check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=3600)
            again = load_models(tmp)
        for fp in metas:
            s_, m_ = again.get(fp, {}).get("svm", {}), metas[fp]["svm"]
            if (s_.get("c"), s_.get("gamma")) != (m_["c"], m_["gamma"]):
                print(f"warning: training again chose C {s_.get('c')}, gamma {s_.get('gamma')} for {fp} footprints, not the saved "
                      f"C {m_['c']}, gamma {m_['gamma']}: the models were trained on other data or options", file=sys.stderr)
        t_ours = {k: sum(again[fp][k]["train_seconds"] for fp in again) for k in ("lr", "svm")}
    out = {"sklearn_lr_seconds": t_lr, "sklearn_svm_seconds": t_svm, "pincer_lr_seconds": t_ours["lr"],
           "pincer_svm_seconds": t_ours["svm"], "pincer_times": "stored with the models" if a.stored_times else "this run",
           "sklearn_svm_params": params.get("elongated"), "sklearn_svm_params_by_footprint": params, "rows": []}
    print(f"\n| split | object | Pincer LR | sklearn LR | Pincer SVM | sklearn SVM (own grid search) | sklearn SVM (Pincer's C, gamma) | Pincer SVM grasp-point | sklearn SVM top patch is a grasp patch |")
    print("|---|---|---|---|---|---|---|---|---|")
    worst, worst_lr = 0.0, 0.0
    for (sp, ob) in sorted({(s, b) for s, b in zip(split, shown) if s != "balanced_train"}):
        m = (split == sp) & (shown == ob)
        mine = {k: next(r for r in ours[k] if r["split"] == sp and r["object"] == ob) for k in ("lr", "svm")}
        theirs = {k: balanced_accuracy_score(y[m], preds[k][m]) for k in ("lr", "svm", "same")}
        # grasp-point success: the top-scored patch of each image is a grasping point (its label), a proxy for
        # the pixel-in-region test Pincer runs (the patch labels come from the same region)
        hits, n = 0, 0
        for i in sorted(set(img[m])):
            mi = m & (img == i)
            hits += int(y[mi][np.argmax(scores["svm"][mi])] == 1)
            n += 1
        worst = max(worst, abs(theirs["same"] - mine["svm"]["balanced_accuracy"]))
        worst_lr = max(worst_lr, abs(theirs["lr"] - mine["lr"]["balanced_accuracy"]))
        out["rows"].append(dict(split=sp, object=ob, pincer=dict((k, mine[k]["balanced_accuracy"]) for k in mine), sklearn=theirs,
                                pincer_svm_grasp=mine["svm"]["grasp_success"], sklearn_svm_top_patch_label=hits / max(1, n)))
        print(f"| {sp} | {ob} | {100 * mine['lr']['balanced_accuracy']:.2f} % | {100 * theirs['lr']:.2f} % | "
              f"{100 * mine['svm']['balanced_accuracy']:.2f} % | {100 * theirs['svm']:.2f} % | {100 * theirs['same']:.2f} % | {100 * mine['svm']['grasp_success']:.1f} % | {100 * hits / max(1, n):.1f} % |")
    out["max_svm_accuracy_gap_points"] = 100 * worst
    out["max_lr_accuracy_gap_points"] = 100 * worst_lr
    out["lr_ratio"], out["svm_ratio"] = t_ours["lr"] / t_lr, t_ours["svm"] / t_svm
    chosen = "; ".join(f"{fp} C {p['C']}, gamma {p['gamma']} (Pincer's C {metas[fp]['svm']['c']}, gamma {metas[fp]['svm']['gamma']})" for fp, p in params.items())
    print(f"\nlargest SVM accuracy gap at the same C and gamma: {100 * worst:.2f} points (sklearn's own search chose {chosen}); "
          f"largest LR gap (the same objective, C = 1): {100 * worst_lr:.2f} points")
    print(f"training time ({out['pincer_times']}, both footprints), Pincer / scikit-learn: LR {t_ours['lr']:.2f} s / {t_lr:.2f} s = {t_ours['lr'] / t_lr:.2f}x; "
          f"SVM grid search {t_ours['svm']:.2f} s / {t_svm:.2f} s = {t_ours['svm'] / t_svm:.2f}x")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(out, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
