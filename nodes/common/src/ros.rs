//! ROS plumbing shared by every Pincer node: context (ROS_DOMAIN_ID, loopback-or-not), node with
//! YAML parameters declared on it, sim time from /clock, QoS presets, /rosout logging, /diagnostics.
use crate::msg::{Clock, DiagnosticArray, DiagnosticStatus, Header, JointState, KeyValue, Time};
use crate::params::Params;
use anyhow::{anyhow, Context as _, Result};
use futures::StreamExt;
use ros2_client::dds::rustdds::{policy::ResourceLimits, QosPolicies, QosPolicyBuilder, TopicKind};
use ros2_client::{
    log::LogLevel,
    qos::{Durability, History, WhenFull},
    rosout::RosoutRaw,
    Context, Message, MessageTypeName, Name, Node, NodeLoggingHandle, NodeName, NodeOptions, ParameterValue, Publisher, QosProfile, Subscription,
};
use std::path::PathBuf;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::Arc;

/// Command-line options every Rust node takes (ROS-like: `--params-file FILE`, `-p name:=value`,
/// `-r from:=to`; a `--ros-args` marker before them is accepted and ignored).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct NodeArgs {
    /// Remap a topic or action name `from:=to` (absolute names, e.g. -r /pincer/camera/image:=/cam2/image); repeatable
    #[arg(short = 'r', long = "remap", value_name = "FROM:=TO")]
    pub remaps: Vec<String>,
    /// Accepted for ROS 2 command lines (`--ros-args -p ... -r ...`); has no effect
    #[arg(long = "ros-args", hide = true)]
    pub ros_args: bool,
    /// ROS-style parameter file (`node_name: ros__parameters: ...` or `/**: ros__parameters: ...`), e.g.
    /// config/scene.yaml then config/camera_ingest.yaml; repeatable, later files win
    #[arg(long = "params-file", value_name = "FILE")]
    pub params_file: Vec<PathBuf>,
    /// Parameter override `name:=value` (YAML value syntax); repeatable
    #[arg(short = 'p', long = "param", value_name = "NAME:=VALUE")]
    pub overrides: Vec<String>,
}

/// QoS presets.
pub mod qos {
    use super::*;
    /// Sensor data: best effort, keep last `depth`. Camera consumers use this (a RELIABLE RustDDS
    /// subscriber to a Fast DDS image publisher stalls after 128 frames).
    pub fn sensor(depth: usize) -> QosProfile {
        QosProfile::subscription_default().history(History::KeepLast { depth }).durability(Durability::Volatile).reliability_best_effort()
    }
    /// Reliable, volatile, keep last `depth`.
    pub fn reliable(depth: usize) -> QosProfile {
        QosProfile::publisher_default()
            .history(History::KeepLast { depth })
            .reliability_reliable(WhenFull::Wait(std::time::Duration::from_millis(50)))
    }
    /// Reliable + transient local, keep last 1 (like /tf_static).
    pub fn latched() -> QosProfile {
        reliable(1).durability(Durability::TransientLocal)
    }
}

/// The DDS QoS of a topic that a reader is made on: `q`, with KEEP_LAST `depth` also bounding the samples
/// kept (DDS resource limits), so the participant's cache of the topic holds `depth` samples, not
/// RustDDS's default of 64. Writers do not take it: RustDDS makes `max_samples` a reliable writer's
/// window of unacknowledged samples, and a reader that died (matched until its lease ends) would then
/// block every write after `depth` samples.
pub fn reader_topic_qos(q: &QosProfile) -> QosPolicies {
    let base = QosPolicies::from(q);
    match q.history {
        History::KeepLast { depth } => {
            let depth = i32::try_from(depth.max(1)).unwrap_or(i32::MAX);
            let limits = ResourceLimits { max_samples: depth, max_instances: 1, max_samples_per_instance: depth };
            base.modify_by(&QosPolicyBuilder::new().resource_limits(limits).build())
        }
        History::KeepAll => base,
    }
}

/// Which network interfaces RustDDS uses: `PINCER_DDS_NETWORK=loopback` (default: one machine,
/// ~4x lower image latency) or `all` (several machines).
pub fn dds_loopback_only() -> Result<bool> {
    match std::env::var("PINCER_DDS_NETWORK").as_deref() {
        Err(_) | Ok("") | Ok("loopback") => Ok(true),
        Ok("all") => Ok(false),
        Ok(other) => Err(anyhow!("PINCER_DDS_NETWORK must be 'loopback' or 'all', got '{other}'")),
    }
}

pub fn domain_id() -> Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => {
            let d: u16 = s.trim().parse().map_err(|_| anyhow!("ROS_DOMAIN_ID must be an integer 0..232, got '{s}'"))?;
            if d > 232 {
                return Err(anyhow!("ROS_DOMAIN_ID must be 0..232, got {d}"));
            }
            Ok(d)
        }
    }
}

/// How long a new DDS participant announces itself before it creates any endpoint. A Fast DDS participant
/// that is already running drops the endpoint announcements of a participant it does not know yet, and
/// after that never shows those writers (docs/graph.md, "Discovery"): the settle makes the participant known
/// first, so a node that starts, or restarts, under a running graph is seen whole. The environment variable
/// `PINCER_DISCOVERY_SETTLE_S` overrides it (0 brings the race back: `bench/discovery_race.py --settle 0`).
pub const DISCOVERY_SETTLE_S: f64 = 1.0;

