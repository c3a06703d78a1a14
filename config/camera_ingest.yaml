camera_ingest:
  ros__parameters:
    use_sim_time: true
    input_image: /cameras/right_hand_camera/image_raw
    input_camera_info: /cameras/right_hand_camera/camera_info
    output_image: /pincer/camera/image
    output_camera_info: /pincer/camera/camera_info
    expected_rate_hz: 10.0
    diagnostics_period_s: 1.0
