#!/usr/bin/env python3
"""How the grasp-point SVM's choices play out on the never-trained objects (analysis, not model selection).

For each (C, gamma) of a wider grid than training's, fits scikit-learn's RBF SVC (it reproduces Pincer's OpenCV
SVM numbers on the same rows: cylinder 88.92 % at C 10, gamma 0.0002 on the renders the committed models were
trained on; 88.42 % on today's, where the committed models give 88.77 %) on Pincer's exported features, and prints
the leave-one-training-object-out balanced accuracy (what `pincer_grasp_point train` selects by) beside each
never-trained object's balanced patch accuracy. Then, at --c/--gamma, a decision threshold chosen to maximise the
leave-one-object-out score instead of 0. Shows whether any setting the selection could reach meets issue 5's
90 % on every object. It studies one SVM for every object (the elongated-footprint model's training rows), as
Pincer had before its compact-footprint model.

  python bench/grasp_point_landscape.py --data out/grasp_point/data        (after . launch_scripts/env.sh)
"""
import argparse
import os
import sys

import numpy as np

from grasp_point_rows import balanced, export, standardiser


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--data", required=True, help="dataset directory (pincer_sim.grasp_dataset)")
    ap.add_argument("--bin", default=os.path.join(os.environ.get("PINCER_BIN", os.path.expanduser("~/.cache/pincer/target/release")), "pincer_grasp_point"))
    ap.add_argument("--c-values", default="1,10,100,1000")
    ap.add_argument("--gamma-values", default="0.00002,0.0001,0.0002,0.001,0.005")
    ap.add_argument("--c", type=float, default=10.0, help="setting for the threshold study (the committed model's)")
    ap.add_argument("--gamma", type=float, default=0.0002)
    a = ap.parse_args()
    try:
        from sklearn.svm import SVC
    except ImportError:
        sys.exit("scikit-learn is not installed: run launch_scripts/setup")
    if not os.path.isdir(a.data):
        sys.exit(f"no dataset at {a.data}: run launch_scripts/grasp_point_eval first")
    rows = export(a.bin, a.data)
    # the elongated-footprint model's rows: one SVM scores every novel object here, as before the compact model
    split, obj, lab, fx, k = rows.split, rows.obj, rows.lab, rows.fx, rows.train & (rows.footprint == "elongated")
    x, y, g = fx[k], lab[k], obj[k]
    z = standardiser(x)
    novel = sorted(set(obj[split == "novel"]))
    print("C        gamma     LOO %   " + "  ".join(f"{o:>11}" for o in novel) + "   all >= 90 %")
    for c in [float(v) for v in a.c_values.split(",")]:
        for gm in [float(v) for v in a.gamma_values.split(",")]:
            loo = np.mean([balanced(y[g == o], SVC(C=c, gamma=gm).fit(z(x[g != o]), y[g != o]).predict(z(x[g == o]))) for o in sorted(set(g))])
            m = SVC(C=c, gamma=gm).fit(z(x), y)
            acc = [balanced(lab[(split == "novel") & (obj == o)], m.predict(z(fx[(split == "novel") & (obj == o)]))) for o in novel]
            print(f"{c:<8g} {gm:<9g} {100 * loo:6.2f}  " + "  ".join(f"{100 * v:10.2f}%" for v in acc) + f"   {'yes' if min(acc) >= 0.9 else 'no'}", flush=True)
    held = [(y[g == o], SVC(C=a.c, gamma=a.gamma).fit(z(x[g != o]), y[g != o]).decision_function(z(x[g == o]))) for o in sorted(set(g))]
    cands = np.quantile(np.concatenate([s for _, s in held]), np.linspace(0.02, 0.98, 193))
    scores = [np.mean([balanced(t, (s > th).astype(int)) for t, s in held]) for th in cands]
    th = float(cands[int(np.argmax(scores))])
    m = SVC(C=a.c, gamma=a.gamma).fit(z(x), y)
    print(f"\nthreshold at C {a.c:g}, gamma {a.gamma:g}: leave-one-object-out best {th:+.3f} ({100 * max(scores):.2f} % vs "
          f"{100 * np.mean([balanced(t, (s > 0).astype(int)) for t, s in held]):.2f} % at 0)")
    for o in novel:
        kk = (split == "novel") & (obj == o)
        s = m.decision_function(z(fx[kk]))
        print(f"  {o:<12} at 0: {100 * balanced(lab[kk], (s > 0).astype(int)):.2f} %   at {th:+.3f}: {100 * balanced(lab[kk], (s > th).astype(int)):.2f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