fn discovery_settle_s() -> Result<f64> {
    match std::env::var("PINCER_DISCOVERY_SETTLE_S") {
        Err(_) => Ok(DISCOVERY_SETTLE_S),
        Ok(s) => match s.trim().parse::<f64>() {
            Ok(v) if (0.0..=30.0).contains(&v) => Ok(v),
            _ => Err(anyhow!("PINCER_DISCOVERY_SETTLE_S must be seconds in [0, 30], got '{s}'")),
        },
    }
}

pub fn context() -> Result<Context> {
    let domain = domain_id()?;
    let mut b = ros2_client::dds::rustdds::DomainParticipantBuilder::new(domain);
    if dds_loopback_only()? {
        b = b.with_only_networks(vec![std::net::IpAddr::from([127, 0, 0, 1])]);
    }
    let dp = b.build().map_err(|e| anyhow!("DDS participant for domain {domain}: {e:?}"))?;
    std::thread::sleep(std::time::Duration::from_secs_f64(discovery_settle_s()?));
    Context::from_domain_participant(dp).map_err(|e| anyhow!("ROS context: {e:?}"))
}

/// A subscription's stream without its unreadable samples (malformed CDR from a broken or hostile peer): a
/// `select!` arm that matches only `Some(Ok(..))` is disabled by one bad sample, and with every arm disabled
/// the loop ends (or panics), so loops read this instead.
pub fn readable<T, E>(s: impl futures::Stream<Item = std::result::Result<T, E>>) -> impl futures::Stream<Item = T> {
    use futures::StreamExt;
    s.filter_map(|r| futures::future::ready(r.ok()))
}

/// Seconds a received message's stamp may run ahead of the receiver's clock (`SimClock::stamp_plausible`).
pub const MAX_STAMP_AHEAD_S: f64 = 2.0;

/// Drops received messages stamped more than `MAX_STAMP_AHEAD_S` ahead of the node's clock, counts them and
/// logs the first few. A store keyed by stamp that evicts its oldest entries (a frame pairing, the newest
/// marker detections) would otherwise keep forged future stamps for good and evict every real message as the
/// oldest: after a burst of forged messages such a node never pairs a frame again.
#[derive(Clone)]
pub struct FutureStamps {
    clock: SimClock,
    log: Logger,
    dropped: Arc<AtomicU64>,
}

impl FutureStamps {
    /// How many first drops are logged; the rest are only counted.
    const LOGGED: u64 = 5;

    pub fn new(clock: &SimClock, log: &Logger) -> Self {
        FutureStamps { clock: clock.clone(), log: log.clone(), dropped: Arc::new(AtomicU64::new(0)) }
    }
    /// Messages dropped so far (for /diagnostics: `future_stamps_dropped`).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
    /// Whether a message on `topic` stamped `t` is kept; a dropped one is counted.
    pub fn keep(&self, topic: &str, t: &Time) -> bool {
        if self.clock.stamp_plausible(t) {
            return true;
        }
        if self.dropped.fetch_add(1, Ordering::Relaxed) < Self::LOGGED {
            self.log.warn(format!("dropped a message on {topic} stamped {:.3} s, ahead of the clock", t.to_sec()));
        }
        false
    }
    /// A subscription's stream (`async_stream()`), read errors skipped, without its messages stamped ahead of
    /// the clock.
    pub fn stream<T: crate::msg::Stamped, I, E>(
        &self,
        topic: &'static str,
        s: impl futures::Stream<Item = std::result::Result<(T, I), E>>,
    ) -> impl futures::Stream<Item = (T, I)> {
        let me = self.clone();
        readable(s).filter(move |(m, _)| futures::future::ready(me.keep(topic, m.stamp())))
    }
}

/// Sim time from /clock (rosgraph_msgs/Clock), or wall time when `use_sim_time` is false.
#[derive(Clone)]
pub struct SimClock {
    nanos: Arc<AtomicI64>,
    use_sim_time: bool,
    /// times the clock was set behind its current time (see `ClockJumps`)
    jumps_back: Arc<AtomicU64>,
    /// wakes the sim-time waits at every `set`, so that they wake with the clock and not on a wall-time poll
    ticks: Arc<tokio::sync::watch::Sender<()>>,
}

