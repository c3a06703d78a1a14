#!/usr/bin/env python3
"""Measures the node-name discovery race: how often an rclpy probe misses the Rust nodes' names.

  python bench/discovery_race.py DELAY N   (after . launch_scripts/env.sh, from the repo root)
DELAY >= 0: probe starts DELAY s after the nodes; DELAY < 0: probe starts -DELAY s before them.
"""
import os, sys, time
sys.path.insert(0, 'tests'); sys.path.insert(0, 'launch_scripts')
from conftest import RosProbe
from pincer_launch import Graph
delay = float(sys.argv[1]); n = int(sys.argv[2]); miss = 0
for i in range(n):
    d = 150 + i % 50
    os.environ['ROS_DOMAIN_ID'] = str(d)
    if delay < 0:
        p = RosProbe(d); time.sleep(-delay)
    g = Graph(['state_publisher', 'camera_ingest'], quiet=True, overrides=[('state_publisher','use_sim_time:=false'),('camera_ingest','use_sim_time:=false')]).start()
    if delay >= 0:
        time.sleep(delay); p = RosProbe(d)
    ok = p.spin(10, lambda: {'state_publisher','camera_ingest'} <= {x for x, _ in p.node.get_node_names_and_namespaces()})
    names = {x for x, _ in p.node.get_node_names_and_namespaces()}
    if not ok: miss += 1; print('miss', i, names, flush=True)
    p.close(); g.stop()
print('delay', delay, 'misses', miss, 'of', n)
