//! pincer_bag: record, play, info and reindex rosbag2 (MCAP) bags, like `ros2 bag`, in pure Rust.
//!
//! record  - every topic (default) or the named ones, each with the QoS its publishers offer; messages are
//!           kept as their CDR bytes, each type with its full ros2msg schema from the installed packages
//! play    - republishes a bag at recorded speed (or `--rate` times it), a subset of topics, with the
//!           recorded /clock or one made from the bag's time (`--clock-hz`)
//! info    - what a bag holds (also a bag whose recorder was killed)
//! reindex - repairs a killed bag: MCAP summary and footer, metadata.yaml from the messages
use anyhow::{anyhow, bail, Context, Result};
use clap::{Parser, Subcommand};
use futures::StreamExt;
use pincer_bag::bag::{reindex, BagReader, BagWriter, WriterOptions};
use pincer_bag::metadata::Qos;
use pincer_bag::raw::{self, RawAdapter, RawMsg};
use pincer_bag::schema::MsgPaths;
use pincer_bag::{now_nanos, rtps_nanos};
use pincer_common::msg::{Clock, Time};
use pincer_common::{NodeArgs, PincerNode};
use ros2_client::dds::rustdds::{self, policy, QosPolicyBuilder, TopicKind};
use ros2_client::ParameterValue as P;
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(about = "Record, replay, inspect and repair rosbag2 bags with MCAP storage (pure Rust, RustDDS)")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Record topics (all by default) into a new rosbag2 directory; Ctrl-C or SIGTERM ends it cleanly
    Record {
        /// topics to record (default: every topic with a publisher, found as they appear)
        topics: Vec<String>,
        /// bag directory to create (default: rosbag2_<date>_<time>)
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// topics not to record (repeatable)
        #[arg(short = 'x', long)]
        exclude: Vec<String>,
        /// stop after this many seconds (default: until Ctrl-C / SIGTERM)
        #[arg(short, long)]
        duration: Option<f64>,
        #[command(flatten)]
        node: NodeArgs,
    },
    /// Replay a bag's topics
    Play {
        bag: PathBuf,
        /// speed factor: 1 = as recorded, 2 = twice as fast (must be > 0)
        #[arg(short, long, default_value_t = 1.0)]
        rate: f64,
        /// only these topics (default: all)
        #[arg(long, num_args = 1..)]
        topics: Vec<String>,
        /// publish /clock from the bag's receive times at this rate instead of replaying a recorded /clock
        #[arg(long, default_value_t = 0.0)]
        clock_hz: f64,
        /// wait (at most this many seconds) until every replayed topic has a subscriber before starting
        #[arg(long, default_value_t = 0.0)]
        wait_for_subscribers: f64,
        /// seconds to wait after the publishers appear, so subscribers can match them
        #[arg(long, default_value_t = 0.5)]
        delay: f64,
        #[command(flatten)]
        node: NodeArgs,
    },
    /// Summarise a bag (topics, types, counts, QoS, time span) and check its MCAP file
    Info {
        bag: PathBuf,
        /// machine-readable output
        #[arg(long)]
        json: bool,
    },
    /// Repair a bag whose recorder was killed: rewrite its MCAP with summary and footer, rebuild metadata.yaml
    Reindex { bag: PathBuf },
}

fn main() {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Record { topics, output, exclude, duration, node } => {
            pincer_common::ros::run_node("recorder", record(topics, output, exclude, duration, node))
        }
        Cmd::Play { bag, rate, topics, clock_hz, wait_for_subscribers, delay, node } => {
            pincer_common::ros::run_node("player", play(bag, rate, topics, clock_hz, wait_for_subscribers, delay, node))
        }
        Cmd::Info { bag, json } => {
            if let Err(e) = info(&bag, json) {
                eprintln!("[ERROR] pincer_bag info: {e:#}");
                std::process::exit(1)
            }
        }
        Cmd::Reindex { bag } => match reindex(&bag) {
            Ok(r) => println!(
                "{}: {} messages kept; {}{}",
                bag.display(),
                r.messages,
                if r.rewritten {
                    format!("MCAP rewritten with summary and footer ({} -> {} bytes)", r.bytes_before, r.bytes_after)
                } else {
                    "MCAP was complete".into()
                },
                r.stopped.map(|s| format!("; the readable part ended at: {s}")).unwrap_or_default()
            ),
            Err(e) => {
                eprintln!("[ERROR] pincer_bag reindex: {e:#}");
                std::process::exit(1)
            }
        },
    }
}