impl SimClock {
    pub fn wall() -> Self {
        SimClock {
            nanos: Arc::new(AtomicI64::new(-1)),
            use_sim_time: false,
            jumps_back: Arc::new(AtomicU64::new(0)),
            ticks: Arc::new(tokio::sync::watch::Sender::new(())),
        }
    }
    /// Sim time with no /clock yet (`set` gives it its time).
    pub fn sim() -> Self {
        SimClock { use_sim_time: true, ..SimClock::wall() }
    }
    /// Current time; with sim time and no /clock yet, zero (as rclcpp does).
    pub fn now(&self) -> Time {
        if !self.use_sim_time {
            let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
            return Time::from_nanos(d.as_nanos() as i64);
        }
        Time::from_nanos(self.nanos.load(Ordering::Relaxed).max(0))
    }
    pub fn has_time(&self) -> bool {
        !self.use_sim_time || self.nanos.load(Ordering::Relaxed) >= 0
    }
    /// Takes `t` as the time now; a time behind the current one counts as a jump back.
    pub fn set(&self, t: &Time) {
        let prev = self.nanos.swap(t.to_nanos(), Ordering::Relaxed);
        if prev >= 0 && t.to_nanos() < prev {
            self.jumps_back.fetch_add(1, Ordering::Relaxed);
        }
        self.ticks.send_replace(());
    }
    /// Times the clock ran back so far (a simulator started again from an earlier time).
    pub fn jumps_back(&self) -> u64 {
        self.jumps_back.load(Ordering::Relaxed)
    }
    /// Waits until the clock has run back more often than `seen` times (`jumps_back`), woken by each `set`.
    pub async fn ran_back_after(&self, seen: u64) {
        let mut ticks = self.ticks.subscribe();
        while self.jumps_back() == seen {
            if ticks.changed().await.is_err() {
                std::future::pending::<()>().await;
            }
        }
    }
    pub fn is_sim(&self) -> bool {
        self.use_sim_time
    }
    /// Whether a received message's stamp can be real: not more than `MAX_STAMP_AHEAD_S` ahead of this clock
    /// (always true before the first /clock). A store keyed by stamp would keep a forged future stamp as its
    /// newest entry for good, so such messages are dropped.
    pub fn stamp_plausible(&self, t: &Time) -> bool {
        !self.has_time() || t.to_nanos() <= self.now().to_nanos() + (MAX_STAMP_AHEAD_S * 1e9) as i64
    }
    /// Runs `fut` for at most `secs` of this clock's time; None when the time ran out. A sim clock that
    /// stops advancing (no /clock for `CLOCK_STALL_S` of wall time: the simulator is gone) also ends the wait.
    pub async fn timeout<T>(&self, secs: f64, fut: impl std::future::Future<Output = T>) -> Option<T> {
        if !self.use_sim_time {
            return match std::time::Duration::try_from_secs_f64(secs.max(0.0)) {
                Ok(d) => tokio::time::timeout(d, fut).await.ok(),
                Err(_) => Some(fut.await),
            };
        }
        let c = self.clone();
        let mut ticks = self.ticks.subscribe();
        let stall = std::time::Duration::from_secs_f64(CLOCK_STALL_S);
        let deadline = async move {
            // the clock's forward steps add up; a jump back (a simulator started again from 0) adds nothing
            let (mut last, mut last_change, mut elapsed) = (c.now().to_sec(), std::time::Instant::now(), 0.0);
            loop {
                // the next `set`; none for CLOCK_STALL_S of wall time is a clock that stopped
                if !matches!(tokio::time::timeout(stall, ticks.changed()).await, Ok(Ok(()))) {
                    break;
                }
                let t = c.now().to_sec();
                if t != last {
                    elapsed += (t - last).max(0.0);
                    (last, last_change) = (t, std::time::Instant::now());
                } else if last_change.elapsed().as_secs_f64() > CLOCK_STALL_S {
                    break;
                }
                if elapsed > secs {
                    break;
                }
            }
        };
        tokio::select! { r = fut => Some(r), _ = deadline => None }
    }
    /// Sleeps `secs` of this clock's time (bounded like `timeout` when the clock stops).
    pub async fn sleep(&self, secs: f64) {
        self.timeout(secs, std::future::pending::<()>()).await;
    }
    /// Waits for this clock's next step: the next /clock sample that moves it on (bounded like `timeout` when the
    /// clock stops), or 10 ms of wall time on a wall clock. A poll that checks its condition once a step reacts
    /// within one step of sim time however fast the simulator runs.
    pub async fn next_step(&self) {
        if self.use_sim_time {
            self.timeout(0.0, std::future::pending::<()>()).await;
        } else {
            tokio::time::sleep(std::time::Duration::from_millis(10)).await;
        }
    }
}

/// Notices the clock running back: a simulator started again from an earlier time (by hand, or by a launcher
/// that does not carry the graph's clock on as `launch` does). What a node keeps by stamp from before the jump
/// would outrank every new message (a newest stamp that new frames must pass, an oldest-first eviction that
/// evicts the new frames), so on a jump the node clears it, as tf2 clears its buffer on a jump back in time.
pub struct ClockJumps {
    clock: SimClock,
    log: Logger,
    seen: u64,
    /// what the node clears, for the log line
    what: &'static str,
}

impl ClockJumps {
    pub fn new(clock: &SimClock, log: &Logger, what: &'static str) -> Self {
        ClockJumps { clock: clock.clone(), log: log.clone(), seen: clock.jumps_back(), what }
    }
    /// Whether the clock ran back since the last call (or since `new`); logs what the caller now clears.
    pub fn ran_back(&mut self) -> bool {
        let n = self.clock.jumps_back();
        if n == self.seen {
            return false;
        }
        self.seen = n;
        self.log.warn(format!("the clock ran back to {:.2} s (a new simulator): {} cleared", self.clock.now().to_sec(), self.what));
        true
    }
    /// Waits until the clock runs back (after the last call, or `new`), and logs it as `ran_back` does.
    pub async fn next(&mut self) {
        self.clock.ran_back_after(self.seen).await;
        self.ran_back();
    }
}

/// Wall seconds without a sample of a stream that always flows while the simulator runs (/clock, the joint
/// states), while discovery knows a publisher of it, after which a node makes its reader again (doubling up to
/// `RESUBSCRIBE_MAX_S` while none comes).
pub const RESUBSCRIBE_S: f64 = 5.0;
pub const RESUBSCRIBE_MAX_S: f64 = 60.0;

/// A reader of a stream that always flows while a simulator runs, made again when it hears nothing.
pub struct SteadyStream<M> {
    sub: Subscription<M>,
    topic: ros2_client::dds::rustdds::Topic,
    qos: QosProfile,
    ros: Context,
    log: Logger,
    name: String,
}

