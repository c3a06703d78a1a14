#!/usr/bin/env python3
"""Where the grasp-point classifier's patch errors lie (issue 5): on patches that straddle the edge of the true
grasp region, or away from it.

A patch is labelled a grasping point when at least half of its object pixels are grasp pixels (dataset.rs), so a
patch that holds both grasp and other object pixels has a label decided by a few pixels. This bench exports
Pincer's features (`pincer_grasp_point export`), fits scikit-learn's RBF SVC at one setting (default: the
committed model's C and gamma, read from its svm.json; scikit-learn reproduces Pincer's OpenCV SVM to within
0.08 points, bench/grasp_point_sklearn.py) and splits each test and never-trained object's patches into
"edge" (its 10x10 box, in the truth mask, holds both grasp and other object pixels) and "inside" (only one kind),
printing the balanced accuracy of each and the edge patches' share.

  python bench/grasp_point_boundary.py --data out/grasp_point/data [--models config/grasp_point] [--out F.json]
"""
import json
import os
import sys

import numpy as np

from grasp_point_rows import balanced, bench_parser, export, export_options, manifest, read_png_grey, sklearn_svc, standardiser

PATCH = 10


def main():
    ap = bench_parser(__doc__, "where svm.json is (its C, gamma and feature options)")
    ap.add_argument("--c", type=float, help="C instead of the model's")
    ap.add_argument("--gamma", type=float, help="gamma instead of the model's")
    a = ap.parse_args()
    SVC = sklearn_svc(a.data)
    meta = json.load(open(os.path.join(a.models, "svm.json")))
    c, gm = a.c if a.c is not None else meta["c"], a.gamma if a.gamma is not None else meta["gamma"]
    rows = export(os.path.join(a.bin, "pincer_grasp_point"), a.data, export_options(meta))
    z = standardiser(rows.fx[rows.train])
    m = SVC(C=c, gamma=gm).fit(z(rows.fx[rows.train]), rows.lab[rows.train])
    man, masks = manifest(a.data), {}
    print(f"C {c:g}, gamma {gm:g}, {rows.train.sum()} training patches")
    print(f"{'object':<14} {'split':<6} {'patches':>7} {'edge':>6} {'all':>8} {'inside':>8} {'edge':>8}")
    table = []
    for split in ("test", "novel"):
        for o in sorted(set(rows.obj[rows.split == split])):
            k = (rows.split == split) & (rows.obj == o)
            pred = m.predict(z(rows.fx[k]))
            edge = np.zeros(k.sum(), bool)
            for j, (im, (x0, y0)) in enumerate(zip(rows.img[k], rows.cell[k])):
                if int(im) not in masks:
                    masks[int(im)] = read_png_grey(os.path.join(a.data, man[int(im)]["mask"]))
                box = masks[int(im)][y0:y0 + PATCH, x0:x0 + PATCH]
                edge[j] = (box == 255).any() and (box == 128).any()
            t = rows.lab[k]
            row = dict(object=o, split=split, patches=int(k.sum()), edge_share=float(edge.mean()), all=balanced(t, pred),
                       inside=balanced(t[~edge], pred[~edge]), edge=balanced(t[edge], pred[edge]))
            table.append(row)
            print(f"{o:<14} {split:<6} {row['patches']:>7} {100 * row['edge_share']:5.1f}% {100 * row['all']:7.2f}% {100 * row['inside']:7.2f}% {100 * row['edge']:7.2f}%")
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(dict(c=c, gamma=gm, rows=table), fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