fn dds_qos(reliable: bool, transient_local: bool, depth: i32) -> rustdds::QosPolicies {
    let b = QosPolicyBuilder::new().history(policy::History::KeepLast { depth }).durability(if transient_local {
        policy::Durability::TransientLocal
    } else {
        policy::Durability::Volatile
    });
    if reliable {
        b.reliable(rustdds::Duration::from_millis(100)).build()
    } else {
        b.best_effort().build()
    }
}

/// Types whose messages are large enough to be fragmented: subscribed best effort whatever is offered, as a
/// RELIABLE RustDDS reader of a Fast DDS image stream stalls after 128 frames (ARCHITECTURE.md).
fn large(ty: &str) -> bool {
    matches!(ty, "sensor_msgs/msg/Image" | "sensor_msgs/msg/CompressedImage" | "sensor_msgs/msg/PointCloud2")
}

struct Got {
    topic: usize,
    data: Vec<u8>,
    publish: u64,
    received: u64,
    writer: rustdds::GUID,
    seq: i64,
}

fn default_bag_name() -> PathBuf {
    let secs = now_nanos() / 1_000_000_000;
    let (d, s) = (secs / 86400, secs % 86400);
    // civil date from days since the epoch (Howard Hinnant's algorithm)
    let z = d as i64 + 719468;
    let era = z.div_euclid(146097);
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + if month <= 2 { 1 } else { 0 };
    PathBuf::from(format!("rosbag2_{year:04}_{month:02}_{day:02}-{:02}_{:02}_{:02}", s / 3600, s % 3600 / 60, s % 60))
}

