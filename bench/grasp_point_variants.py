#!/usr/bin/env python3
"""Issue 5's cylinder target under two label rules and three descriptor variants, on several dataset seeds
(analysis, not model selection: nothing here changes the committed models). One SVM for every footprint, as
Pincer had before its compact-footprint model: the datasets have no standing martini glass.

For each seed it renders the dataset twice (`pincer_sim.grasp_dataset --compact-rule inner60 | band`: the grasp
region of a compact footprint, see grasp_region in urdf/generate_objects.py) and exports Pincer's features three
ways (`pincer_grasp_point export`: the principal axis; `--compact-ratio 1.4`, the direction toward the centre on
compact objects; that plus `--centred-bins`). For each variant, scikit-learn's RBF SVC (it reproduces Pincer's
OpenCV SVM on the same rows) runs the 5x5 leave-one-training-object-out grid search, and the setting with the
best mean and the one with the best worst held-out object are each scored on the never-trained objects: balanced
patch accuracy and grasp-point success (the node's consensus, `grasp_point::grasp_pixel`: the mean of the 5 best
patches' pixels, the best patch's own pixel when that mean falls off the object, here off the truth mask's object
rather than the contour's).

  python bench/grasp_point_variants.py --out out/grasp_point/variants [--seeds 1,2] [--only 'inner60 principal,band radial']
      [--train 80] [--max-per-class 3000] [--cv loo|kfold]   (after . launch_scripts/env.sh)
"""
import argparse
import itertools
import json
import os
import subprocess
import sys
import time

import numpy as np

from grasp_point_rows import balanced, export, manifest, read_png_grey, standardiser