impl<M: 'static + serde::de::DeserializeOwned> SteadyStream<M> {
    /// Subscribes `name` (type `ty`, QoS `q`) on `node`.
    pub fn subscribe(node: &mut PincerNode, name: &str, ty: (&str, &str), q: &QosProfile) -> Result<Self> {
        let (sub, topic) = node.subscribe_with_topic(name, ty, q)?;
        let name = node.resolve(name);
        Ok(SteadyStream { sub, topic, qos: q.clone(), ros: node._context.clone(), log: node.log.clone(), name })
    }

    /// The samples as a stream, read by a task that runs `run`: up to `depth` samples wait for the consumer,
    /// and while that many wait a newer one is dropped (as a reader's history of `depth` would lose them).
    pub fn spawn_stream(self, depth: usize) -> impl futures::Stream<Item = M> + Send
    where
        M: Send + Sync,
    {
        let (tx, rx) = tokio::sync::mpsc::channel(depth.max(1));
        tokio::spawn(self.run(move |m| {
            let _ = tx.try_send(m);
        }));
        futures::stream::unfold(rx, |mut rx| async move { rx.recv().await.map(|m| (m, rx)) })
    }

    /// Gives every sample to `on`, for as long as the node runs. A reader that hears nothing for `RESUBSCRIBE_S`
    /// of wall time while the participant's discovery knows a publisher of the topic is made again, and each
    /// time is logged: a Fast DDS participant (the simulator) that starts at the moment a node announces its
    /// readers can drop those announcements for good (docs/faults.md, "Discovery of a node that starts under a
    /// running graph"), and then never sends to the reader, while the new reader's announcement reaches it.
    pub async fn run(self, mut on: impl FnMut(M)) {
        let SteadyStream { mut sub, topic, qos, ros, log, name } = self;
        let participant = ros.domain_participant();
        let dds_topic = ros2_client::dds::rustdds::TopicDescription::name(&topic);
        let mut quiet = RESUBSCRIBE_S;
        loop {
            {
                let s = sub.async_stream();
                futures::pin_mut!(s);
                loop {
                    match tokio::time::timeout(std::time::Duration::from_secs_f64(quiet), s.next()).await {
                        Ok(None) => return,
                        Ok(Some(Err(_))) => continue,
                        Ok(Some(Ok((m, _)))) => {
                            quiet = RESUBSCRIBE_S;
                            on(m)
                        }
                        Err(_) => {
                            let writers =
                                participant.discovered_writers().iter().filter(|w| w.publication_topic_data.topic_name == dds_topic).count();
                            if writers > 0 {
                                log.warn(format!(
                                    "no {n} sample for {quiet:.0} s of wall time although {writers} publisher(s) of {n} are discovered: \
                                     subscribing to {n} again",
                                    n = name
                                ));
                                quiet = (2.0 * quiet).min(RESUBSCRIBE_MAX_S);
                                break;
                            }
                        }
                    }
                }
            }
            // the old reader goes first: two readers of /clock in one participant missed writers
            // (vendor/ros2-client/PINCER.md)
            drop(sub);
            sub = match ros.create_subscription::<M>(&topic, Some(qos.clone())) {
                Ok(s) => s,
                Err(e) => {
                    log.error(format!("could not subscribe to {name} again: {e:?}"));
                    return;
                }
            };
        }
    }
}

/// Waits up to `timeout_s` of `clock`'s time until something subscribes to `publisher` (made by `node`): a
/// command published before its driver's reader matched is lost. Err says that nothing subscribes to `topic`
/// and asks whether `driver` runs.
pub async fn subscriber_within<M: serde::Serialize>(
    publisher: &Publisher<M>,
    node: &Node,
    clock: &SimClock,
    timeout_s: f64,
    topic: &str,
    driver: &str,
) -> std::result::Result<(), String> {
    if publisher.get_subscription_count(node) > 0 || clock.timeout(timeout_s, publisher.wait_for_subscription(node)).await.is_some() {
        return Ok(());
    }
    Err(format!("nothing subscribes to {topic} after {timeout_s:.1} s of sim time: is {driver} running?"))
}

/// Wall seconds without a /clock tick after which a sim-time wait gives up (the simulator is gone).
pub const CLOCK_STALL_S: f64 = 30.0;

/// The parameters a node lets change while it runs (`ros2 param set`), and the values in force: a
/// set over the parameter service is checked (declared, of its type, named in the node's run-time list,
/// the node's own validation) and, once accepted, is here and bumps `version`.
#[derive(Clone)]
pub struct LiveParams {
    values: Arc<std::sync::Mutex<Params>>,
    version: Arc<std::sync::atomic::AtomicU64>,
}

