//! Pincer's rosbag2 tools: a recorder (any topics, all by default, into a rosbag2 directory with chunked,
//! compressed MCAP storage and full `ros2msg` schemas), a player (recorded speed or faster, a subset of
//! topics, /clock), `info` and `reindex` (repairs a bag whose recorder was killed). The library parts run
//! without DDS; `main.rs` is the thin ROS plumbing.
pub mod bag;
pub mod metadata;
pub mod raw;
pub mod schema;

pincer_common::node_config! {
    /// The recorder's parameters (`config/recorder.yaml`).
    pub struct RecorderConfig {
        /// receive times are wall time, as rosbag2's
        use_sim_time: bool = false,
        /// per-chunk compression: zstd, lz4 or none
        compression: String = "zstd".into(),
        /// target uncompressed chunk size, MB
        chunk_size_mb: f64 = 4.0,
        /// a chunk is closed at least this often, s: what SIGKILL can lose
        chunk_max_age_s: f64 = 1.0,
        /// metadata.yaml is refreshed this often while recording, s
        metadata_every_s: f64 = 2.0,
        /// DDS reader history per topic
        queue_depth: u32 = 100,
        /// how often new topics are looked for, s
        discovery_period_s: f64 = 0.25,
        /// how often progress is logged, s
        progress_every_s: f64 = 5.0,
        /// topics never recorded
        exclude: Vec<String> = vec![],
    }
}

impl pincer_common::config::Validate for RecorderConfig {
    fn validate(&self) -> Result<(), String> {
        pincer_common::config::one_of("compression", &self.compression, &["zstd", "lz4", "none"])?;
        pincer_common::config::positive(&[
            ("chunk_size_mb", self.chunk_size_mb),
            ("chunk_max_age_s", self.chunk_max_age_s),
            ("metadata_every_s", self.metadata_every_s),
            ("discovery_period_s", self.discovery_period_s),
            ("progress_every_s", self.progress_every_s),
        ])?;
        if !(1..=100_000).contains(&self.queue_depth) {
            return Err(format!("queue_depth must be 1..100000, got {}", self.queue_depth));
        }
        Ok(())
    }
}

/// RTPS timestamp (seconds + 2^-32 fractions) to ns since the epoch.
pub fn rtps_nanos(t: ros2_client::dds::rustdds::Timestamp) -> u64 {
    let ticks = t.to_ticks();
    (ticks >> 32) * 1_000_000_000 + (((ticks & 0xffff_ffff) * 1_000_000_000) >> 32)
}

/// Wall time now, ns since the epoch.
pub fn now_nanos() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}
