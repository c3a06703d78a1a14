#!/usr/bin/env python3
"""ROS 2 inspection on rclpy for machines without the `ros2` command (ros2cli cannot be installed from
the wheels this setup uses). Verbs and output follow ros2cli; messages are YAML.

  launch_scripts/ros2 topic list [-t] | info TOPIC [-v] | echo TOPIC [--once|-n N] | hz TOPIC [-w S]
                      | pub TOPIC TYPE YAML [--once|-t TIMES] [-r HZ]
  launch_scripts/ros2 node list | info NODE
  launch_scripts/ros2 param list NODE | get NODE NAME | set NODE NAME VALUE | describe NODE NAME... | dump NODE
  launch_scripts/ros2 service list [-t] | call SERVICE TYPE [YAML]
  launch_scripts/ros2 action list [-t] | info ACTION | send_goal ACTION TYPE [YAML] [--feedback]
  launch_scripts/ros2 interface list [-m|-s|-a] | packages | package PKG | show TYPE
  launch_scripts/ros2 bag ...                  (hands over to pincer_bag: record, info, play, reindex)

TYPE is like pincer_msgs/action/Trial or geometry_msgs/msg/Pose2D; YAML is a flow mapping of the fields,
e.g. "{trial_id: t1, grasp_source: tool_id}". Uses the environment's ROS_DOMAIN_ID. Exit status 1 (with
the reason on stderr) when a name is not found, a goal is rejected, or nothing answers in time. Verbs that
show the whole graph (list, info, topic pub) first wait 3 s for discovery (--discovery S); verbs that name
their node, topic, service or action wait only until it appears.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys
import time

# rosidl's generated setters check a field's type and range only with this set (read when a message module is
# imported); without it a wrong value reaches the C conversion, which aborts the process on an assertion
os.environ["ROS_PYTHON_CHECK_FIELDS"] = "1"

import yaml

OWN_PREFIX = "pincer_ros2_"


class CliError(Exception):
    pass


def interface(type_name: str):
    """The Python class of `pkg/kind/Name` (kind msg, srv or action); `pkg/Name` means a message."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3:
        raise CliError(f"'{type_name}' is not a type name like pkg/msg/Name")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError):
        raise CliError(f"unknown type {type_name}")


def to_plain(msg):
    """A message as plain Python values (dicts, lists, numbers, strings), field order kept."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: to_plain(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, (bytes, bytearray)):
        return list(msg)
    if hasattr(msg, "tolist"):
        return msg.tolist()
    if isinstance(msg, (list, tuple)):
        return [to_plain(x) for x in msg]
    return msg


def to_yaml(msg, max_items=64):
    """YAML like ros2cli's echo (arrays longer than `max_items` shortened, as with --truncate-length)."""
    def cut(v):
        if isinstance(v, dict):
            return {k: cut(x) for k, x in v.items()}
        if isinstance(v, list):
            if max_items and len(v) > max_items:
                return [cut(x) for x in v[:max_items]] + ["..."]
            return [cut(x) for x in v]
        return v
    return yaml.safe_dump(cut(to_plain(msg)), sort_keys=False, default_flow_style=False, allow_unicode=True).rstrip()


def fill(msg, values, path=""):
    """Sets the fields of `msg` from a mapping (nested messages from nested mappings); unknown names and
    values of the wrong kind are errors that name the field."""
    if values is None:
        return msg
    if not isinstance(values, dict):
        raise CliError(f"{path or 'the message'}: expected a mapping of fields, got {values!r}")
    fields = msg.get_fields_and_field_types()
    for k, v in values.items():
        where = f"{path}.{k}" if path else k
        if k not in fields:
            raise CliError(f"unknown field '{where}' (fields: {', '.join(fields)})")
        cur = getattr(msg, k)
        try:
            if hasattr(cur, "get_fields_and_field_types"):
                fill(cur, v, where)
            elif isinstance(v, list) and fields[k].startswith("sequence<") and "/" in fields[k]:
                inner = fields[k][len("sequence<"):].rstrip(">").split(",")[0]
                pkg, name = inner.split("/")
                cls = interface(f"{pkg}/msg/{name}")
                setattr(msg, k, [fill(cls(), x, f"{where}[{i}]") for i, x in enumerate(v)])
            elif isinstance(cur, float) and isinstance(v, int):
                setattr(msg, k, float(v))
            else:
                setattr(msg, k, v)
        except (TypeError, ValueError, AssertionError) as e:
            raise CliError(f"field '{where}' ({fields[k]}): {e}")
    return msg


