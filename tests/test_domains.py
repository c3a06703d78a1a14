"""Two graphs up at once in different ROS_DOMAIN_IDs: each sees only itself."""

from conftest import RosProbe, fresh_domain, start_graph


def test_two_graphs_isolated_by_domain(monkeypatch):
    from tf2_msgs.msg import TFMessage
    from rclpy.qos import QoSProfile, DurabilityPolicy, ReliabilityPolicy
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    graphs, probes = [], []
    try:
        seen = {}
        for k, z in enumerate((0.93, 1.50)):
            d = fresh_domain()
            monkeypatch.setenv("ROS_DOMAIN_ID", str(d))
            p = RosProbe(d)  # its participant joins at first use, after the graph is up (conftest)
            probes.append(p)
            graphs.append(start_graph(["state_publisher"], overrides=[("state_publisher", f"base_xyz:=[0.0, 0.0, {z}]"),
                                                                     ("state_publisher", "use_sim_time:=false")]))
            seen[k] = []
            p.node.create_subscription(TFMessage, "/tf_static", lambda m, k=k: seen[k].extend(
                t.transform.translation.z for t in m.transforms if t.child_frame_id == "base"), latched)
        for k, p in enumerate(probes):
            p.spin(15, lambda: seen[k])
            p.spin(2.0)
        assert seen[0] == [0.93] and seen[1] == [1.50], seen
        for p in probes:
            names = [n for n, _ in p.node.get_node_names_and_namespaces() if n == "state_publisher"]
            assert names == ["state_publisher"], names
    finally:
        for p in probes:
            p.close()
        for g in graphs:
            g.stop()
