#!/usr/bin/env python3
"""Trial throughput of the free-running simulator against real-time pacing, measured in one invocation.

  python bench/free_run.py [--object @objects:2,@unseen:1] [--rtf max] [--baseline 1.0] [--out out/free_run]
                           [--set NODE:NAME:=VALUE ...] [--baseline-set NODE:NAME:=VALUE ...]

Runs the same seeded trials twice through launch_scripts/trial, once with the simulator paced at the baseline
real-time factor (1.0: the old default) and once at --rtf (max: as fast as the graph keeps up), one after the
other (never two simulations at once), then prints for each: trials correct, median and p95 trial wall time,
whole-batch wall time (graph start to report; set-up runs once before both), the real-time factor reached, and the ratios new / baseline.
Writes OUT/free_run.md with the same table and each run's report in OUT/rtf_<rtf>/ (OUT/rtf_<rtf>_baseline/ for
the baseline when both factors are the same). --baseline-set applies to the baseline run only: e.g.
`--baseline max --baseline-set sim_bridge:render_reuse_tolerance:=-1` measures render reuse at one factor.
"""
import argparse
import json
import os
import subprocess
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(ROOT, "launch_scripts"))


def run(objects, rtf, out, timeout, extra):
    os.makedirs(out, exist_ok=True)
    cmd = [os.path.join(ROOT, "launch_scripts", "trial"), "--object", objects, "--rtf", rtf, "--report", "--out", out] + extra
    print(f"[free_run] {' '.join(cmd)}", flush=True)
    t0 = time.monotonic()
    p = subprocess.run(cmd, cwd=ROOT, timeout=timeout)
    batch = time.monotonic() - t0
    rows = [json.loads(line) for line in open(os.path.join(out, "trials.jsonl")) if line.strip()]
    return p.returncode, batch, rows


def summary(rows, batch):
    from trial_runner import correct, p95
    wall = sorted(r["wall_s"] for r in rows)
    sim = sum(r["sim_s"] for r in rows)
    return dict(trials=len(rows), correct=sum(1 for r in rows if correct(r)), median_wall=wall[len(wall) // 2] if wall else float("nan"),
                p95_wall=p95(wall) if wall else float("nan"), batch_wall=batch, rtf=sim / max(1e-9, sum(wall)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--object", default="@objects:2,@unseen:1", help="trial objects, as launch_scripts/trial --object")
    ap.add_argument("--rtf", default="max", help="the real-time factor measured (default max)")
    ap.add_argument("--baseline", default="1.0", help="the baseline real-time factor (default 1.0)")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "free_run"))
    ap.add_argument("--timeout", type=float, default=7200.0, help="wall seconds per run")
    ap.add_argument("--set", action="append", default=[], metavar="NODE:NAME:=VALUE", help="passed to both runs")
    ap.add_argument("--baseline-set", action="append", default=[], metavar="NODE:NAME:=VALUE",
                    help="passed to the baseline run only (after --set)")
    a = ap.parse_args(argv)
    if a.baseline == a.rtf and not a.baseline_set:
        ap.error("--baseline and --rtf are the same: give --baseline-set for the baseline to differ")
    extra = [x for s in a.set for x in ("--set", s)]
    extra_base = extra + [x for s in a.baseline_set for x in ("--set", s)]
    # set-up first, so that neither run's batch time holds install or build work
    if subprocess.run([os.path.join(ROOT, "launch_scripts", "setup")], cwd=ROOT).returncode != 0:
        print("[free_run] set-up failed", file=sys.stderr)
        return 1
    res = []
    base_dir = f"rtf_{a.baseline}" + ("_baseline" if a.baseline == a.rtf else "")
    for rtf, sub, ex in ((a.baseline, base_dir, extra_base), (a.rtf, f"rtf_{a.rtf}", extra)):
        rc, batch, rows = run(a.object, rtf, os.path.join(a.out, sub), a.timeout, ex)
        if rc != 0 or not rows:
            print(f"[free_run] the run at rtf {rtf} failed (exit {rc}, {len(rows)} trials)", file=sys.stderr)
            return 1
        res.append(summary(rows, batch))
    b, n = res
    sets = "".join(f" --set {s}" for s in a.set) + "".join(f" --baseline-set {s}" for s in a.baseline_set)
    base_label = a.baseline + "".join(f", {s}" for s in a.baseline_set)
    lines = [f"`python bench/free_run.py --object {a.object} --rtf {a.rtf} --baseline {a.baseline}{sets}`, "
             f"{time.strftime('%Y-%m-%d')}", "",
             f"| real-time factor target | trials correct | median trial wall s | p95 trial wall s | batch wall s | real-time factor reached |",
             "|---|---|---|---|---|---|"]
    for k, s in ((base_label, b), (a.rtf, n)):
        lines.append(f"| {k} | {s['correct']} of {s['trials']} | {s['median_wall']:.1f} | {s['p95_wall']:.1f} | {s['batch_wall']:.0f} | {s['rtf']:.2f} |")
    lines.append(f"| ratio {a.rtf} / baseline | | {n['median_wall'] / b['median_wall']:.2f} | {n['p95_wall'] / b['p95_wall']:.2f} | "
                 f"{n['batch_wall'] / b['batch_wall']:.2f} | {n['rtf'] / b['rtf']:.2f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    with open(os.path.join(a.out, "free_run.md"), "w") as f:
        f.write(text)
    return 0 if n["correct"] >= b["correct"] else 1


if __name__ == "__main__":
    sys.exit(main())
