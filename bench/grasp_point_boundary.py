#!/usr/bin/env python3
"""Where the grasp-point classifier's patch errors lie (issue 5): on patches that straddle the edge of the true
grasp region, or away from it.

A patch is labelled a grasping point when at least half of its object pixels are grasp pixels (dataset.rs), so a
patch that holds both grasp and other object pixels has a label decided by a few pixels. This bench exports
Pincer's features (`pincer_grasp_point export`), fits scikit-learn's RBF SVC at one setting (default: the
committed models' C and gamma, read from svm.json and, for compact footprints, svm_compact.json, each model
scoring the patches Pincer routes to it; scikit-learn reproduces Pincer's OpenCV SVM to within 0.08 points,
bench/grasp_point_sklearn.py) and splits each test and never-trained object's patches into
"edge" (its 10x10 box, in the truth mask, holds both grasp and other object pixels) and "inside" (only one kind),
printing the balanced accuracy of each and the edge patches' share.

  python bench/grasp_point_boundary.py --data out/grasp_point/data [--models config/grasp_point] [--out F.json]
"""
import json
import os
import sys

import numpy as np

from grasp_point_rows import balanced, bench_parser, export, export_options, fit_footprints, load_models, manifest, read_png_grey, sklearn_svc

PATCH = 10


def main():
    ap = bench_parser(__doc__, "where svm.json (and svm_compact.json) are (C, gamma and feature options)")
    ap.add_argument("--c", type=float, help="C instead of the models'")
    ap.add_argument("--gamma", type=float, help="gamma instead of the models'")
    a = ap.parse_args()
    SVC = sklearn_svc(a.data)
    metas = load_models(a.models)
    meta = metas["elongated"]["svm"]
    rows = export(os.path.join(a.bin, "pincer_grasp_point"), a.data, export_options(meta))
    pred_all = fit_footprints(rows, metas, SVC, a.c, a.gamma)
    man, masks = manifest(a.data), {}
    settings = {fp: (a.c if a.c is not None else metas[fp]["svm"]["c"], a.gamma if a.gamma is not None else metas[fp]["svm"]["gamma"]) for fp in rows.footprints()}
    print(", ".join(f"{fp}: C {c:g}, gamma {g:g}" for fp, (c, g) in settings.items()) + f"; {rows.train.sum()} training patches")
    print(f"{'object':<14} {'split':<6} {'patches':>7} {'edge':>6} {'all':>8} {'inside':>8} {'edge':>8}")
    table = []
    for split in ("test", "novel"):
        for o in sorted(set(rows.shown[rows.split == split])):
            k = (rows.split == split) & (rows.shown == o)
            pred = pred_all[k]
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
            print(f"{o:<22} {split:<6} {row['patches']:>7} {100 * row['edge_share']:5.1f}% {100 * row['all']:7.2f}% {100 * row['inside']:7.2f}% {100 * row['edge']:7.2f}%")
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(dict(settings=settings, rows=table), fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