async fn record(topics: Vec<String>, output: Option<PathBuf>, exclude: Vec<String>, duration: Option<f64>, args: NodeArgs) -> Result<()> {
    let n = PincerNode::start("recorder", &pincer_bag::RecorderConfig::defaults(), &args)?;
    n.document(&pincer_bag::RecorderConfig::docs());
    let cfg = pincer_bag::RecorderConfig::from_params(&n.params)?;
    let opts = WriterOptions {
        compression: cfg.compression.clone(),
        chunk_size: (cfg.chunk_size_mb * 1048576.0).max(1024.0) as u64,
        chunk_max_age: Duration::from_secs_f64(cfg.chunk_max_age_s.max(0.01)),
        metadata_every: Duration::from_secs_f64(cfg.metadata_every_s.max(0.1)),
        ros_distro: std::env::var("ROS_DISTRO").unwrap_or_else(|_| "kilted".into()),
    };
    if let Some(d) = duration {
        if !(d > 0.0) {
            bail!("--duration must be > 0 s, got {d}")
        }
    }
    let mut excluded: BTreeSet<String> = exclude.into_iter().collect();
    excluded.extend(cfg.exclude.iter().cloned());
    for t in topics.iter().chain(excluded.iter()) {
        if !t.starts_with('/') {
            bail!("topic names are absolute: '{t}' should start with '/'")
        }
    }
    let out = output.unwrap_or_else(default_bag_name);
    let mut bag = BagWriter::create(&out, opts)?;
    let paths = MsgPaths::from_env();
    let dp = n.participant();
    let subscriber = dp.create_subscriber(&dds_qos(false, false, 1)).map_err(|e| anyhow!("DDS subscriber: {e:?}"))?;
    let depth = cfg.queue_depth as i32;
    let (tx, mut rx) = tokio::sync::mpsc::channel::<Got>(4096);
    let wanted: BTreeSet<String> = topics.iter().cloned().collect();
    let mut started: BTreeSet<String> = BTreeSet::new();
    let mut skipped: BTreeSet<String> = BTreeSet::new();
    // per writer: last sequence number seen and messages never received (gaps in its sequence numbers)
    let mut seqs: BTreeMap<rustdds::GUID, i64> = BTreeMap::new();
    let mut lost: Vec<u64> = vec![];
    n.log.info(format!(
        "recording {} into {}",
        if wanted.is_empty() { "every topic".to_string() } else { wanted.iter().cloned().collect::<Vec<_>>().join(" ") },
        out.display()
    ));
    let t0 = Instant::now();
    let stop_at = duration.map(|d| t0 + Duration::from_secs_f64(d));
    let mut discover = tokio::time::interval(Duration::from_secs_f64(cfg.discovery_period_s.max(0.02)));
    let mut progress = tokio::time::interval(Duration::from_secs_f64(cfg.progress_every_s.max(0.5)));
    progress.tick().await;
    loop {
        tokio::select! {
            _ = pincer_common::ros::shutdown_signal() => break,
            _ = async { match stop_at { Some(t) => tokio::time::sleep_until(t.into()).await, None => std::future::pending().await } } => break,
            got = rx.recv() => {
                let Some(g) = got else { break };
                if let Some(prev) = seqs.insert(g.writer, g.seq) { if g.seq > prev + 1 { lost[g.topic] += (g.seq - prev - 1) as u64 } }
                bag.write(g.topic, g.seq as u32, g.received, g.publish, &g.data)?;
            }
            _ = discover.tick() => {
                bag.tick()?;
                for (name, ty) in raw::published_topics(&dp) {
                    if started.contains(&name) || skipped.contains(&name) || excluded.contains(&name) { continue }
                    if !wanted.is_empty() && !wanted.contains(&name) { continue }
                    let def = match paths.definition(&ty) {
                        Ok(d) => d,
                        Err(e) => { n.log.warn(format!("not recording {name}: {e}")); skipped.insert(name); continue }
                    };
                    let offered = raw::offered(&dp, &name);
                    let reliable = !offered.is_empty() && offered.iter().all(|o| o.0);
                    let tl = !offered.is_empty() && offered.iter().all(|o| o.1);
                    let qos: Vec<Qos> = offered.iter().map(|&(r, t)| Qos::offered(r, t)).collect();
                    let idx = bag.add_topic(&name, &ty, &def, &paths.type_hash(&ty), qos)?;
                    lost.resize(bag.topics().len(), 0);
                    let dds_type = raw::dds_type(&ty).ok_or_else(|| anyhow!("type {ty}"))?;
                    let rq = dds_qos(reliable && !large(&ty), tl, depth);
                    let topic = dp.create_topic(raw::dds_topic(&name), dds_type, &rq, TopicKind::NoKey).map_err(|e| anyhow!("topic {name}: {e:?}"))?;
                    let reader = subscriber.create_simple_datareader_no_key::<RawMsg, RawAdapter>(&topic, Some(rq)).map_err(|e| anyhow!("reader {name}: {e:?}"))?;
                    let tx = tx.clone();
                    tokio::spawn(async move {
                        let s = reader.as_async_stream();
                        futures::pin_mut!(s);
                        while let Some(r) = s.next().await {
                            let Ok(dcc) = r else { continue };
                            let received = now_nanos();
                            let publish = dcc.write_options.source_timestamp().map(rtps_nanos).unwrap_or(received);
                            let got = Got { topic: idx, publish, received, writer: dcc.writer_guid, seq: i64::from(dcc.sequence_number), data: dcc.sample.0 };
                            if tx.send(got).await.is_err() { break }
                        }
                    });
                    n.log.info(format!("recording {name} [{ty}] ({}, {})", if reliable && !large(&ty) { "reliable" } else { "best effort" }, if tl { "transient local" } else { "volatile" }));
                    started.insert(name);
                }
            }
            _ = progress.tick() => {
                n.log.info(format!("{:.0} s: {} messages on {} topics, {:.1} MB received, {} lost", t0.elapsed().as_secs_f64(), bag.message_count(), bag.topics().len(), bag.bytes_in as f64 / 1e6, lost.iter().sum::<u64>()));
            }
        }
    }
    // what is already queued is still written
    while let Ok(g) = rx.try_recv() {
        bag.write(g.topic, g.seq as u32, g.received, g.publish, &g.data)?;
    }
    let topics: Vec<(String, u64)> = bag.topics().iter().map(|t| (t.name.clone(), t.count)).collect();
    let bytes_in = bag.bytes_in;
    let file = bag.file_path();
    let md = bag.finish()?;
    let size = std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0);
    let info = &md.rosbag2_bagfile_information;
    n.log.info(format!(
        "bag {} closed: {} messages, {:.1} s, {:.1} MB received, {:.1} MB on disk",
        out.display(),
        info.message_count,
        info.duration.nanoseconds as f64 * 1e-9,
        bytes_in as f64 / 1e6,
        size as f64 / 1e6
    ));
    for ((t, c), l) in topics.iter().zip(&lost) {
        println!("  {t}: {c} messages{}", if *l > 0 { format!(", {l} lost (publisher sequence gaps)") } else { String::new() });
    }
    Ok(())
}

