"""launch_scripts/ros2, the inspection CLI, against the running graph over DDS: every verb, run-time
parameters that change the contour node's output and grasp_exec's next trial, read-only ones refused, and a
trial started with `action send_goal`."""
import json
import os
import subprocess
import sys

import pytest
import yaml

from conftest import ROOT, action_result, fresh_domain, start_graph

pytestmark = pytest.mark.timeout(600)
CLI = os.path.join(ROOT, "launch_scripts", "ros2")
GRAPH = ["sim_bridge", "state_publisher", "camera_ingest", "contour", "grasp_point", "motion", "approach", "grasp_exec"]


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("cli"))
    old = os.environ.get("ROS_DOMAIN_ID")
    os.environ["ROS_DOMAIN_ID"] = str(fresh_domain())
    g = start_graph(GRAPH, overrides=[("grasp_exec", f"result_dir:={out}/results")], log_dir=os.path.join(out, "logs"))
    try:
        yield g
    finally:
        g.stop()
        if old is None:
            os.environ.pop("ROS_DOMAIN_ID", None)
        else:
            os.environ["ROS_DOMAIN_ID"] = old


def ros2(*args, ok=True, timeout=120):
    r = subprocess.run([CLI, *args], capture_output=True, text=True, timeout=timeout)
    if ok:
        assert r.returncode == 0, (args, r.stdout[-2000:], r.stderr[-2000:])
    return r


def status(topic="/pincer/object/observation"):
    doc = yaml.safe_load(ros2("topic", "echo", topic, "--once", "--truncate-length", "4").stdout.split("\n---")[0])
    return doc["status"]


def refused(node, name, value, why):
    """`param set` of `name` to `value` fails with `why` in its message."""
    r = ros2("param", "set", node, name, value, ok=False)
    assert r.returncode == 1 and why in r.stderr, (name, value, r.stderr)


def test_graph_verbs_list_and_describe_the_running_nodes(graph):
    for _ in range(3):  # discovery of every participant can take longer than the CLI's default 3 s
        nodes = ros2("node", "list").stdout.split()
        if "/sim_bridge" in nodes:
            break
    assert {"/contour", "/motion", "/grasp_exec", "/sim_bridge"} <= set(nodes), nodes
    topics = ros2("topic", "list", "-t").stdout
    assert "/pincer/object/observation [pincer_msgs/msg/ObjectObservation]" in topics, topics
    info = ros2("topic", "info", "/pincer/object/observation").stdout
    assert info.split("\n")[:2] == ["Type: pincer_msgs/msg/ObjectObservation", "Publisher count: 1"], info
    info = ros2("topic", "info", "-v", "/pincer/object/observation").stdout
    assert "Node name: contour" in info and "Endpoint type: PUBLISHER" in info and "Reliability: RELIABLE" in info, info
    # every node reads /clock as ROS 2 defines it: one type on the topic, so ros2cli can echo it
    info = ros2("topic", "info", "/clock").stdout
    assert info.startswith("Type: rosgraph_msgs/msg/Clock\n"), info
    clock = yaml.safe_load(ros2("topic", "echo", "/clock", "--once").stdout.split("\n---")[0])
    assert clock["clock"]["sec"] >= 0 and set(clock["clock"]) == {"sec", "nanosec"}, clock
    d = ros2("param", "describe", "/contour", "min_blob_area_px", "diagnostics_period_s").stdout
    assert d.split("Parameter name: ")[1:] == ["min_blob_area_px\n  Type: double\n  Description: blobs smaller than this are ignored, px\n",
                                               "diagnostics_period_s\n  Type: double\n  Description: period of the /diagnostics status, wall s "
                                               "(fixed at start-up)\n  Constraints:\n    Read only: true\n"], d
    d = ros2("param", "describe", "/grasp_exec", "max_attempts", "result_dir").stdout
    ma, rd = d.split("Parameter name: ")[1:]
    assert ma.startswith("max_attempts\n  Type: integer\n  Description: ") and "Read only" not in ma, d
    assert "  Description: " in rd and rd.endswith("Read only: true\n"), d
    r = ros2("param", "describe", "/contour", "no_such_parameter", ok=False)
    assert r.returncode == 1 and "not declared on /contour" in r.stderr, r.stderr
    hz = ros2("topic", "hz", "/pincer/camera/image", "-w", "3").stdout
    rate = float(hz.split("average rate:")[1].split()[0])
    assert 2.0 < rate < 12.0, hz  # 10 Hz of sim time at this machine's real-time factor
    assert "\tmin: " in hz and " std dev: " in hz and " window: " in hz, hz  # ros2cli's second line
    services = ros2("service", "list", "-t").stdout
    assert "/sim/reset [pincer_msgs/srv/ResetScene]" in services and "/contour/set_parameters" in services, services
    actions = ros2("action", "list", "-t").stdout.split("\n")
    assert {"/pincer/motion [pincer_msgs/action/Motion]", "/pincer/approach [pincer_msgs/action/Approach]",
            "/pincer/trial [pincer_msgs/action/Trial]"} <= set(actions), actions
    ai = ros2("action", "info", "/pincer/motion").stdout
    assert "Action servers: 1" in ai and "/motion" in ai and "/grasp_exec" in ai, ai
    ni = ros2("node", "info", "/grasp_exec").stdout
    assert "Action Servers:" in ni and "/pincer/trial: pincer_msgs/action/Trial" in ni, ni
    # a name that is not there: exit 1 with the reason
    r = ros2("topic", "echo", "/no/such/topic", ok=False)
    assert r.returncode == 1 and "not found" in r.stderr


