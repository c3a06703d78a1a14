# recorder (pincer_bag record --params-file config/recorder.yaml): rosbag2 directory with MCAP storage.
recorder:
  ros__parameters:
    use_sim_time: false       # receive times are wall time, as rosbag2's
    compression: zstd         # zstd | lz4 | none (per chunk)
    chunk_size_mb: 4.0        # target uncompressed chunk size
    chunk_max_age_s: 1.0      # a chunk is closed at least this often: what SIGKILL can lose
    metadata_every_s: 2.0     # metadata.yaml refreshed while recording
    queue_depth: 100          # DDS reader history per topic
    discovery_period_s: 0.25  # how often new topics are looked for
    progress_every_s: 5.0
    exclude: []               # topics never recorded