async fn play(path: PathBuf, rate: f64, only: Vec<String>, clock_hz: f64, wait_subs: f64, delay: f64, args: NodeArgs) -> Result<()> {
    if !(rate > 0.0) || !rate.is_finite() {
        bail!("--rate must be > 0, got {rate}")
    }
    if clock_hz < 0.0 {
        bail!("--clock-hz must be >= 0")
    }
    let reader = BagReader::open(&path)?;
    let md =
        reader.metadata.clone().ok_or_else(|| anyhow!("{}: no metadata.yaml; run `pincer_bag reindex {}` first", path.display(), path.display()))?;
    let mut n = PincerNode::start("player", &[("use_sim_time", P::Boolean(false))], &args)?;
    let dp = n.participant();
    let publisher = dp.create_publisher(&dds_qos(false, false, 1)).map_err(|e| anyhow!("DDS publisher: {e:?}"))?;
    let known: BTreeSet<String> = md.rosbag2_bagfile_information.topics_with_message_count.iter().map(|t| t.topic_metadata.name.clone()).collect();
    for t in &only {
        if !known.contains(t) {
            bail!("{t} is not in the bag (it has: {})", known.iter().cloned().collect::<Vec<_>>().join(" "))
        }
    }
    let mut writers: BTreeMap<String, rustdds::no_key::DataWriter<RawMsg, RawAdapter>> = BTreeMap::new();
    for t in &md.rosbag2_bagfile_information.topics_with_message_count {
        let tm = &t.topic_metadata;
        if !only.is_empty() && !only.contains(&tm.name) {
            continue;
        }
        if clock_hz > 0.0 && tm.name == "/clock" {
            continue;
        }
        let q = tm.offered_qos_profiles.first();
        let rq = dds_qos(q.map(|q| q.reliable()).unwrap_or(true), q.map(|q| q.transient_local()).unwrap_or(false), 10);
        let ty = raw::dds_type(&tm.type_name).ok_or_else(|| anyhow!("{}: bad type {}", tm.name, tm.type_name))?;
        let topic = dp.create_topic(raw::dds_topic(&tm.name), ty, &rq, TopicKind::NoKey).map_err(|e| anyhow!("topic {}: {e:?}", tm.name))?;
        let w = publisher.create_datawriter_no_key::<RawMsg, RawAdapter>(&topic, Some(rq)).map_err(|e| anyhow!("writer {}: {e:?}", tm.name))?;
        writers.insert(tm.name.clone(), w);
    }
    if writers.is_empty() {
        bail!("nothing to replay")
    }
    let clock_pub = if clock_hz > 0.0 { Some(n.publisher::<Clock>("/clock", Clock::TYPE, &pincer_common::ros::qos::sensor(1))?) } else { None };
    if wait_subs > 0.0 {
        let t = Instant::now();
        while writers.keys().any(|k| n.node.subscription_count(k) == 0) && t.elapsed().as_secs_f64() < wait_subs {
            tokio::time::sleep(Duration::from_millis(50)).await
        }
        let missing: Vec<&String> = writers.keys().filter(|k| n.node.subscription_count(k) == 0).collect();
        if !missing.is_empty() {
            n.log.warn(format!("no subscriber after {wait_subs} s on: {}", missing.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(" ")))
        }
    }
    tokio::time::sleep(Duration::from_secs_f64(delay.max(0.0))).await;
    n.log.info(format!("playing {} ({} topics) at {rate}x", path.display(), writers.len()));
    // the bag is read on a thread and handed over with backpressure, so a long bag never sits in memory
    let (tx, mut rx) = tokio::sync::mpsc::channel::<pincer_bag::bag::BagMessage>(64);
    let keep: BTreeSet<String> = writers.keys().cloned().collect();
    let reading = std::thread::spawn(move || reader.for_each(|m| !keep.contains(&*m.topic) || tx.blocking_send(m).is_ok()));
    let (mut first, t0) = (None::<u64>, Instant::now());
    let (mut sent, mut last_clock, mut last_note) = (0u64, Instant::now() - Duration::from_secs(1), Instant::now());
    let clock_period = if clock_hz > 0.0 { Duration::from_secs_f64(1.0 / clock_hz) } else { Duration::MAX };
    loop {
        let m = tokio::select! {
            _ = pincer_common::ros::shutdown_signal() => break,
            m = rx.recv() => match m { Some(m) => m, None => break },
        };
        let f = *first.get_or_insert(m.log_time);
        let due = t0 + Duration::from_secs_f64(m.log_time.saturating_sub(f) as f64 * 1e-9 / rate);
        // /clock ticks between messages while waiting for the next one
        loop {
            let now = Instant::now();
            if now >= due {
                break;
            }
            if let Some(cp) = &clock_pub {
                if now.duration_since(last_clock) >= clock_period {
                    let bag_t = f + ((now - t0).as_secs_f64() * rate * 1e9) as u64;
                    let _ = cp.publish(Clock { clock: Time::from_nanos(bag_t as i64) });
                    last_clock = now;
                }
                tokio::time::sleep((due - now).min(clock_period)).await;
            } else {
                tokio::time::sleep(due - now).await;
            }
        }
        if let Some(w) = writers.get(&*m.topic) {
            if let Err(e) = w.write(RawMsg(m.data), None) {
                n.log.warn(format!("{}: {e:?}", m.topic))
            } else {
                sent += 1
            }
        }
        if last_note.elapsed() > Duration::from_secs(5) {
            n.log.info(format!("{sent} messages replayed, bag time {:.1} s", (m.log_time - f) as f64 * 1e-9));
            last_note = Instant::now();
        }
    }
    let scans = reading.join().map_err(|_| anyhow!("bag reader thread panicked"))??;
    if let Some(s) = scans.iter().find_map(|s| s.stopped.clone()) {
        n.log.warn(format!("the bag's readable part ended early ({s}); `pincer_bag reindex` repairs it"))
    }
    // let reliable subscribers take the last messages before the writers go away
    tokio::time::sleep(Duration::from_millis(300)).await;
    n.log.info(format!("replayed {sent} messages in {:.1} s", t0.elapsed().as_secs_f64()));
    Ok(())
}