impl LiveParams {
    /// The parameters now in force.
    pub fn snapshot(&self) -> Params {
        self.values.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
    /// Counts accepted changes: a node compares it with the value it last applied.
    pub fn version(&self) -> u64 {
        self.version.load(Ordering::Relaxed)
    }
    /// The snapshot when it changed since `seen` (which is updated), else None.
    pub fn changed(&self, seen: &mut u64) -> Option<Params> {
        let v = self.version();
        (v != *seen).then(|| {
            *seen = v;
            self.snapshot()
        })
    }
    /// When the parameters changed since `seen` (which is updated): builds the node's configuration `C` from
    /// them and hands it to `apply`, then logs "the new values apply from `from`" or why they were not applied
    /// (an invalid set, or `apply`'s own Err, leaves the values in use as they were).
    pub fn apply_changed<C: crate::config::NodeConfig>(
        &self,
        seen: &mut u64,
        log: &Logger,
        from: &str,
        apply: impl FnOnce(C) -> std::result::Result<(), String>,
    ) {
        let Some(p) = self.changed(seen) else { return };
        match C::from_params(&p).map_err(|e| e.to_string()).and_then(apply) {
            Ok(()) => log.info(format!("parameters changed: the new values apply from {from}")),
            Err(e) => log.error(format!("parameters changed but not applied: {e}")),
        }
    }
}

/// A node's own check of a whole parameter set (e.g. building its config struct); Err says why not.
pub type ParamCheck = fn(&Params) -> std::result::Result<(), String>;

/// A started node: the ros2-client node, its parameters, its clock and a logger to /rosout.
pub struct PincerNode {
    pub node: Node,
    /// the parameters at start-up
    pub params: Params,
    /// the run-time parameters' values in force (see `start_with_runtime`)
    pub live: LiveParams,
    pub clock: SimClock,
    pub log: Logger,
    pub name: String,
    /// `-r from:=to` remappings, applied to every topic and action name the node uses
    remaps: Vec<(String, String)>,
    /// the parameters that may be set while the node runs (see `start_with_runtime`)
    runtime: Vec<String>,
    _context: Context,
}

/// Parses `from:=to` remappings; both names absolute (`/...`).
pub fn parse_remaps(args: &[String]) -> Result<Vec<(String, String)>> {
    args.iter()
        .map(|a| {
            let (f, t) = a.split_once(":=").ok_or_else(|| anyhow!("remap '{a}' is not from:=to"))?;
            let (f, t) = (f.trim(), t.trim());
            for n in [f, t] {
                if !n.starts_with('/') || n.len() < 2 || n.ends_with('/') || n.contains("//") || n.contains(char::is_whitespace) {
                    return Err(anyhow!("remap '{a}': '{n}' is not an absolute ROS name like /pincer/camera/image"));
                }
            }
            Ok((f.to_string(), t.to_string()))
        })
        .collect()
}

/// `use_sim_time`'s description on every node.
pub const USE_SIM_TIME_DOC: &str = "stamps and waits on /clock (the simulator's time) instead of wall time";

/// Logs to /rosout and to stderr.
#[derive(Clone)]
pub struct Logger {
    handle: Arc<NodeLoggingHandle>,
    name: String,
}

impl Logger {
    pub fn log(&self, level: LogLevel, msg: &str) {
        let tag = match level {
            LogLevel::Fatal => "FATAL",
            LogLevel::Error => "ERROR",
            LogLevel::Warn => "WARN",
            LogLevel::Info => "INFO",
            LogLevel::Debug => "DEBUG",
        };
        eprintln!("[{tag}] [{}]: {msg}", self.name);
        self.handle.rosout_raw(ros2_client::builtin_interfaces::Time::now(), level, &self.name, msg, file!(), "", line!());
    }
    pub fn info(&self, msg: impl AsRef<str>) {
        self.log(LogLevel::Info, msg.as_ref())
    }
    pub fn warn(&self, msg: impl AsRef<str>) {
        self.log(LogLevel::Warn, msg.as_ref())
    }
    pub fn error(&self, msg: impl AsRef<str>) {
        self.log(LogLevel::Error, msg.as_ref())
    }
}

impl PincerNode {
    /// Builds the node: parameters (defaults, then the params file, then overrides), declared on the node so
    /// `ros2 param list` sees them; spawns the spinner and, with `use_sim_time`, the /clock listener.
    pub fn start(name: &str, defaults: &[(&str, ParameterValue)], args: &NodeArgs) -> Result<PincerNode> {
        Self::start_with_runtime(name, defaults, args, &[], |_| Ok(()))
    }

    /// Like `start`, for a node whose parameters are one `node_config!` struct `C`: every parameter but those in
    /// `read_only` may be set while the node runs, each set checked by `C`'s own validation first. Also returns
    /// `C` as read at start-up.
    pub fn start_config<C: crate::config::NodeConfig>(name: &str, args: &NodeArgs, read_only: &[&str]) -> Result<(PincerNode, C)> {
        fn check<C: crate::config::NodeConfig>(p: &Params) -> std::result::Result<(), String> {
            C::from_params(p).map(|_| ()).map_err(|e| e.to_string())
        }
        let defaults = C::defaults();
        let runtime: Vec<&str> = defaults.iter().map(|(k, _)| *k).filter(|k| !read_only.contains(k)).collect();
        let n = Self::start_with_runtime(name, &defaults, args, &runtime, check::<C>)?;
        n.document(&C::docs());
        let c = C::from_params(&n.params)?;
        Ok((n, c))
    }

    /// Gives each parameter of `docs` (name, documentation as `node_config!`'s `fields()` has it) its description
    /// for `ros2 param describe`, one line of text.
    pub fn document(&self, docs: &[(&str, &str)]) {
        for (k, doc) in docs {
            if self.params.iter().any(|(p, _)| p.as_str() == *k) {
                let text = doc.split_whitespace().collect::<Vec<_>>().join(" ");
                self.node.describe_parameter(k, &text, "", !self.runtime.iter().any(|r| r == k));
            }
        }
    }

