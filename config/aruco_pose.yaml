# aruco_pose: ArUco detection and solvePnP (IPPE_SQUARE) pose with the live camera_info (nodes/aruco_pose).
# Every parameter but diagnostics_period_s and camera_hz may be set while the node runs (`param set`); it applies from the next frame.
aruco_pose:
  ros__parameters:
    use_sim_time: true
    dictionary: 4x4_50
    marker_side: 0.030            # black square side, metres (sim_bridge's marker plates)
    publish_tf: true
    frame_prefix: aruco_          # /tf child frame aruco_<id>, parent = the camera optical frame
    diagnostics_period_s: 1.0
