//! Pincer's rosbag2 tools: a recorder (any topics, all by default, into a rosbag2 directory with chunked,
//! compressed MCAP storage and full `ros2msg` schemas), a player (recorded speed or faster, a subset of
//! topics, /clock), `info` and `reindex` (repairs a bag whose recorder was killed). The library parts run
//! without DDS; `main.rs` is the thin ROS plumbing.
pub mod bag;
pub mod metadata;
pub mod raw;
pub mod schema;

/// RTPS timestamp (seconds + 2^-32 fractions) to ns since the epoch.
pub fn rtps_nanos(t: ros2_client::dds::rustdds::Timestamp) -> u64 {
    let ticks = t.to_ticks();
    (ticks >> 32) * 1_000_000_000 + (((ticks & 0xffff_ffff) * 1_000_000_000) >> 32)
}

/// Wall time now, ns since the epoch.
pub fn now_nanos() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}
