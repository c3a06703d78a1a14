//! RustDDS between Pincer nodes (real participants on loopback, a domain of this test's own): two nodes find
//! each other and a reliable topic flows, and then, idle, they leave the network almost quiet. The second half
//! fails on RustDDS 0.15.1 as published (about 110 datagrams/s), whose built-in writers each matched their own
//! participant's reader, which never acknowledges: every such writer then heartbeats every reader at 10 Hz and
//! each heartbeat is answered (docs/graph.md, "Built-in heartbeats"; the patch in vendor/rustdds/PINCER.md).
use futures::StreamExt;
use pincer_common::msg::PoseStamped;
use pincer_common::ros::{qos, NodeArgs, PincerNode};
use std::time::{Duration, Instant};

fn node(name: &str) -> PincerNode {
    PincerNode::start(name, &[], &NodeArgs { overrides: vec!["use_sim_time:=false".into()], ..Default::default() }).unwrap()
}

/// The machine's count of UDP datagrams sent (`/proc/net/snmp`, `Udp: OutDatagrams`).
fn udp_out() -> u64 {
    let snmp = std::fs::read_to_string("/proc/net/snmp").unwrap();
    let mut udp = snmp.lines().filter(|l| l.starts_with("Udp:"));
    let (names, values) = (udp.next().unwrap(), udp.next().unwrap());
    let col = names.split_whitespace().position(|n| n == "OutDatagrams").unwrap();
    values.split_whitespace().nth(col).unwrap().parse().unwrap()
}

/// Datagrams per second the machine sent over `s` seconds.
async fn udp_rate(s: f64) -> f64 {
    let before = udp_out();
    tokio::time::sleep(Duration::from_secs_f64(s)).await;
    (udp_out() - before) as f64 / s
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_nodes_talk_and_then_idle_send_few_datagrams() {
    std::env::set_var("ROS_DOMAIN_ID", (210 + std::process::id() % 20).to_string());
    let mut a = node("dds_traffic_a");
    let mut b = node("dds_traffic_b");

    // discovery and a reliable topic from a to b
    let topic = "/dds_traffic_test/pose";
    let publisher = a.publisher::<PoseStamped>(topic, PoseStamped::TYPE, &qos::reliable(10)).unwrap();
    let sub = b.subscribe::<PoseStamped>(topic, PoseStamped::TYPE, &qos::reliable(10)).unwrap();
    let mut stream = Box::pin(pincer_common::ros::readable(sub.async_stream()));
    let end = Instant::now() + Duration::from_secs(10);
    let mut got = None;
    while got.is_none() && Instant::now() < end {
        let mut m = PoseStamped::default();
        m.header.frame_id = "from_a".into();
        publisher.publish(m).unwrap();
        got = tokio::time::timeout(Duration::from_millis(200), stream.next()).await.ok().flatten();
    }
    assert_eq!(got.map(|(m, _)| m.header.frame_id), Some("from_a".to_string()), "b never read a's topic");

    // the graph idle
    let rate = udp_rate(4.0).await;
    eprintln!("two idle Pincer nodes: {rate:.1} UDP datagrams/s on the machine");
    assert!(
        rate < 30.0,
        "two idle nodes sent {rate:.1} UDP datagrams/s (RustDDS 0.15.1 unpatched: about 110; another DDS graph \
         running on this machine also counts here)"
    );
}
