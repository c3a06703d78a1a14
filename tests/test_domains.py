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


def test_a_domain_with_a_participant_is_never_claimed_and_a_graph_is_refused_there(tmp_path):
    """launch_scripts/pincer_domain.py against a real RustDDS participant: the domain it listens in reads as in use,
    `claim` passes it by, and `trial_runner --graph` given that domain stops with the reason before it starts a
    simulator. Once the node ends, the domain is free again."""
    import os
    import subprocess
    import sys
    import pincer_domain
    from conftest import ROOT
    with pincer_domain.claim() as lease:  # a free domain, released: only the participant below makes it busy
        d = lease.id
    assert not pincer_domain.in_use(d)
    g = None
    try:
        os.environ["ROS_DOMAIN_ID"] = str(d)
        g = start_graph(["state_publisher"], overrides=[("state_publisher", "use_sim_time:=false")])
        assert pincer_domain.in_use(d)
        with pincer_domain.claim(first=d) as other:
            assert other.id != d
        r = subprocess.run([sys.executable, os.path.join(ROOT, "launch_scripts", "trial_runner.py"), "--graph", "--objects", "box",
                            "--out", str(tmp_path)], capture_output=True, text=True, timeout=60, env=dict(os.environ, ROS_DOMAIN_ID=str(d)))
        assert r.returncode != 0 and f"ROS_DOMAIN_ID {d} already has DDS participants" in r.stderr, (r.returncode, r.stderr[-2000:])
        assert "Traceback" not in r.stderr and not (tmp_path / "logs").exists(), r.stderr[-2000:]
    finally:
        os.environ.pop("ROS_DOMAIN_ID", None)
        if g:
            g.stop()
    assert not pincer_domain.in_use(d)


def test_tools_that_claim_at_once_get_different_domains():
    """Four processes claim from the same first domain at the same moment; each gets its own, and a domain is
    free for the next claim once its holder has ended (the kernel drops the lease)."""
    import os
    import subprocess
    import sys
    import pincer_domain
    from conftest import ROOT
    first = fresh_domain() + 1  # beside this session's own domains, which it holds
    code = (f"import sys; sys.path.insert(0, {os.path.join(ROOT, 'launch_scripts')!r}); import pincer_domain; "
            f"l = pincer_domain.claim(first={first}); print(l.id, flush=True); sys.stdin.read()")
    ps = [subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True) for _ in range(4)]
    try:
        ids = [int(p.stdout.readline()) for p in ps]
        assert len(set(ids)) == 4, ids
    finally:
        for p in ps:
            p.stdin.close()
            p.wait(timeout=10)
    held = set(ids)
    with pincer_domain.claim(first=min(held)) as again:
        assert again.id == min(held), (again.id, ids)
