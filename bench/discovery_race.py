#!/usr/bin/env python3
"""Measures the discovery race between an rclpy (Fast DDS) probe and starting ros2-client (RustDDS) nodes.

  python bench/discovery_race.py [--join before|with|up|restart] [--runs N] [--wait S]   (after . launch_scripts/env.sh)

Each run starts the perception graph's ros2-client nodes (state_publisher, camera_ingest, contour, aruco_pose,
projection; no simulator, discovery only) in a fresh domain, and an rclpy probe: `before` = the probe's participant
exists 1 s before the nodes start; `with` = it starts just before them (as a test's probe fixture did);
`up` = once every node has logged its "up" line (what tests/conftest.py does now); `restart` = the probe joins
once the graph is up and sees every writer, then one node (each in turn) is killed with SIGKILL and restarted
by launch's supervision (Graph.supervise), and the probe must see the new process's writer (a new endpoint
GID under the node's name). A run
fails when, within --wait s, the probe's graph does not show each node's main writer under that node's name
(a missed ros_discovery_info shows the writer as _CREATED_BY_BARE_DDS_APP_; a missed publication shows nothing,
and a subscription to it receives nothing). Prints each failure and the count.
"""
import argparse
import os
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(ROOT, "tests"))
sys.path.insert(0, os.path.join(ROOT, "launch_scripts"))

# one writer per node that the probe must see under that node's name
WRITERS = {"state_publisher": "/tf_static", "camera_ingest": "/pincer/camera/image",
           "contour": "/pincer/object/observation", "aruco_pose": "/pincer/marker/detections", "projection": "/pincer/grasp/target"}


def missing(probe):
    out = []
    for node, topic in WRITERS.items():
        names = {i.node_name for i in probe.node.get_publishers_info_by_topic(topic)}
        if node not in names:
            out.append(f"{node}:{topic} (seen from {sorted(names) or 'nobody'})")
    return out


def restarted_seen(probe, node, topic, old_gids):
    return any(i.node_name == node and bytes(i.endpoint_gid) not in old_gids for i in probe.node.get_publishers_info_by_topic(topic))


def restart_run(p, g, i, wait):
    """Kills one node under the running probe; True when the probe sees the restarted process's writer."""
    import signal
    node = list(WRITERS)[i % len(WRITERS)]
    topic = WRITERS[node]
    if not p.spin(wait, lambda: not missing(p)):
        print(f"run {i}: the probe missed {missing(p)} before any restart", flush=True)
        return False
    old = {bytes(x.endpoint_gid) for x in p.node.get_publishers_info_by_topic(topic)}
    os.kill(g.procs[node].pid, signal.SIGKILL)
    t0 = time.monotonic()
    ok = p.spin(wait, lambda: (g.supervise() or True) and restarted_seen(p, node, topic, old))
    print(f"run {i}: {node} restarted; " + (f"its new writer seen {time.monotonic() - t0:.1f} s after the kill" if ok else
          f"after {wait:.0f} s the probe does not see the new {topic} writer"), flush=True)
    return ok


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--join", choices=["before", "with", "up", "restart"], default="up")
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--settle", type=float, default=None,
                    help="the nodes' PINCER_DISCOVERY_SETTLE_S (default: theirs, 1 s; 0 = no settle, the race's baseline)")
    ap.add_argument("--wait", type=float, default=20.0, help="seconds a run may take to see every writer")
    a = ap.parse_args()
    from conftest import RosProbe
    import pincer_domain
    from pincer_launch import Graph
    if a.settle is not None:
        os.environ["PINCER_DISCOVERY_SETTLE_S"] = str(a.settle)
    fails = 0
    for i in range(a.runs):
        lease = pincer_domain.claim()  # a fresh domain per run: no discovery state carried over
        d = lease.id
        os.environ["ROS_DOMAIN_ID"] = str(d)
        p = RosProbe(d)
        if a.join in ("before", "with"):
            p.node  # noqa: B018 (creates the participant)
            time.sleep(1.0 if a.join == "before" else 0.0)
        from pincer_launch import Respawn
        policy = {n: Respawn(respawn_delay_s=0.2) for n in WRITERS} if a.join == "restart" else None
        g = Graph(list(WRITERS), quiet=True, overrides=[(n, "use_sim_time:=false") for n in WRITERS], respawn=policy).start()
        try:
            g.require_up(40.0)
            if a.join == "restart":
                fails += 0 if restart_run(p, g, i, a.wait) else 1
                continue
            t0 = time.monotonic()
            ok = p.spin(a.wait, lambda: not missing(p))
            if not ok:
                fails += 1
                print(f"run {i} (domain {d}): after {a.wait:.0f} s the probe does not see {missing(p)}", flush=True)
            else:
                print(f"run {i}: all writers seen {time.monotonic() - t0:.1f} s after the graph was up", flush=True)
        finally:
            p.close()
            g.stop()
            lease.release()
    print(f"join {a.join}, settle {os.environ.get('PINCER_DISCOVERY_SETTLE_S', 'default')}: {fails} of {a.runs} runs missed a writer")
    return 0


if __name__ == "__main__":
    sys.exit(main())
