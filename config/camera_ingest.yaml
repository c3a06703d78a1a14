camera_ingest:
  ros__parameters:
    use_sim_time: true
    diagnostics_period_s: 1.0
