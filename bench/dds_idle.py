#!/usr/bin/env python3
"""CPU of the Pincer graph's Rust nodes, and of RustDDS's participant threads in them, with the graph up and
no trial running, for two builds of the node binaries measured one after the other in the same invocation.

Each round starts the whole graph (launch_scripts/launch, the simulator at --rtf) with one build, waits
--settle seconds, reads each Rust node's CPU time per thread from /proc over --window seconds, and stops the
graph; builds alternate for --rounds rounds. It prints per build the cores used by the nodes, by their
"RustDDS Partici" threads, the UDP datagrams the machine sent per second, and the ratios against the
baseline. Nothing else should run on the machine meanwhile.

Baseline binaries: build the nodes into another target dir, e.g. without the [patch.crates-io] section of
Cargo.toml (RustDDS as published): CARGO_TARGET_DIR=/tmp/base cargo build --release --bins, then
--baseline-bin /tmp/base/release.

usage: bench/dds_idle.py --baseline-bin DIR [--bin DIR] [--rtf X] [--rounds N] [--settle S] [--window S]
"""
import argparse
import glob
import os
import signal
import subprocess
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(ROOT, "launch_scripts"))
from pincer_launch import ALL_NODES  # noqa: E402

NODES = [n for n in ALL_NODES if n != "sim_bridge"]  # the Rust nodes launch starts
TCK = os.sysconf("SC_CLK_TCK")


def thread_cpu(pid):
    """CPU seconds per thread name of a process."""
    out = {}
    for t in glob.glob(f"/proc/{pid}/task/*"):
        try:
            comm = open(f"{t}/comm").read().strip()
            f = open(f"{t}/stat").read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[comm] = out.get(comm, 0.0) + (int(f[11]) + int(f[12])) / TCK
    return out


def udp_out():
    lines = [ln.split() for ln in open("/proc/net/snmp") if ln.startswith("Udp:")]
    return int(lines[1][lines[0].index("OutDatagrams")])


def node_pids(bin_dir):
    pids = {}
    for n in NODES:
        exe = os.path.realpath(os.path.join(bin_dir, n))
        for p in glob.glob("/proc/[0-9]*"):
            try:
                if os.path.realpath(f"{p}/exe") == exe:
                    pids[n] = int(p.rsplit("/", 1)[1])
            except OSError:
                pass
    return pids


def measure(bin_dir, a, domain):
    env = dict(os.environ, PINCER_BIN=bin_dir, ROS_DOMAIN_ID=str(domain))
    log_dir = os.path.join(a.out, f"logs_{domain}")
    p = subprocess.Popen([os.path.join(ROOT, "launch_scripts", "launch"), "--log-dir", log_dir,
                          "--set", f"sim_bridge:real_time_factor:={a.rtf}"], cwd=ROOT, env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        time.sleep(a.settle)
        pids = node_pids(bin_dir)
        if len(pids) != len(NODES):
            sys.exit(f"dds_idle: only {sorted(pids)} of the Rust nodes run from {bin_dir} (logs in {log_dir})")
        before, u0, t0 = {n: thread_cpu(q) for n, q in pids.items()}, udp_out(), time.monotonic()
        time.sleep(a.window)
        after, u1, dt = {n: thread_cpu(q) for n, q in pids.items()}, udp_out(), time.monotonic() - t0
    finally:
        os.killpg(p.pid, signal.SIGINT)
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
    total = sum(sum(after[n].values()) - sum(before[n].values()) for n in pids) / dt
    dds = sum(after[n].get("RustDDS Partici", 0.0) - before[n].get("RustDDS Partici", 0.0) for n in pids) / dt
    return total, dds, (u1 - u0) / dt


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline-bin", required=True, help="the baseline build's node binaries")
    ap.add_argument("--bin", default=os.environ.get("PINCER_BIN") or os.path.expanduser("~/.cache/pincer/target/release"),
                    help="the measured build's node binaries (default: $PINCER_BIN)")
    ap.add_argument("--rtf", default="1.0", help="the simulator's real-time factor meanwhile (default 1.0)")
    ap.add_argument("--rounds", type=int, default=2, help="rounds of both builds (default 2)")
    ap.add_argument("--settle", type=float, default=25.0, help="seconds from the launch to the window (default 25)")
    ap.add_argument("--window", type=float, default=30.0, help="seconds measured (default 30)")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "dds_idle"), help="launch logs")
    a = ap.parse_args(argv)
    for d in (a.baseline_bin, a.bin):
        if not all(os.access(os.path.join(d, n), os.X_OK) for n in NODES):
            ap.error(f"{d} does not hold the node binaries ({', '.join(NODES)})")
    if a.rounds < 1 or a.settle < 5 or a.window < 5:
        ap.error("--rounds must be at least 1, --settle and --window at least 5 s")
    os.makedirs(a.out, exist_ok=True)
    runs = {"baseline": [], "measured": []}
    from pincer_launch import own_domain
    own_domain("dds_idle")  # ROS_DOMAIN_ID as set, else one no other graph on this host uses
    domain = int(os.environ["ROS_DOMAIN_ID"])
    for r in range(a.rounds):
        for name, d in (("baseline", a.baseline_bin), ("measured", a.bin)):
            runs[name].append(measure(d, a, domain))
            t, dds, udp = runs[name][-1]
            print(f"round {r + 1} {name}: nodes {t:.3f} cores, RustDDS participant threads {dds:.3f}, "
                  f"{udp:.0f} UDP datagrams/s", flush=True)
    mean = {k: [sum(x[i] for x in v) / len(v) for i in range(3)] for k, v in runs.items()}
    b, m = mean["baseline"], mean["measured"]
    print(f"\n| build | Rust nodes, cores | RustDDS participant threads, cores | UDP datagrams/s |\n|---|---|---|---|")
    print(f"| baseline ({a.baseline_bin}) | {b[0]:.3f} | {b[1]:.3f} | {b[2]:.0f} |")
    print(f"| measured ({a.bin}) | {m[0]:.3f} | {m[1]:.3f} | {m[2]:.0f} |")
    print(f"| ratio | {m[0] / b[0]:.2f} | {m[1] / b[1]:.2f} | {m[2] / max(b[2], 1e-9):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
