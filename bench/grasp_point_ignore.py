#!/usr/bin/env python3
"""Training without the patches whose label hinges on a few pixels (issue 5): an "ignore band" as object detectors
use for anchors between the positive and negative overlaps.

A patch is a grasping point when at least half of its object pixels are grasp pixels (dataset.rs). A patch whose
grasp share is near one half gets its label from a few pixels. This bench exports Pincer's features and labels
(`pincer_grasp_point export`, with each patch's grasp share), and for each margin m leaves the training patches
with |share - 0.5| < m out of the fit (the classes rebalanced, seeded), while every setting of Pincer's 5x5 grid
(scikit-learn's RBF SVC) is still scored leave-one-object-out on all of the held-out object's balanced patches,
so the scores of different margins compare. The margin is chosen by that score alone, before the test and
never-trained objects are looked at; their accuracies (on all of their patches, the usual measure) are printed
for every margin. It studies the elongated-footprint model (`svm.json`): only its training rows, and only the
patches it scores (an object Pincer routes to its compact-footprint model is left out of the table).

  python bench/grasp_point_ignore.py --data out/grasp_point/data [--margins 0,0.2,0.35,0.5] [--out F.json]
"""
import json
import os
import sys
import time

import numpy as np

from grasp_point_rows import balanced, bench_parser, export, export_options, sklearn_svc, standardiser, svm_grid


def main():
    ap = bench_parser(__doc__, "where svm.json is (its grid and export options)")
    ap.add_argument("--margins", default="0,0.2,0.35,0.5", help="comma-separated margins; 0.5 leaves out every patch "
                    "holding both grasp and other object pixels")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    try:
        margins = [float(m) for m in a.margins.split(",")]
    except ValueError:
        sys.exit(f"--margins: not a list of numbers: {a.margins}")
    if any(not 0 <= m <= 0.5 for m in margins):
        sys.exit("--margins: each must be in 0..0.5")
    SVC = sklearn_svc(a.data)
    meta = json.load(open(os.path.join(a.models, "svm.json")))
    cs, gs = svm_grid(meta["options"])
    r = export(os.path.join(a.bin, "pincer_grasp_point"), a.data, export_options(meta))
    el = r.route() == "elongated"
    tr = r.train & el
    x, y, g, frac = r.fx[tr], r.lab[tr], r.obj[tr], r.frac[tr]
    groups = sorted(set(g))
    rng = np.random.default_rng(a.seed)
    table = []
    for m in margins:
        t0 = time.time()
        keep = np.abs(frac - 0.5) >= m
        pos, neg = np.flatnonzero(keep & (y == 1)), np.flatnonzero(keep & (y == 0))
        n = min(len(pos), len(neg))
        fit = np.sort(np.concatenate([rng.permutation(pos)[:n], rng.permutation(neg)[:n]]))
        print(f"margin {m:g}: fit on {len(fit)} of {len(y)} balanced training patches", flush=True)
        best = (-1.0, None, None)
        for c in cs:
            for gm in gs:
                accs = []
                for grp in groups:
                    f = fit[g[fit] != grp]
                    z = standardiser(x[f])
                    te = g == grp
                    accs.append(balanced(y[te], SVC(C=c, gamma=gm).fit(z(x[f]), y[f]).predict(z(x[te]))))
                if np.mean(accs) > best[0]:
                    best = (float(np.mean(accs)), c, gm)
        loo, c, gm = best
        z = standardiser(x[fit])
        svc = SVC(C=c, gamma=gm).fit(z(x[fit]), y[fit])
        per = {}
        for split in ("test", "novel"):
            for ob in sorted(set(r.shown[(r.split == split) & el])):
                k = (r.split == split) & (r.shown == ob) & el
                per[ob] = balanced(r.lab[k], svc.predict(z(r.fx[k])))
        row = dict(margin=m, fit_rows=int(len(fit)), c=c, gamma=gm, loo=loo, objects=per, seconds=time.time() - t0)
        table.append(row)
        print(f"  C {c:g} gamma {gm:g}: leave-one-object-out {100 * loo:.2f} % ({row['seconds']:.0f} s)")
        print("  " + ", ".join(f"{ob} {100 * v:.2f} %" for ob, v in per.items()), flush=True)
    chosen = max(table, key=lambda t: (round(t["loo"], 12), -t["margin"]))
    print(f"chosen by leave-one-object-out: margin {chosen['margin']:g} ({100 * chosen['loo']:.2f} %)")
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(dict(chosen=chosen["margin"], rows=table), fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