def test_param_set_changes_contour_at_run_time_and_read_only_ones_say_so(graph):
    r = ros2("service", "call", "/sim/reset", "pincer_msgs/srv/ResetScene", "{seed: 3, object_type: box}")
    assert "success: true" in r.stdout, r.stdout
    assert "min_blob_area_px" in ros2("param", "list", "/contour").stdout
    assert ros2("param", "get", "/contour", "min_blob_area_px").stdout.strip() == "Double value is: 80.0"
    assert status() == 0  # STATUS_OK: the box is seen
    ros2("param", "set", "/contour", "min_blob_area_px", "1.0e9")
    assert ros2("param", "get", "/contour", "min_blob_area_px").stdout.strip() == "Double value is: 1000000000.0"
    # blobs under the new minimum are ignored: no object (give the change a frame or two)
    seen = [status() for _ in range(3)]
    assert seen[-1] == 2, seen  # STATUS_NO_OBJECT
    ros2("param", "set", "/contour", "min_blob_area_px", "80.0")
    assert [status() for _ in range(3)][-1] == 0
    # an invalid value is refused by the node's own check, a start-up setting as read-only, a wrong type as such
    refused("/contour", "model_alpha", "2.0", "model_alpha must be in (0, 1]")
    refused("/contour", "diagnostics_period_s", "2.0", "read-only")
    refused("/contour", "observation_topic", "/elsewhere", "undeclared")  # names are remapped, not set
    refused("/contour", "min_blob_area_px", "big", "Cannot change type")
    dump = yaml.safe_load(ros2("param", "dump", "/contour").stdout)
    assert dump["/contour"]["ros__parameters"]["min_blob_area_px"] == 80.0 and dump["/contour"]["ros__parameters"]["use_sim_time"]