fn info(path: &std::path::Path, json: bool) -> Result<()> {
    let r = BagReader::open(path)?;
    let mut counts: BTreeMap<String, (String, u64)> = BTreeMap::new();
    let (mut first, mut last) = (u64::MAX, 0u64);
    let scans = r
        .for_each(|m| {
            counts.entry(m.topic.to_string()).or_insert_with(|| (m.type_name.to_string(), 0)).1 += 1;
            first = first.min(m.log_time);
            last = last.max(m.log_time);
            true
        })
        .context("reading the bag")?;
    let total: u64 = counts.values().map(|c| c.1).sum();
    let stopped = scans.iter().find_map(|s| s.stopped.clone());
    let complete = scans.iter().all(|s| s.has_footer);
    let meta_count = r.metadata.as_ref().map(|m| m.rosbag2_bagfile_information.message_count);
    let size: u64 = r.files.iter().filter_map(|f| std::fs::metadata(f).ok()).map(|m| m.len()).sum();
    let dur = if total > 0 { (last - first) as f64 * 1e-9 } else { 0.0 };
    if json {
        let topics: Vec<serde_json::Value> = counts.iter().map(|(t, (ty, c))| serde_json::json!({"name": t, "type": ty, "count": c})).collect();
        println!(
            "{}",
            serde_json::json!({"messages": total, "metadata_messages": meta_count, "duration_s": dur, "start_ns": if total > 0 { first } else { 0 },
            "bytes": size, "complete": complete, "stopped": stopped, "topics": topics})
        );
        return Ok(());
    }
    println!("Bag:       {}", path.display());
    println!("Files:     {}", r.files.iter().map(|f| f.file_name().unwrap_or_default().to_string_lossy().into_owned()).collect::<Vec<_>>().join(" "));
    println!("Size:      {:.2} MB", size as f64 / 1e6);
    println!("Duration:  {dur:.3} s");
    println!(
        "Messages:  {total}{}",
        match meta_count {
            Some(c) if c != total => format!(" (metadata.yaml says {c}: run reindex)"),
            None => " (no metadata.yaml: run reindex)".into(),
            _ => String::new(),
        }
    );
    if !complete {
        println!(
            "MCAP:      no summary/footer (recorder killed?); readable up to: {}. `pincer_bag reindex` repairs it",
            stopped.as_deref().unwrap_or("the end")
        )
    }
    println!("Topics:");
    for (t, (ty, c)) in &counts {
        println!("  {t:<48} {ty:<40} {c:>8}")
    }
    Ok(())
}
