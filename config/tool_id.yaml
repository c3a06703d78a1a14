# tool_id: hand-tool type, size class and grasp region from PCA + MLP (nodes/tool_id).
# board_distance and max_rate_hz may be set while the node runs (`param set`); they apply from the next frame.
tool_id:
  ros__parameters:
    use_sim_time: true
    model_dir: out/tool_id/model      # model.json, mlp.json, pca.bin (launch_scripts/setup trains it)
    board_distance: 45.0              # pixels inside the outline this close to the board colour are holes (contour's diff_threshold)
    diagnostics_period_s: 1.0
    max_rate_hz: 0.0              # classify at most this often (frame stamps; 0 = every frame: ~40 ms CPU each); the trial uses 3
