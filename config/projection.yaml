# projection: pinhole back-projection of the grasp pixel into base, grasp yaw (nodes/projection).
projection:
  ros__parameters:
    use_sim_time: true
    observation_topic: /pincer/object/observation
    workspace_topic: /pincer/workspace/polygon
    detections_topic: /pincer/marker/detections
    input_image: /pincer/camera/image
    input_camera_info: /pincer/camera/camera_info
    target_topic: /pincer/grasp/target
    pixel_source: centroid        # centroid | grasp_point (the best of grasp_point's candidates, per frame)
    candidates_topic: /pincer/grasp/candidates
    pose_topic: /pincer/grasp/pose
    debug_topic: /pincer/debug/image/compressed
    plan_topic: /pincer/grasp/plan   # grasp_exec's grasp plans, drawn on the debug image
    plan_draw_top: 3                # the plan's best this many grasps are drawn (the chosen one in yellow)
    base_frame: base
    board_plane_z: -0.196         # board top in base (table 0.73 + board 0.004 - base 0.93)
    grasp_height: 0.015           # without a marker: project onto the board plane raised by this
    marker_min_side_px: 40.0      # a marker gives the depth only when at least this large in the image
    max_object_height: 0.20       # ... and when its plane lies between the board and this height above it
    tf_tolerance_s: 0.1
    debug_image: true
    debug_format: jpeg            # jpeg | png
    debug_jpeg_quality: 80
    diagnostics_period_s: 1.0