def test_topic_pub_reaches_the_simulator(graph):
    ros2("service", "call", "/sim/reset", "pincer_msgs/srv/ResetScene", "{seed: 5, object_type: box}")
    before = yaml.safe_load(ros2("topic", "echo", "/sim/ground_truth/object_pose", "--once").stdout.split("\n---")[0])
    ros2("topic", "pub", "--once", "/sim/displace_object", "geometry_msgs/msg/Pose2D", "{x: 0.03, y: 0.0, theta: 0.0}")
    after = yaml.safe_load(ros2("topic", "echo", "/sim/ground_truth/object_pose", "--once").stdout.split("\n---")[0])
    dx = after["pose"]["position"]["x"] - before["pose"]["position"]["x"]
    assert abs(dx - 0.03) < 0.005, (before["pose"], after["pose"])
    r = ros2("topic", "pub", "--once", "/sim/displace_object", "geometry_msgs/msg/Pose2D", "{z: 1}", ok=False)
    assert r.returncode == 1 and "unknown field 'z'" in r.stderr
    # a value of the wrong type or range is refused naming the field (rosidl's C conversion would abort on it)
    r = ros2("service", "call", "/sim/reset", "pincer_msgs/srv/ResetScene", "{seed: abc}", ok=False)
    assert r.returncode == 1 and "field 'seed'" in r.stderr and "Assertion" not in r.stderr, r.stderr
    r = ros2("action", "send_goal", "/pincer/trial", "pincer_msgs/action/Trial", "{max_attempts: -3}", ok=False)
    assert r.returncode == 1 and "field 'max_attempts'" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_action_send_goal_starts_a_trial_with_feedback(graph):
    ros2("service", "call", "/sim/reset", "pincer_msgs/srv/ResetScene", "{seed: 1, object_type: none}")
    r = ros2("action", "send_goal", "--feedback", "/pincer/trial", "pincer_msgs/action/Trial", "{trial_id: cli_trial}", timeout=300)
    out = r.stdout
    assert "Goal accepted with ID" in out and "Feedback:" in out and "stage: check_reach" in out, out
    result = action_result(r.stdout)
    assert result["trial_id"] == "cli_trial" and result["reason"] == "no_object" and not result["success"], result
    assert "Goal finished with status: ABORTED" in out
    r = ros2("action", "send_goal", "/pincer/trial", "pincer_msgs/action/Trial", "{grasp_source: magic}", ok=False)
    assert r.returncode == 1 and "rejected" in r.stderr
    # the trial id names the record file in result_dir: one that would write elsewhere is rejected, nothing written
    out_dir = os.path.dirname(graph.log_dir)  # result_dir is out_dir/results
    assert os.path.isfile(os.path.join(out_dir, "results", "cli_trial.json"))
    r = ros2("action", "send_goal", "/pincer/trial", "pincer_msgs/action/Trial", "{trial_id: ../escaped_by_trial_id}", ok=False)
    assert r.returncode == 1 and "rejected" in r.stderr, r.stderr
    assert not os.path.exists(os.path.join(out_dir, "escaped_by_trial_id.json"))


def test_param_set_changes_grasp_exec_from_its_next_trial(graph):
    ros2("service", "call", "/sim/reset", "pincer_msgs/srv/ResetScene", "{seed: 1, object_type: none}")
    ros2("param", "set", "/grasp_exec", "no_object_frames", "7")
    assert ros2("param", "get", "/grasp_exec", "no_object_frames").stdout.strip() == "Integer value is: 7"
    try:
        r = ros2("action", "send_goal", "/pincer/trial", "pincer_msgs/action/Trial", "{trial_id: cli_params}", timeout=300)
        result = action_result(r.stdout)
        assert result["reason"] == "no_object" and "in 7 frames" in result["message"], result
    finally:
        ros2("param", "set", "/grasp_exec", "no_object_frames", "3")
    # refused: a start-up setting, one the struct's validation refuses, one only the grasp planner's check refuses
    refused("/grasp_exec", "urdf", "other.urdf", "read-only")
    refused("/grasp_exec", "max_attempts", "0", "max_attempts must be 1..20")
    refused("/grasp_exec", "friction_cone_deg", "90.0", "friction_cone_deg must be in (0, 90)")


def candidates_by(classifier, tries=4):
    """The classifier named by the next grasp candidates (a set applies from the next frame)."""
    for _ in range(tries):
        doc = yaml.safe_load(ros2("topic", "echo", "/pincer/grasp/candidates", "--once", "--truncate-length", "4").stdout.split("\n---")[0])
        if doc["classifier"] == classifier:
            return doc
    return doc


