# projection: pinhole back-projection of the grasp pixel into base, grasp yaw (nodes/projection).
# Every parameter but board_plane_z, base_frame and diagnostics_period_s may be set while the node runs (`param set`); it applies from the next frame.
projection:
  ros__parameters:
    use_sim_time: true
    pixel_source: centroid        # centroid | grasp_point (the best of grasp_point's candidates, per frame)
    plan_draw_top: 3                # the plan's best this many grasps are drawn (the chosen one in yellow)
    base_frame: base
    grasp_height: 0.015           # without a marker: project onto the board plane raised by this
    marker_min_side_px: 40.0      # a marker gives the depth only when at least this large in the image
    max_object_height: 0.20       # ... and when its plane lies between the board and this height above it
    tf_tolerance_s: 0.1
    debug_image: true
    debug_format: jpeg            # jpeg | png
    debug_jpeg_quality: 80
    diagnostics_period_s: 1.0
