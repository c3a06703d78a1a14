#!/usr/bin/env python3
"""Topic inspection on rclpy, for machines without the `ros2` command.

  launch_scripts/topic list [-t]           topics (with types)
  launch_scripts/topic info TOPIC          type, publishers and subscribers with their nodes
  launch_scripts/topic echo TOPIC [-n N]   print messages (big arrays shortened)
  launch_scripts/topic hz TOPIC [-w S]     measured rate over S seconds
  launch_scripts/topic nodes               node names

Equivalent with a full ROS 2 install: `ros2 topic list -t`, `ros2 topic info -v`, `ros2 topic echo`,
`ros2 topic hz`, `ros2 node list`. Uses the environment's ROS_DOMAIN_ID.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import time


def msg_class(type_name: str):
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def short(msg, depth=0):
    if hasattr(msg, "get_fields_and_field_types"):
        pad = "  " * depth
        out = []
        for f in msg.get_fields_and_field_types():
            v = getattr(msg, f)
            if hasattr(v, "get_fields_and_field_types"):
                out.append(f"{pad}{f}:\n{short(v, depth + 1)}")
            else:
                if hasattr(v, "__len__") and not isinstance(v, str) and len(v) > 16:
                    v = f"<{len(v)} values: {list(v[:8])} ...>"
                elif isinstance(v, (list, tuple)) and v and hasattr(v[0], "get_fields_and_field_types"):
                    v = "[" + ", ".join("{" + short(x).replace("\n", "; ") + "}" for x in v) + "]"
                out.append(f"{pad}{f}: {v}")
        return "\n".join(out)
    return str(msg)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("list"); p.add_argument("-t", "--show-types", action="store_true")
    sub.add_parser("nodes")
    p = sub.add_parser("info"); p.add_argument("topic")
    p = sub.add_parser("echo"); p.add_argument("topic"); p.add_argument("-n", type=int, default=0)
    p.add_argument("--timeout", type=float, default=10.0, help="give up after S seconds without a message")
    p = sub.add_parser("hz"); p.add_argument("topic"); p.add_argument("-w", "--window", type=float, default=5.0)
    p.add_argument("--discovery", type=float, default=1.5, help="seconds to wait for discovery")
    a = ap.parse_args(argv)

    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    rclpy.init()
    node = rclpy.create_node(f"pincer_topic_{int(time.time() * 1000) % 100000}")
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < getattr(a, "discovery", 1.5):
            rclpy.spin_once(node, timeout_sec=0.1)
        topics = dict(node.get_topic_names_and_types())
        if a.cmd == "list":
            for t in sorted(topics):
                print(f"{t} [{', '.join(topics[t])}]" if a.show_types else t)
            return 0
        if a.cmd == "nodes":
            for n, ns in sorted(node.get_node_names_and_namespaces()):
                if not n.startswith("pincer_topic_"):
                    print(f"{ns.rstrip('/')}/{n}")
            return 0
        if a.topic not in topics:
            print(f"topic {a.topic} not found (see: topic list)", file=sys.stderr)
            return 1
        ty = topics[a.topic][0]
        if a.cmd == "info":
            print(f"Type: {ty}")
            for label, infos in (("Publisher", node.get_publishers_info_by_topic(a.topic)),
                                 ("Subscription", node.get_subscriptions_info_by_topic(a.topic))):
                print(f"{label} count: {len(infos)}")
                for i in infos:
                    print(f"  node {i.node_namespace.rstrip('/')}/{i.node_name}  reliability {i.qos_profile.reliability.name}")
            return 0
        cls = msg_class(ty)
        got = []
        node.create_subscription(cls, a.topic, lambda m: got.append((time.monotonic(), m)), qos_profile_sensor_data)
        if a.cmd == "echo":
            shown, last = 0, time.monotonic()
            while rclpy.ok():
                rclpy.spin_once(node, timeout_sec=0.1)
                while got:
                    last = time.monotonic()
                    print(short(got.pop(0)[1]) + "\n---", flush=True)
                    shown += 1
                    if a.n and shown >= a.n:
                        return 0
                if time.monotonic() - last > a.timeout:
                    print(f"no message on {a.topic} for {a.timeout:.0f} s", file=sys.stderr)
                    return 1
        if a.cmd == "hz":
            t0 = time.monotonic()
            while time.monotonic() - t0 < a.window:
                rclpy.spin_once(node, timeout_sec=0.05)
            if len(got) < 2:
                print(f"{a.topic}: {len(got)} messages in {a.window:.1f} s")
                return 1
            span = got[-1][0] - got[0][0]
            print(f"{a.topic}: average rate {(len(got) - 1) / span:.2f} Hz over {len(got)} messages")
            return 0
    except KeyboardInterrupt:
        return 0
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