def test_param_set_switches_grasp_point_classifier_from_the_next_frame(graph):
    ros2("service", "call", "/sim/reset", "pincer_msgs/srv/ResetScene", "{seed: 3, object_type: box}")
    assert candidates_by("svm")["classifier"] == "svm"
    try:
        ros2("param", "set", "/grasp_point", "classifier", "lr")
        doc = candidates_by("lr")
        assert doc["classifier"] == "lr" and doc["patches"] > 0, doc  # the LR model loaded and scores the box
        ros2("param", "set", "/grasp_point", "consensus_k", "2")
        assert candidates_by("lr")["consensus_k"] == 2
    finally:
        ros2("param", "set", "/grasp_point", "classifier", "svm")
        ros2("param", "set", "/grasp_point", "consensus_k", "5")
    assert candidates_by("svm")["classifier"] == "svm"
    refused("/grasp_point", "classifier", "knn", "knn")
    refused("/grasp_point", "model_dir", "/tmp", "read-only")


def test_param_set_changes_the_approach_from_its_next_goal(graph):
    ros2("service", "call", "/sim/reset", "pincer_msgs/srv/ResetScene", "{seed: 3, object_type: box}")
    goal = ("action", "send_goal", "/pincer/approach", "pincer_msgs/action/Approach", "{use_marker: false}")
    ros2("param", "set", "/approach", "max_steps", "1")
    try:
        r = ros2(*goal, timeout=300)
        result = action_result(r.stdout)
        # the box starts off the image centre: one step cannot align it, and the budget of 1 ends the approach
        assert result["outcome"] == "budget" and result["steps"] == 1, result
    finally:
        ros2("param", "set", "/approach", "max_steps", "60")
    r = ros2(*goal, timeout=300)
    result = action_result(r.stdout)
    assert result["outcome"] == "aligned" and result["steps"] >= 1, result
    refused("/approach", "policy_dir", "/tmp", "read-only")
    refused("/approach", "step_m", "-0.01", "step_m")


def test_param_set_changes_motion_plans_from_its_next_goal(graph):
    ros2("service", "call", "/sim/reset", "pincer_msgs/srv/ResetScene", "{seed: 3, object_type: box}")
    # where the camera is now (an approach of one step reports it), and a check-only straight line 5 cm up
    cam = action_result(ros2("action", "send_goal", "/pincer/approach", "pincer_msgs/action/Approach", "{use_marker: false, max_steps: 1}",
                             timeout=300).stdout)["camera_pose"]
    cam["position"]["z"] += 0.05
    goal = yaml.safe_dump(dict(frame_id="base", tip="right_hand_camera_optical", pose=cam, straight_line=True, check_only=True), default_flow_style=True)
    fast = action_result(ros2("action", "send_goal", "/pincer/motion", "pincer_msgs/action/Motion", goal, timeout=120).stdout)
    ros2("param", "set", "/motion", "max_tip_speed", "0.05")
    try:
        slow = action_result(ros2("action", "send_goal", "/pincer/motion", "pincer_msgs/action/Motion", goal, timeout=120).stdout)
    finally:
        ros2("param", "set", "/motion", "max_tip_speed", "0.25")
    assert fast["outcome"] == slow["outcome"] == "reachable", (fast, slow)
    assert slow["duration"] > 3.0 * fast["duration"], (fast, slow)  # a fifth of the speed: the line takes longer
    refused("/motion", "urdf", "other.urdf", "read-only")


BIG_REPLY = """
import json, time, rclpy
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.serialization import serialize_message
rclpy.init()
n = rclpy.create_node("probe_big_reply")
def call(srv, name, req):
    c = n.create_client(srv, name)
    assert c.wait_for_service(timeout_sec=20.0), name
    f = c.call_async(req)
    t0 = time.time()
    while not f.done() and time.time() - t0 < 15.0:
        rclpy.spin_once(n, timeout_sec=0.1)
    return f.result()
names = call(ListParameters, "/grasp_exec/list_parameters", ListParameters.Request()).result.names
r = call(GetParameters, "/grasp_exec/get_parameters", GetParameters.Request(names=list(names)))
print(json.dumps(dict(names=len(names), values=None if r is None else len(r.values), bytes=None if r is None else len(serialize_message(r)))))
"""