VARIANTS = [  # (name, compact rule of the labels, export options)
    ("inner60 principal (committed)", "inner60", []),
    ("inner60 radial", "inner60", ["--compact-ratio", "1.4"]),
    ("band principal", "band", []),
    ("band radial", "band", ["--compact-ratio", "1.4"]),
    ("band radial centred", "band", ["--compact-ratio", "1.4", "--centred-bins"]),
]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--out", required=True, help="work directory: datasets, features, results.json (kept, reused)")
    ap.add_argument("--seeds", default="1,2", help="dataset seeds, comma-separated (default 1,2)")
    ap.add_argument("--c-values", default="0.1,1,10,100,1000")
    ap.add_argument("--gamma-values", default="0.00002,0.0001,0.0005,0.0025,0.0125",
                    help="default: the training grid shifted down a decade (its best settings sat on its lowest gamma)")
    ap.add_argument("--bin", default=os.environ.get("PINCER_BIN", os.path.expanduser("~/.cache/pincer/target/release")))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", default="", help="run only these variants (their names without the bracket), comma-separated")
    ap.add_argument("--cv", default="loo", choices=["loo", "kfold"],
                    help="grid-search folds: loo, one training object held out each (Pincer's, default); kfold, stratified 5-fold over the patches (GridSearchCV's default)")
    ap.add_argument("--train", type=int, default=80, help="training images per training object (default 80, the committed dataset's)")
    ap.add_argument("--max-per-class", type=int, default=3000, help="balanced training patches per class (default 3000, the committed models')")
    a = ap.parse_args()
    try:
        from joblib import Parallel, delayed
        from sklearn.model_selection import StratifiedKFold
        from sklearn.svm import SVC
    except ImportError:
        sys.exit("scikit-learn is not installed: run launch_scripts/setup")
    seeds = [int(s) for s in a.seeds.split(",") if s]
    cs, gs = [float(v) for v in a.c_values.split(",")], [float(v) for v in a.gamma_values.split(",")]
    grid = list(itertools.product(cs, gs))
    os.makedirs(a.out, exist_ok=True)
    t0 = time.monotonic()
    results = []
    tag = "" if a.train == 80 else f"_train{a.train}"  # the default dataset keeps its old directory name
    cap = "" if a.max_per_class == 3000 else f"_cap{a.max_per_class}"
    out_json = os.path.join(a.out, ("results_only" if a.only else "results") + tag + cap + ("" if a.cv == "loo" else "_kfold") + ".json")
    print(f"{'seed':<4} {'variant':<30} {'select':<6} {'C':>6} {'gamma':>8} {'CV mean':>8} {'CV min':>7}   never-trained: accuracy (grasp-point success)", flush=True)
    for seed in seeds:
        for rule in ("inner60", "band"):
            data = os.path.join(a.out, f"seed{seed}_{rule}{tag}")
            if not os.path.exists(os.path.join(data, "manifest.jsonl")):
                print(f"[variants] dataset seed {seed}, compact rule {rule} -> {data} ({time.monotonic() - t0:.0f} s)", file=sys.stderr, flush=True)
                subprocess.run([sys.executable, "-m", "pincer_sim.grasp_dataset", "--out", data, "--seed", str(seed), "--compact-rule", rule, "--standing-train", "0", "--standing-test", "0", "--train", str(a.train),
                                "--ik", os.path.join(a.bin, "pincer_ik")], check=True, stderr=subprocess.DEVNULL, timeout=3600)
        for name, rule, opts in VARIANTS:
            if a.only and name.split(" (")[0] not in a.only.split(","):
                continue
            data = os.path.join(a.out, f"seed{seed}_{rule}{tag}")
            path = os.path.join(a.out, f"seed{seed}_{name.split(' (')[0].replace(' ', '_')}{tag}{cap}.csv")
            rows = export(os.path.join(a.bin, "pincer_grasp_point"), data, opts + ["--max-per-class", str(a.max_per_class)], keep=path)
            split, obj, img, lab, fx, uv, k = rows.split, rows.obj, rows.img, rows.lab, rows.fx, rows.uv, rows.train
            x, y, g = fx[k], lab[k], obj[k]
            z = standardiser(x)
            groups = sorted(set(g))
            if a.cv == "loo":  # Pincer's: each fold holds one training object out
                splits = [(np.flatnonzero(g != o), np.flatnonzero(g == o)) for o in groups]
            else:  # scikit-learn GridSearchCV's default: stratified 5-fold over the patches
                splits = list(StratifiedKFold(5, shuffle=True, random_state=seed).split(x, y))
            folds = lambda c, gm: [balanced(y[te], SVC(C=c, gamma=gm).fit(z(x[tr]), y[tr]).predict(z(x[te]))) for tr, te in splits]
            loo = np.array(Parallel(n_jobs=a.jobs)(delayed(folds)(c, gm) for c, gm in grid))
            man = manifest(data)
            novel = sorted(set(obj[split == "novel"]))
            for sel, i in (("mean", int(np.argmax(loo.mean(1)))), ("worst", int(np.argmax(loo.min(1))))):
                c, gm = grid[i]
                m = SVC(C=c, gamma=gm).fit(z(x), y)
                per = {}
                for o in novel:
                    kk = (split == "novel") & (obj == o)
                    s = m.decision_function(z(fx[kk]))
                    hits = 0
                    for im in sorted(set(img[kk])):
                        q = img[kk] == im
                        best = uv[kk][q][np.argsort(-s[q])]
                        mask = read_png_grey(os.path.join(data, man[int(im)]["mask"]))
                        at = lambda p: mask[int(round(p[1])), int(round(p[0]))]
                        px = best[:5].mean(0)
                        if at(px) == 0:
                            px = best[0]
                        hits += at(px) == 255
                    t, p = lab[kk], (s > 0).astype(int)
                    per[o] = dict(accuracy=balanced(t, p), grasp=hits / len(set(img[kk])),
                                  recall_grasp=(p[t == 1] == 1).mean(), recall_other=(p[t == 0] == 0).mean())
                held = {o: balanced(lab[(split == "test") & (obj == o)], m.predict(z(fx[(split == "test") & (obj == o)]))) for o in groups}
                results.append(dict(seed=seed, variant=name, train_images=a.train, cv=a.cv, max_per_class=a.max_per_class, select=sel, C=c, gamma=gm, loo_mean=loo[i].mean(), loo_min=loo[i].min(),
                                    novel=per, held_out=held))
                print(f"{seed:<4} {name:<30} {sel:<6} {c:>6g} {gm:>8g} {100 * loo[i].mean():7.2f}% {100 * loo[i].min():6.2f}%   "
                      + "  ".join(f"{o} {100 * v['accuracy']:.2f} % ({100 * v['grasp']:.0f} %)" for o, v in per.items())
                      + f"   min {100 * min(v['accuracy'] for v in per.values()):.2f} %"
                      + (f"   cylinder recall: grasp {per['cylinder']['recall_grasp']:.3f}, other {per['cylinder']['recall_other']:.3f}" if "cylinder" in per else ""), flush=True)
            with open(out_json, "w") as f:
                json.dump(results, f, indent=1)
    print(f"[variants] done in {time.monotonic() - t0:.0f} s; {out_json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