    /// Like `start`, and the parameters named in `runtime` may be set while the node runs (each set is
    /// checked by `check` on the whole set first); setting any other parameter is refused as read-only.
    pub fn start_with_runtime(
        name: &str,
        defaults: &[(&str, ParameterValue)],
        args: &NodeArgs,
        runtime: &[&str],
        check: ParamCheck,
    ) -> Result<PincerNode> {
        // RUST_LOG (env_logger's syntax, e.g. rustdds::discovery=info) shows the DDS libraries' own log on stderr
        if std::env::var_os("RUST_LOG").is_some() {
            let _ = env_logger::Builder::from_default_env().format_timestamp_millis().try_init();
        }
        let remaps = parse_remaps(&args.remaps)?;
        let mut all: Vec<(&str, ParameterValue)> = vec![("use_sim_time", ParameterValue::Boolean(true))];
        all.extend(defaults.iter().cloned());
        let mut params = Params::new(&all);
        for f in &args.params_file {
            params.load_file(f, name)?;
        }
        for o in &args.overrides {
            params.apply_override(o)?;
        }
        let ctx = context()?;
        let live = LiveParams { values: Arc::new(std::sync::Mutex::new(params.clone())), version: Arc::default() };
        let runtime: Vec<String> = runtime.iter().map(|s| s.to_string()).collect();
        // the declarations while the node is created go through the validator too: it checks only sets after that
        let running = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (l, rt, up) = (live.clone(), runtime.clone(), running.clone());
        let validator = move |k: &str, v: &ParameterValue| -> std::result::Result<(), String> {
            if !up.load(Ordering::Relaxed) {
                return Ok(());
            }
            if !rt.iter().any(|r| r == k) {
                return Err(format!(
                    "parameter '{k}' is read-only while the node runs (set it in the params file or with -p and restart); \
                     run-time parameters: {}",
                    if rt.is_empty() { "none".to_string() } else { rt.join(", ") }
                ));
            }
            let mut candidate = l.snapshot();
            candidate.set(k, v.clone()).map_err(|e| e.to_string())?;
            check(&candidate)
        };
        let (l, up) = (live.clone(), running.clone());
        let apply = move |k: &str, v: &ParameterValue| -> std::result::Result<(), String> {
            if !up.load(Ordering::Relaxed) {
                return Ok(());
            }
            let mut g = l.values.lock().unwrap_or_else(|e| e.into_inner());
            g.set(k, v.clone()).map_err(|e| e.to_string())?;
            l.version.fetch_add(1, Ordering::Relaxed);
            Ok(())
        };
        let mut opts = NodeOptions::new()
            .enable_rosout(true)
            .start_parameter_services(true)
            .parameter_validator(Box::new(validator))
            .parameter_set_action(Box::new(apply));
        for (k, v) in params.iter() {
            opts = opts.declare_parameter(k, v.clone());
        }
        let mut node = ctx
            .new_node(NodeName::new("/", name).map_err(|e| anyhow!("node name {name}: {e:?}"))?, opts)
            .map_err(|e| anyhow!("create node {name}: {e:?}"))?;
        for (k, _) in params.iter() {
            // `ros2 param describe` says which parameters are read-only while the node runs; `document` adds the text
            let text = if k.as_str() == "use_sim_time" { USE_SIM_TIME_DOC } else { "" };
            node.describe_parameter(k, text, "", !runtime.iter().any(|r| r == k));
        }
        running.store(true, Ordering::Relaxed);
        let spinner = node.spinner().map_err(|e| anyhow!("spinner: {e:?}"))?;
        tokio::spawn(async move {
            if let Err(e) = spinner.spin().await {
                eprintln!("spinner stopped: {e:?}");
            }
        });
        let clock = if crate::config::field::<bool>(&params, "use_sim_time")? { SimClock::sim() } else { SimClock::wall() };
        let log = Logger { handle: Arc::new(node.logging_handle()), name: name.to_string() };
        let mut pn = PincerNode { node, params, live, clock, log, name: name.to_string(), remaps, runtime, _context: ctx };
        if pn.clock.use_sim_time {
            let clock = SteadyStream::<Clock>::subscribe(&mut pn, "/clock", Clock::TYPE, &qos::sensor(1))?;
            let (c, log) = (pn.clock.clone(), pn.log.clone());
            // a damaged or forged /clock sample would move every sim-time wait and stamp check
            let mut filter = crate::clock::ClockFilter::default();
            tokio::spawn(clock.run(move |m: Clock| {
                let restarts = filter.restarts;
                if filter.accept(m.clock.to_nanos()) {
                    c.set(&m.clock);
                    if filter.restarts > restarts {
                        log.warn(format!("/clock started again at {:.2} s: a new simulator", m.clock.to_sec()));
                    }
                } else if filter.refused <= 10 || filter.refused % 1000 == 0 {
                    log.warn(format!(
                        "refused a /clock sample of {:.3} s (this clock: {:.3} s; {} refused so far)",
                        m.clock.to_sec(),
                        c.now().to_sec(),
                        filter.refused
                    ));
                }
            }));
        }
        Ok(pn)
    }

    /// `name` after the node's remappings (the first that matches).
    pub fn resolve(&self, name: &str) -> String {
        self.remaps.iter().find(|(f, _)| f == name).map(|(_, t)| t.clone()).unwrap_or_else(|| name.to_string())
    }

    /// The topic `name` of type `ty` on this node's participant, with the DDS QoS `q` (readers: `reader_topic_qos`).
    fn topic(&mut self, name: &str, ty: (&str, &str), q: &QosPolicies) -> Result<ros2_client::dds::rustdds::Topic> {
        let resolved = self.resolve(name);
        let name: &str = &resolved;
        let (ns, base) = match name.rsplit_once('/') {
            Some(("", b)) => ("/", b),
            Some((ns, b)) => (ns, b),
            None => ("/", name),
        };
        let n = Name::new(ns, base).map_err(|e| anyhow!("topic name {name}: {e:?}"))?;
        let node = NodeName::new("/", &self.name).map_err(|e| anyhow!("node name {}: {e:?}", self.name))?;
        // RustDDS's receive cache keeps 64 samples of every topic unless the topic's QoS bounds it, whatever
        // the reader's KEEP_LAST depth: for a 640x400 image topic that is 49 MB in each subscribing process.
        // ros2-client's QosProfile cannot carry resource limits, so the topic is made on the participant.
        self.participant()
            .create_topic(n.to_dds_name("rt", &node, ""), MessageTypeName::new(ty.0, ty.1).dds_msg_type(), q, TopicKind::NoKey)
            .map_err(|e| anyhow!("topic {name}: {e:?}"))
    }