def parse_yaml(text):
    try:
        return yaml.safe_load(text) if text else {}
    except yaml.YAMLError as e:
        raise CliError(f"not valid YAML: {e}")


class Cli:
    def __init__(self, discovery: float):
        import rclpy
        self.rclpy = rclpy
        rclpy.init(args=[])  # the command line is this tool's, not ROS arguments
        self.node = rclpy.create_node(f"{OWN_PREFIX}{os.getpid()}")
        self.spin(discovery)

    def spin(self, seconds, until=None):
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
            if until is not None and until():
                return True
        return False

    def close(self):
        self.node.destroy_node()
        if self.rclpy.ok():
            self.rclpy.shutdown()

    # --- graph ---------------------------------------------------------------------------------
    def nodes(self):
        return sorted(f"{ns.rstrip('/')}/{n}" for n, ns in self.node.get_node_names_and_namespaces() if not n.startswith(OWN_PREFIX))

    def find_node(self, name, wait=10.0):
        """The node's full name; discovery may take longer than the first wait, so look again for `wait` s."""
        full = name if name.startswith("/") else f"/{name}"
        if full not in self.nodes() and not self.spin(wait, lambda: full in self.nodes()):
            raise CliError(f"node {full} not found (see: node list)")
        return full

    def find_topic(self, name, wait=10.0):
        """The topic's types, looking again for `wait` s while discovery goes on."""
        if name not in self.topics() and not self.spin(wait, lambda: name in self.topics()):
            raise CliError(f"topic {name} not found (see: topic list)")
        return self.topics()[name]

    def topics(self):
        return dict(self.node.get_topic_names_and_types())

    def services(self):
        return dict(self.node.get_service_names_and_types())

    def actions(self):
        from rclpy.action import get_action_names_and_types
        return dict(get_action_names_and_types(self.node))

    def call(self, srv_type, name, request, timeout=10.0):
        cli = self.node.create_client(srv_type, name)
        try:
            if not cli.wait_for_service(timeout_sec=timeout):
                raise CliError(f"service {name} is not available")
            fut = cli.call_async(request)
            if not self.spin(timeout, fut.done):
                raise CliError(f"no response from {name} within {timeout:.0f} s")
            return fut.result()
        finally:
            self.node.destroy_client(cli)