def test_a_reply_larger_than_one_datagram_reaches_an_rclpy_client(graph):
    """RustDDS fragments a reply over 1452 bytes unless the reader announces only loopback locators, and a
    Fast DDS client never receives a fragmented reply; with the loopback profile that env.sh sets
    (config/fastdds_loopback.xml) grasp_exec's every parameter value arrives in one get_parameters reply."""
    r = subprocess.run([sys.executable, "-c", BIG_REPLY], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    print(f"get_parameters reply: {got}")  # the figure docs/graph.md quotes (pytest -s)
    assert got["names"] >= 40 and got["values"] == got["names"] and got["bytes"] > 2000, got  # values None: no reply


def test_bag_hands_over_to_pincer_bag(graph, tmp_path):
    r = ros2("bag", "info", str(tmp_path / "missing"), ok=False)
    assert r.returncode != 0 and r.stderr.strip(), r
    assert "record" in ros2("bag", "--help").stdout


def test_remapping_moves_a_nodes_topics(graph):
    """A second contour started with `-r from:=to` publishes its observations under the new name."""
    from conftest import BIN
    cmd = [os.path.join(BIN, "contour"), "--params-file", os.path.join(ROOT, "config", "scene.yaml"),
           "--params-file", os.path.join(ROOT, "config", "contour.yaml"), "-p", "diagnostics_period_s:=5.0",
           "-r", "/pincer/object/observation:=/cam2/observation", "-r", "/pincer/workspace/polygon:=/cam2/polygon"]
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        doc = yaml.safe_load(ros2("topic", "echo", "/cam2/observation", "--once", "--truncate-length", "4", "--timeout", "30").stdout.split("\n---")[0])
        assert "status" in doc and "centroid_u" in doc, doc
        r = subprocess.run([os.path.join(BIN, "contour"), "-r", "nope:=/x"], capture_output=True, text=True, timeout=30)
        assert r.returncode != 0 and "not an absolute ROS name" in r.stderr, r.stderr
    finally:
        p.terminate()
        p.wait(timeout=10)


def test_interface_verbs_show_the_installed_definitions():
    """`ros2 interface` reads the ament index (no graph): the Trial action with its nested Point expanded as
    ros2cli shows it, the package's interfaces, and a clear error for an unknown name."""
    out = ros2("interface", "show", "pincer_msgs/action/Trial").stdout
    with open(os.path.join(ROOT, "msgs", "pincer_msgs", "action", "Trial.action")) as f:
        first_code = next(line for line in f if line.strip() and not line.startswith("#"))
    assert first_code in out and "geometry_msgs/Point[] pick_last\n\tfloat64 x\n\tfloat64 y\n\tfloat64 z" in out, out
    assert out.count("\n---\n") == 2, out
    bare = ros2("interface", "show", "--no-comments", "geometry_msgs/msg/Pose").stdout
    assert bare.split("\n")[:2] == ["Point position", "\tfloat64 x"] and "#" not in bare, bare
    listed = ros2("interface", "package", "pincer_msgs").stdout.split()
    assert {"pincer_msgs/action/Trial", "pincer_msgs/srv/ResetScene", "pincer_msgs/msg/ObjectObservation"} <= set(listed), listed
    assert "pincer_msgs" in ros2("interface", "packages").stdout.split()
    r = ros2("interface", "show", "pincer_msgs/msg/NoSuchThing", ok=False)
    assert r.returncode == 1 and "Unknown interface 'pincer_msgs/msg/NoSuchThing'" in r.stderr and "Traceback" not in r.stderr, r.stderr