    pub fn subscribe<M: Message + 'static>(&mut self, name: &str, ty: (&str, &str), q: &QosProfile) -> Result<Subscription<M>> {
        Ok(self.subscribe_with_topic(name, ty, q)?.0)
    }

    /// `subscribe`, and the topic it reads (to make the reader again: `SteadyStream`).
    fn subscribe_with_topic<M: 'static>(
        &mut self,
        name: &str,
        ty: (&str, &str),
        q: &QosProfile,
    ) -> Result<(Subscription<M>, ros2_client::dds::rustdds::Topic)> {
        let t = self.topic(name, ty, &reader_topic_qos(q))?;
        let sub = self.node.create_subscription::<M>(&t, Some(q.clone())).map_err(|e| anyhow!("subscribe {name}: {e:?}"))?;
        Ok((sub, t))
    }

    pub fn publisher<M: Message + serde::Serialize>(&mut self, name: &str, ty: (&str, &str), q: &QosProfile) -> Result<Publisher<M>> {
        let t = self.topic(name, ty, &QosPolicies::from(q))?;
        self.node.create_publisher::<M>(&t, Some(q.clone())).map_err(|e| anyhow!("publisher {name}: {e:?}"))
    }

    /// The DDS participant underneath (untyped readers and writers, discovery data).
    pub fn participant(&self) -> ros2_client::dds::rustdds::DomainParticipant {
        self._context.domain_participant()
    }

    pub fn header(&self, frame_id: &str) -> Header {
        Header { stamp: self.clock.now(), frame_id: frame_id.to_string() }
    }

    /// Waits (bounded) for the first /clock message so stamps are meaningful.
    pub async fn wait_for_clock(&self, timeout: std::time::Duration) -> Result<()> {
        let t0 = std::time::Instant::now();
        while !self.clock.has_time() {
            if t0.elapsed() > timeout {
                return Err(anyhow!(
                    "no /clock after {:.0} s (is sim_bridge running in ROS_DOMAIN_ID {}?)",
                    timeout.as_secs_f64(),
                    domain_id().unwrap_or(0)
                ));
            }
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        }
        Ok(())
    }
}

/// The latest position of every joint named on a JointState topic, kept current by a task of its own.
#[derive(Clone, Default)]
pub struct JointCache(Arc<std::sync::Mutex<std::collections::HashMap<String, f64>>>);

impl JointCache {
    /// Subscribes `topic` (reliable) on `node` and keeps the cache current (a `SteadyStream`: the joint states
    /// flow while the simulator runs).
    pub fn subscribe(node: &mut PincerNode, topic: &str) -> Result<JointCache> {
        let sub = SteadyStream::<JointState>::subscribe(node, topic, JointState::TYPE, &qos::reliable(10))?;
        let cache = JointCache::default();
        let w = cache.clone();
        tokio::spawn(sub.run(move |m: JointState| w.update(&m)));
        Ok(cache)
    }

    pub fn update(&self, m: &JointState) {
        let mut g = self.0.lock().unwrap_or_else(|e| e.into_inner());
        for (k, v) in m.name.iter().zip(&m.position) {
            g.insert(k.clone(), *v);
        }
    }

    /// The positions of `names` in that order; None until every one has been heard of.
    pub fn get(&self, names: &[String]) -> Option<Vec<f64>> {
        let g = self.0.lock().unwrap_or_else(|e| e.into_inner());
        names.iter().map(|n| g.get(n).copied()).collect()
    }
}

/// Builds one diagnostic status with key/values.
pub fn diag_status(level: u8, name: &str, message: &str, values: &[(&str, String)]) -> DiagnosticStatus {
    DiagnosticStatus {
        level,
        name: name.to_string(),
        message: message.to_string(),
        hardware_id: String::new(),
        values: values.iter().map(|(k, v)| KeyValue { key: k.to_string(), value: v.clone() }).collect(),
    }
}

pub fn diagnostics_publisher(node: &mut PincerNode) -> Result<Publisher<DiagnosticArray>> {
    node.publisher("/diagnostics", DiagnosticArray::TYPE, &qos::reliable(10)).context("diagnostics")
}

/// Publishes `status()` on /diagnostics once a second (wall time: health reports keep coming when the
/// simulator stops), stamped with the node's clock, from a task of its own.
pub fn spawn_diagnostics(node: &mut PincerNode, status: impl Fn() -> DiagnosticStatus + Send + 'static) -> Result<()> {
    let diag = diagnostics_publisher(node)?;
    let clock = node.clock.clone();
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(std::time::Duration::from_secs(1));
        loop {
            tick.tick().await;
            let header = Header { stamp: clock.now(), frame_id: String::new() };
            let _ = diag.async_publish(DiagnosticArray { header, status: vec![status()] }).await;
        }
    });
    Ok(())
}

static SHUTDOWN: std::sync::OnceLock<tokio::sync::watch::Receiver<bool>> = std::sync::OnceLock::new();