# --- verbs -------------------------------------------------------------------------------------
def topic_verb(c: Cli, a):
    topics = c.topics()
    if a.verb == "list":
        for t in sorted(topics):
            print(f"{t} [{', '.join(topics[t])}]" if a.show_types else t)
        return 0
    if a.verb == "pub":
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        cls = interface(a.type)
        msg = fill(cls(), parse_yaml(a.values))
        pub = c.node.create_publisher(cls, a.topic, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        times = 1 if a.once else a.times
        # wait for the subscribers already there to match, so a single message is not lost
        c.spin(5.0, lambda: pub.get_subscription_count() > 0)
        sent = 0
        print(f"publisher: beginning loop\npublishing #1: {type(msg).__name__}")
        while times == 0 or sent < times:
            pub.publish(msg)
            sent += 1
            if times and sent >= times:
                break
            c.spin(1.0 / a.rate)
        c.spin(0.5)  # let reliable delivery finish
        return 0
    types = c.find_topic(a.topic, wait=min(10.0, getattr(a, "timeout", 10.0)))
    if a.verb == "info":
        # as ros2cli: counts, and with -v every endpoint with its QoS (rclpy's TopicEndpointInfo text)
        end = "\n\n" if a.verbose else "\n"
        print(f"Type: {types[0] if len(types) == 1 else types}", end=end)
        for label, infos in (("Publisher", c.node.get_publishers_info_by_topic(a.topic)),
                             ("Subscription", c.node.get_subscriptions_info_by_topic(a.topic))):
            infos = [i for i in infos if not i.node_name.startswith(OWN_PREFIX)]
            print(f"{label} count: {len(infos)}", end=end)
            if a.verbose:
                for i in infos:
                    print(f"{i}", end=end)
        return 0
    if len(types) > 1:
        raise CliError(f"cannot {a.verb} topic '{a.topic}', as it contains more than one type: [{', '.join(types)}]")
    ty = types[0]
    from pincer_sim.qos import topic_qos
    got = []
    qos = topic_qos(c.node, a.topic)
    c.node.create_subscription(interface(ty), a.topic, lambda m: got.append((time.monotonic(), m)), qos)
    if a.verb == "echo":
        want = 1 if a.once else a.n
        shown, last = 0, time.monotonic()
        while True:
            c.spin(0.1)
            while got:
                last = time.monotonic()
                print(to_yaml(got.pop(0)[1], a.truncate) + "\n---", flush=True)
                shown += 1
                if want and shown >= want:
                    return 0
            if time.monotonic() - last > a.timeout:
                raise CliError(f"no message on {a.topic} for {a.timeout:.0f} s")
    if a.verb == "hz":
        c.spin(a.window)
        if len(got) < 2:
            raise CliError(f"{a.topic}: {len(got)} messages in {a.window:.1f} s")
        # ros2cli's report: the mean rate from the intervals between arrivals, their extremes and spread
        gaps = [b[0] - a_[0] for a_, b in zip(got, got[1:])]
        mean = sum(gaps) / len(gaps)
        std = (sum((g - mean) ** 2 for g in gaps) / len(gaps)) ** 0.5
        print(f"average rate: {1.0 / mean:.3f}\n\tmin: {min(gaps):.3f}s max: {max(gaps):.3f}s std dev: {std:.5f}s window: {len(got)}")
        return 0


def node_verb(c: Cli, a):
    if a.verb == "list":
        print("\n".join(c.nodes()))
        return 0
    full = c.find_node(a.node)
    ns, name = full.rsplit("/", 1)
    ns = ns or "/"
    print(full)
    for label, items in (("Subscribers", c.node.get_subscriber_names_and_types_by_node(name, ns)),
                         ("Publishers", c.node.get_publisher_names_and_types_by_node(name, ns)),
                         ("Service Servers", c.node.get_service_names_and_types_by_node(name, ns))):
        print(f"  {label}:")
        for t, types in sorted(items):
            print(f"    {t}: {', '.join(types)}")
    from rclpy.action.graph import get_action_server_names_and_types_by_node, get_action_client_names_and_types_by_node
    for label, fn in (("Action Servers", get_action_server_names_and_types_by_node), ("Action Clients", get_action_client_names_and_types_by_node)):
        print(f"  {label}:")
        for t, types in sorted(fn(c.node, name, ns)):
            print(f"    {t}: {', '.join(types)}")
    return 0


def param_value(v):
    """rcl_interfaces ParameterValue -> Python value."""
    from rcl_interfaces.msg import ParameterType as T
    return {T.PARAMETER_BOOL: lambda: v.bool_value, T.PARAMETER_INTEGER: lambda: v.integer_value,
            T.PARAMETER_DOUBLE: lambda: v.double_value, T.PARAMETER_STRING: lambda: v.string_value,
            T.PARAMETER_BYTE_ARRAY: lambda: list(v.byte_array_value), T.PARAMETER_BOOL_ARRAY: lambda: list(v.bool_array_value),
            T.PARAMETER_INTEGER_ARRAY: lambda: list(v.integer_array_value), T.PARAMETER_DOUBLE_ARRAY: lambda: list(v.double_array_value),
            T.PARAMETER_STRING_ARRAY: lambda: list(v.string_array_value)}.get(v.type, lambda: None)()


def to_param_value(x):
    from rcl_interfaces.msg import ParameterType as T, ParameterValue
    v = ParameterValue()
    if isinstance(x, bool):
        v.type, v.bool_value = T.PARAMETER_BOOL, x
    elif isinstance(x, int):
        v.type, v.integer_value = T.PARAMETER_INTEGER, x
    elif isinstance(x, float):
        v.type, v.double_value = T.PARAMETER_DOUBLE, x
    elif isinstance(x, str):
        v.type, v.string_value = T.PARAMETER_STRING, x
    elif isinstance(x, list) and all(isinstance(i, bool) for i in x) and x:
        v.type, v.bool_array_value = T.PARAMETER_BOOL_ARRAY, x
    elif isinstance(x, list) and all(isinstance(i, int) and not isinstance(i, bool) for i in x) and x:
        v.type, v.integer_array_value = T.PARAMETER_INTEGER_ARRAY, x
    elif isinstance(x, list) and all(isinstance(i, (int, float)) for i in x) and x:
        v.type, v.double_array_value = T.PARAMETER_DOUBLE_ARRAY, [float(i) for i in x]
    elif isinstance(x, list) and all(isinstance(i, str) for i in x):
        v.type, v.string_array_value = T.PARAMETER_STRING_ARRAY, x
    else:
        raise CliError(f"cannot make a parameter value of {x!r}")
    return v


def param_verb(c: Cli, a):
    from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
    from rcl_interfaces.msg import Parameter
    full = c.find_node(a.node)
    try:
        names = sorted(c.call(ListParameters, f"{full}/list_parameters", ListParameters.Request()).result.names)
    except CliError as e:
        raise CliError(f"{e}: a Rust node's reply larger than one datagram (about 1.2 kB of parameter names) does not "
                       "reach rclpy (docs/graph.md, 'Action results'); `param get NODE NAME` still works")
    if a.verb == "list":
        print(f"{full}:")
        for n in names:
            print(f"  {n}")
        return 0
    if a.verb in ("get", "dump"):
        want = [a.name] if a.verb == "get" else names
        if a.verb == "get" and a.name not in names:
            raise CliError(f"parameter '{a.name}' not declared on {full}")
        # a few at a time: a reply over one datagram would not arrive (docs/graph.md, "Action results")
        got = {}
        for i in range(0, len(want), 8):
            chunk = want[i:i + 8]
            values = c.call(GetParameters, f"{full}/get_parameters", GetParameters.Request(names=chunk)).values
            got.update({n: param_value(v) for n, v in zip(chunk, values)})
        if a.verb == "get":
            v = got[a.name]
            kind = {bool: "Boolean", int: "Integer", float: "Double", str: "String", list: "Array"}.get(type(v), "")
            print(f"{kind} value is: {v}")
        else:
            print(yaml.safe_dump({full: {"ros__parameters": got}}, sort_keys=False).rstrip())
        return 0
    if a.verb == "describe":
        from rcl_interfaces.srv import DescribeParameters
        unknown = [n for n in a.names if n not in names]
        if unknown:
            raise CliError(f"parameter{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} not declared on {full}")
        got = []
        for i in range(0, len(a.names), 4):  # a few at a time, as `get` (descriptions make a longer reply than values)
            got += c.call(DescribeParameters, f"{full}/describe_parameters", DescribeParameters.Request(names=a.names[i:i + 4])).descriptors
        print("\n".join(describe(d) for d in got))
        return 0
    if a.verb == "set":
        value = parse_yaml(a.value)
        if isinstance(value, str):
            try:
                value = float(value)  # YAML 1.1 reads 1.0e9 (no sign in the exponent) as a string; ros2cli does not
            except ValueError:
                pass
        req = SetParameters.Request(parameters=[Parameter(name=a.name, value=to_param_value(value))])
        r = c.call(SetParameters, f"{full}/set_parameters", req).results[0]
        if not r.successful:
            raise CliError(f"Setting parameter failed: {r.reason}")
        print("Set parameter successful")
        return 0


TYPE_NAMES = {1: "boolean", 2: "integer", 3: "double", 4: "string", 5: "byte array", 6: "boolean array",
              7: "integer array", 8: "double array", 9: "string array"}


def describe(d):
    """An rcl_interfaces ParameterDescriptor as ros2cli's `param describe` prints it."""
    out = [f"Parameter name: {d.name}", f"  Type: {TYPE_NAMES.get(d.type, 'not set')}"]
    if d.description:
        out.append(f"  Description: {d.description}")
    ranges = [(r, "Min value", "Max value", "Step") for r in list(d.integer_range) + list(d.floating_point_range)]
    if d.read_only or d.dynamic_typing or d.additional_constraints or ranges:
        out.append("  Constraints:")
        if d.read_only:
            out.append("    Read only: true")
        if d.dynamic_typing:
            out.append("    Dynamic typing: true")
        if d.additional_constraints:
            out.append(f"    {d.additional_constraints}")
        for r, lo, hi, st in ranges:
            out += [f"    {lo}: {r.from_value}", f"    {hi}: {r.to_value}", f"    {st}: {r.step}"]
    return "\n".join(out)


def service_verb(c: Cli, a):
    services = c.services()
    if a.verb == "list":
        for s in sorted(services):
            print(f"{s} [{', '.join(services[s])}]" if a.show_types else s)
        return 0
    cls = interface(a.type)
    req = fill(cls.Request(), parse_yaml(a.values))
    print(f"requester: making request: {type(req).__name__}")
    r = c.call(cls, a.service, req, timeout=a.timeout)
    print("response:\n" + to_yaml(r, a.truncate))
    return 0


def action_verb(c: Cli, a):
    actions = c.actions()
    if a.verb == "list":
        for n in sorted(actions):
            print(f"{n} [{', '.join(actions[n])}]" if a.show_types else n)
        return 0
    if a.verb == "info":
        if a.action not in actions:
            raise CliError(f"action {a.action} not found (see: action list)")
        from rclpy.action.graph import get_action_server_names_and_types_by_node, get_action_client_names_and_types_by_node
        servers, clients = [], []
        for full in c.nodes():
            ns, name = full.rsplit("/", 1)
            if any(n == a.action for n, _ in get_action_server_names_and_types_by_node(c.node, name, ns or "/")):
                servers.append(full)
            if any(n == a.action for n, _ in get_action_client_names_and_types_by_node(c.node, name, ns or "/")):
                clients.append(full)
        print(f"Action: {a.action}\nAction clients: {len(clients)}")
        for n in clients:
            print(f"    {n}")
        print(f"Action servers: {len(servers)}")
        for n in servers:
            print(f"    {n}")
        return 0
    from rclpy.action import ActionClient
    from action_msgs.msg import GoalStatus
    cls = interface(a.type)
    goal = fill(cls.Goal(), parse_yaml(a.values))
    client = ActionClient(c.node, cls, a.action)
    if not c.spin(a.timeout, client.server_is_ready):
        raise CliError(f"no server for the action {a.action}")
    # the goal services can be matched before the feedback and status topics: wait for those writers too, so
    # the first feedback is not lost
    c.spin(a.timeout, lambda: all(c.node.count_publishers(f"{a.action}/_action/{t}") > 0 for t in ("feedback", "status")))
    print(f"Waiting for an action server to become available...\nSending goal:\n{to_yaml(goal, a.truncate)}\n")
    fb = (lambda m: print(f"Feedback:\n{to_yaml(m.feedback, a.truncate)}\n", flush=True)) if a.feedback else None
    send = client.send_goal_async(goal, feedback_callback=fb)
    if not c.spin(a.timeout, send.done):
        raise CliError("the goal was not answered")
    gh = send.result()
    if not gh.accepted:
        raise CliError("Goal was rejected.")
    print(f"Goal accepted with ID: {bytes(gh.goal_id.uuid).hex()}\n")
    res = gh.get_result_async()
    try:
        if not c.spin(a.result_timeout, res.done):
            gh.cancel_goal_async()
            c.spin(10.0, res.done)
            raise CliError(f"no result within {a.result_timeout:.0f} s (goal cancelled)")
    except KeyboardInterrupt:
        print("Canceling goal...")
        gh.cancel_goal_async()
        c.spin(30.0, res.done)
        if not res.done():
            return 1
    r = res.result()
    print(f"Result:\n{to_yaml(r.result, a.truncate)}\n")
    name = {GoalStatus.STATUS_SUCCEEDED: "SUCCEEDED", GoalStatus.STATUS_ABORTED: "ABORTED", GoalStatus.STATUS_CANCELED: "CANCELED"}
    print(f"Goal finished with status: {name.get(r.status, r.status)}")
    return 0


def parser():
    ap = argparse.ArgumentParser(prog="ros2", description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--discovery", type=float, default=None,
                    help="seconds to wait for discovery first (default: 3 for verbs that list or describe the whole graph "
                         "-- list, info, topic pub -- and 0 for verbs that name their target, which wait until it appears)")
    cmd = ap.add_subparsers(dest="cmd", required=True)
    trunc = dict(type=int, default=64, help="show at most N items of an array (0: all; default 64)")

    t = cmd.add_parser("topic", help="topics").add_subparsers(dest="verb", required=True)
    p = t.add_parser("list"); p.add_argument("-t", "--show-types", action="store_true")
    p = t.add_parser("info"); p.add_argument("topic"); p.add_argument("-v", "--verbose", action="store_true",
                                                                      help="every publisher and subscription with its QoS")
    p = t.add_parser("echo"); p.add_argument("topic"); p.add_argument("-n", type=int, default=0, help="stop after N messages")
    p.add_argument("--once", action="store_true"); p.add_argument("--timeout", type=float, default=10.0,
                                                                     help="give up after S seconds without a message")
    p.add_argument("--truncate-length", dest="truncate", **trunc)
    p = t.add_parser("hz"); p.add_argument("topic"); p.add_argument("-w", "--window", type=float, default=5.0, help="seconds to measure, then one report (ros2cli reports every second until Ctrl-C; its -w counts messages)")
    p = t.add_parser("pub"); p.add_argument("topic"); p.add_argument("type"); p.add_argument("values", nargs="?", default="")
    p.add_argument("--once", action="store_true"); p.add_argument("-t", "--times", type=int, default=0, help="publish N times (0: until Ctrl-C)")
    p.add_argument("-r", "--rate", type=float, default=1.0, help="Hz (default 1)")

    n = cmd.add_parser("node", help="nodes").add_subparsers(dest="verb", required=True)
    n.add_parser("list")
    p = n.add_parser("info"); p.add_argument("node")

    q = cmd.add_parser("param", help="parameters").add_subparsers(dest="verb", required=True)
    p = q.add_parser("list"); p.add_argument("node")
    p = q.add_parser("get"); p.add_argument("node"); p.add_argument("name")
    p = q.add_parser("set"); p.add_argument("node"); p.add_argument("name"); p.add_argument("value", help="YAML value, e.g. 0.5, true, [1, 2]")
    p = q.add_parser("describe"); p.add_argument("node"); p.add_argument("names", nargs="+", metavar="name")
    p = q.add_parser("dump"); p.add_argument("node")

    s = cmd.add_parser("service", help="services").add_subparsers(dest="verb", required=True)
    p = s.add_parser("list"); p.add_argument("-t", "--show-types", action="store_true")
    p = s.add_parser("call"); p.add_argument("service"); p.add_argument("type"); p.add_argument("values", nargs="?", default="")
    p.add_argument("--timeout", type=float, default=60.0); p.add_argument("--truncate-length", dest="truncate", **trunc)

    x = cmd.add_parser("action", help="actions").add_subparsers(dest="verb", required=True)
    p = x.add_parser("list"); p.add_argument("-t", "--show-types", action="store_true")
    p = x.add_parser("info"); p.add_argument("action")
    p = x.add_parser("send_goal"); p.add_argument("action"); p.add_argument("type"); p.add_argument("values", nargs="?", default="")
    p.add_argument("-f", "--feedback", action="store_true", help="print each feedback message")
    p.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for the server and its answer")
    p.add_argument("--result-timeout", type=float, default=600.0, help="seconds to wait for the result (then cancel)")
    p.add_argument("--truncate-length", dest="truncate", **trunc)

    i = cmd.add_parser("interface", help="message, service and action definitions (no graph needed)").add_subparsers(dest="verb", required=True)
    p = i.add_parser("list"); g = p.add_mutually_exclusive_group()
    g.add_argument("-m", "--only-msgs", action="store_true"); g.add_argument("-s", "--only-srvs", action="store_true")
    g.add_argument("-a", "--only-actions", action="store_true")
    i.add_parser("packages")
    p = i.add_parser("package"); p.add_argument("package")
    p = i.add_parser("show"); p.add_argument("type", help="e.g. pincer_msgs/action/Trial or geometry_msgs/msg/Pose")
    p.add_argument("--no-comments", action="store_true", help="leave the comments and blank lines out")

    cmd.add_parser("bag", help="bags: hands over to pincer_bag (record, info, play, reindex)", add_help=False)
    return ap


# verbs whose output is the whole graph (or every endpoint of a name) as far as discovery has got: they wait a
# settled discovery period first; the others name their target and wait (bounded) until that target appears
WHOLE_GRAPH_VERBS = {("topic", "list"), ("topic", "info"), ("topic", "pub"), ("node", "list"), ("node", "info"),
                     ("service", "list"), ("action", "list"), ("action", "info")}


def discovery_wait(a) -> float:
    if a.discovery is not None:
        return a.discovery
    return 3.0 if (a.cmd, a.verb) in WHOLE_GRAPH_VERBS else 0.0


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["bag"]:
        target = os.environ.get("CARGO_TARGET_DIR", os.path.expanduser("~/.cache/pincer/target"))
        exe = os.path.join(target, "release", "pincer_bag")
        if not os.path.exists(exe):
            print(f"pincer_bag is not built ({exe}): run launch_scripts/setup", file=sys.stderr)
            return 1
        os.execv(exe, [exe] + argv[1:])
    import signal
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `... | head` ends the command quietly, as ros2cli
    a = parser().parse_args(argv)
    if a.cmd == "interface":
        import pincer_interfaces
        try:
            return pincer_interfaces.verb(a)
        except pincer_interfaces.InterfaceError as e:
            print(str(e), file=sys.stderr)
            return 1
    c = None
    try:
        c = Cli(discovery_wait(a))
        return {"topic": topic_verb, "node": node_verb, "param": param_verb, "service": service_verb, "action": action_verb}[a.cmd](c, a)
    except CliError as e:
        print(str(e), file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    finally:
        if c:
            c.close()


if __name__ == "__main__":
    sys.exit(main())
