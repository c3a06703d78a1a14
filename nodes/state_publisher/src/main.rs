//! state_publisher: /tf and /tf_static from the URDF and /robot/joint_states (like robot_state_publisher).
use anyhow::{Context as _, Result};
use clap::Parser;
use futures::StreamExt;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use pincer_common::kinematics::Robot;
use pincer_common::msg::{JointState, TFMessage};
use pincer_common::names;
use pincer_common::ros::qos;
use pincer_common::{NodeArgs, PincerNode};
use std::collections::HashMap;

#[derive(Parser)]
#[command(about = "Publishes /tf and /tf_static from the URDF and /robot/joint_states")]
struct Cli {
    #[command(flatten)]
    node: NodeArgs,
}

fn main() {
    pincer_common::ros::run_node("state_publisher", run(Cli::parse()));
}

async fn run(cli: Cli) -> Result<()> {
    let mut n = PincerNode::start("state_publisher", &state_publisher::StatePublisherConfig::defaults(), &cli.node)?;
    n.document(&state_publisher::StatePublisherConfig::docs());
    let cfg = state_publisher::StatePublisherConfig::from_params(&n.params)?;
    let robot = Robot::from_file(std::path::Path::new(&cfg.urdf_path)).context("loading the robot")?;
    let b = cfg.base_xyz;
    let world_to_base = Isometry3::from_parts(Translation3::new(b[0], b[1], b[2]), UnitQuaternion::identity());
    let tf_static = n.publisher::<TFMessage>("/tf_static", TFMessage::TYPE, &qos::latched())?;
    let tf = n.publisher::<TFMessage>("/tf", TFMessage::TYPE, &qos::reliable(100))?;
    let js_topic = names::JOINT_STATES;
    // the joint states flow while the simulator runs: a reader that hears nothing is made again (SteadyStream)
    let sub = pincer_common::ros::SteadyStream::<JointState>::subscribe(&mut n, js_topic, JointState::TYPE, &qos::reliable(10))?;
    let stat = state_publisher::static_transforms(&robot, &world_to_base, &n.clock.now());
    tf_static.publish(TFMessage { transforms: stat.clone() }).map_err(|e| anyhow::anyhow!("tf_static: {e:?}"))?;
    n.log.info(format!("state_publisher up: {} ({} joints), {} static frames, listening on {js_topic}", robot.name, robot.joints.len(), stat.len()));
    let mut q: HashMap<String, f64> = HashMap::new();
    let stream = sub.spawn_stream(10);
    futures::pin_mut!(stream);
    let mut warned = false;
    loop {
        tokio::select! {
            _ = pincer_common::ros::shutdown_signal() => break,
            m = stream.next() => {
                let Some(js) = m else { break };
                if js.name.len() != js.position.len() {
                    if !warned { n.log.warn(format!("joint_states with {} names and {} positions ignored", js.name.len(), js.position.len())); warned = true; }
                    continue;
                }
                for (name, p) in js.name.iter().zip(&js.position) { q.insert(name.clone(), *p); }
                let msg = TFMessage { transforms: state_publisher::moving_transforms(&robot, &q, &js.header.stamp) };
                let _ = tf.async_publish(msg).await;
            }
        }
    }
    n.log.info("state_publisher: shutting down");
    Ok(())
}
