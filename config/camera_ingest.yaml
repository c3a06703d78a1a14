camera_ingest:
  ros__parameters:
    use_sim_time: true
    expected_rate_hz: 10.0
    diagnostics_period_s: 1.0
