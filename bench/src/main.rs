//! image_hop: one 640x400 bgr8 image hop over ros2-client (RustDDS), publisher and subscriber in separate
//! processes. The header stamp carries the wall-clock send time; the subscriber prints median and p99 latency.
//!   image_hop pub [--hz 30] [--count 300]     image_hop sub [--count 300]
use anyhow::Result;
use clap::{Parser, Subcommand};
use futures::StreamExt;
use pincer_common::msg::{Bytes, Header, Image, Time};
use pincer_common::ros::qos;
use pincer_common::{NodeArgs, PincerNode};

#[derive(Parser)]
#[command(about = "Image hop latency benchmark over ros2-client (see bench/image_hop.sh)")]
struct Cli {
    #[command(subcommand)]
    mode: Mode,
}
#[derive(Subcommand)]
enum Mode {
    /// Publish images at a fixed rate
    Pub {
        #[arg(long, default_value_t = 30.0)]
        hz: f64,
        #[arg(long, default_value_t = 330)]
        count: usize,
    },
    /// Receive images and print latency statistics (JSON)
    Sub {
        #[arg(long, default_value_t = 300)]
        count: usize,
        #[arg(long, default_value_t = 60.0)]
        timeout: f64,
    },
}

fn wall() -> Time {
    let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap();
    Time::from_nanos(d.as_nanos() as i64)
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> Result<()> {
    let cli = Cli::parse();
    let args = NodeArgs { overrides: vec!["use_sim_time:=false".into()], ..Default::default() };
    match cli.mode {
        Mode::Pub { hz, count } => {
            let mut n = PincerNode::start("image_hop_pub", &[], &args)?;
            let p = n.publisher::<Image>("/bench/image", Image::TYPE, &qos::sensor(5))?;
            tokio::time::sleep(std::time::Duration::from_secs(2)).await; // discovery
            let mut tick = tokio::time::interval(std::time::Duration::from_secs_f64(1.0 / hz));
            let data = vec![128u8; 640 * 400 * 3];
            for _ in 0..count {
                tick.tick().await;
                let img = Image {
                    header: Header { stamp: wall(), frame_id: "cam".into() },
                    height: 400,
                    width: 640,
                    encoding: "bgr8".into(),
                    is_bigendian: 0,
                    step: 1920,
                    data: Bytes(data.clone()),
                };
                let _ = p.async_publish(img).await;
            }
        }
        Mode::Sub { count, timeout } => {
            let mut n = PincerNode::start("image_hop_sub", &[], &args)?;
            let s = n.subscribe::<Image>("/bench/image", Image::TYPE, &qos::sensor(5))?;
            let st = s.async_stream();
            futures::pin_mut!(st);
            let mut lat = Vec::new();
            let deadline = tokio::time::sleep(std::time::Duration::from_secs_f64(timeout));
            tokio::pin!(deadline);
            while lat.len() < count {
                tokio::select! {
                    _ = &mut deadline => break,
                    Some(Ok((m, _))) = st.next() => lat.push((wall().to_nanos() - m.header.stamp.to_nanos()) as f64 * 1e-6),
                }
            }
            lat.sort_by(|a, b| a.partial_cmp(b).unwrap());
            let q = |f: f64| if lat.is_empty() { f64::NAN } else { lat[((lat.len() - 1) as f64 * f).round() as usize] };
            println!("{{\"impl\": \"rust\", \"n\": {}, \"median_ms\": {:.3}, \"p99_ms\": {:.3}}}", lat.len(), q(0.5), q(0.99));
        }
    }
    Ok(())
}