/// Completes once Ctrl-C (SIGINT) or SIGTERM has been received, also when the signal came before this
/// call: one listener task per process records it (a fresh `ctrl_c()` per loop iteration would miss a
/// signal that arrives between iterations, and the node would be killed instead of stopping).
pub async fn shutdown_signal() {
    let mut rx = SHUTDOWN
        .get_or_init(|| {
            let (tx, rx) = tokio::sync::watch::channel(false);
            tokio::spawn(async move {
                let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).expect("SIGTERM handler");
                tokio::select! { _ = tokio::signal::ctrl_c() => {}, _ = term.recv() => {} }
                let _ = tx.send(true);
                // keep the sender alive so receivers never see a closed channel
                std::future::pending::<()>().await;
            });
            rx
        })
        .clone();
    let _ = rx.wait_for(|v| *v).await;
}

/// A node's `main`: runs `node` on a two-worker tokio runtime; an error is printed as FATAL and exits 1.
pub fn run_node<F: std::future::Future<Output = Result<()>>>(name: &str, node: F) {
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("tokio runtime");
    if let Err(e) = rt.block_on(node) {
        eprintln!("[FATAL] [{name}]: {e:#}");
        std::process::exit(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_clock_set_behind_its_time_counts_a_jump_back() {
        let c = SimClock::sim();
        assert!(!c.has_time());
        for (t, jumps) in [(5.0, 0), (5.01, 0), (5.01, 0), (0.2, 1), (0.21, 1), (0.1, 2)] {
            c.set(&Time::from_nanos((t * 1e9) as i64));
            assert_eq!(c.jumps_back(), jumps, "after {t} s");
        }
        assert_eq!(SimClock::wall().jumps_back(), 0);
    }

    #[test]
    fn a_sim_time_wait_counts_the_time_run_through_a_jump_back() {
        let rt = tokio::runtime::Builder::new_current_thread().enable_time().build().unwrap();
        let c = SimClock::sim();
        c.set(&Time::from_nanos(100_000_000_000));
        let ticker = {
            let c = c.clone();
            async move {
                // 0.3 s from 100 s, then a simulator from 0: 0.3 s more
                let mut ns: i64 = 100_000_000_000;
                for i in 0..400 {
                    tokio::time::sleep(std::time::Duration::from_millis(1)).await;
                    ns = if i == 30 { 0 } else { ns + 10_000_000 };
                    c.set(&Time::from_nanos(ns));
                }
            }
        };
        let waited = rt.block_on(async {
            let waiter = c.timeout(0.5, std::future::pending::<()>());
            tokio::select! { r = waiter => Some(c.now().to_sec()).filter(|_| r.is_none()), _ = ticker => None }
        });
        // the wait ends 0.5 s of sim time after it began: 0.2 s past the jump back, not at 100.5 s
        let t = waited.expect("the wait ended before the clock stopped");
        assert!((0.15..0.3).contains(&t), "ended at {t} s");
    }

    #[test]
    fn a_sim_time_wait_ends_at_the_clock_sample_that_passes_it() {
        // the clock steps 10 ms of sim time as fast as the runtime turns (far ahead of real time): a wait that
        // polled the clock in wall time would overrun by many steps; one woken by each sample ends at the first
        // past it
        let rt = tokio::runtime::Builder::new_current_thread().enable_time().build().unwrap();
        let c = SimClock::sim();
        c.set(&Time::from_nanos(1_000_000_000));
        let ticker = {
            let c = c.clone();
            async move {
                for i in 1..=2000i64 {
                    for _ in 0..4 {
                        tokio::task::yield_now().await;
                    }
                    c.set(&Time::from_nanos(1_000_000_000 + i * 10_000_000));
                }
                // then the simulator starts again from 0
                tokio::task::yield_now().await;
                c.set(&Time::from_nanos(0));
                std::future::pending::<()>().await
            }
        };
        let (waited, ran_back) = rt.block_on(async {
            let waits = async {
                let waited = c.timeout(0.05, std::future::pending::<()>()).await.map(|_| ()).ok_or(c.now().to_sec());
                c.ran_back_after(c.jumps_back()).await;
                (waited, c.now().to_sec())
            };
            let bounded = tokio::time::timeout(std::time::Duration::from_secs(10), waits);
            tokio::select! { r = bounded => r.expect("the waits did not end within 10 s"), _ = ticker => unreachable!() }
        });
        let t = waited.expect_err("the wait timed out");
        assert!((1.05..1.065).contains(&t), "ended at {t} s");
        assert_eq!((ran_back, c.jumps_back()), (0.0, 1));
    }

    #[test]
    fn a_keep_last_topic_bounds_the_samples_its_readers_keep() {
        for (q, depth) in [(qos::sensor(2), 2), (qos::reliable(10), 10), (qos::latched(), 1)] {
            let d = reader_topic_qos(&q);
            let r = d.resource_limits().expect("resource limits set");
            assert_eq!((r.max_samples, r.max_samples_per_instance, r.max_instances), (depth, depth, 1));
            assert_eq!(d.history(), Some(ros2_client::dds::rustdds::policy::History::KeepLast { depth }));
            assert_eq!(QosProfile::from(&d), q, "the rest of the profile is kept");
        }
        let all = QosProfile::publisher_default().history(History::KeepAll);
        assert!(reader_topic_qos(&all).resource_limits().is_none(), "KEEP_ALL keeps RustDDS's own bound");
    }

    #[test]
    fn remaps_need_absolute_names_on_both_sides() {
        let r = parse_remaps(&["/pincer/camera/image:=/cam2/image".into()]).unwrap();
        assert_eq!(r, vec![("/pincer/camera/image".to_string(), "/cam2/image".to_string())]);
        for bad in ["image:=/x", "/a:=b", "/a=/b", "/a:=/", "/a:=/b c", "/a//b:=/c"] {
            let e = parse_remaps(&[bad.to_string()]).unwrap_err().to_string();
            assert!(e.contains(bad), "{bad}: {e}");
        }
    }
}
