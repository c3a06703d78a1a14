# contour: workspace board by colour + convex hull, object by background subtraction (nodes/contour).
contour:
  ros__parameters:
    use_sim_time: true
    # board_rgb comes from config/scene.yaml (shared with the simulator)
    board_hue_tolerance: 15       # board filter: hues within this of board_rgb's (OpenCV H 0..180)
    board_saturation_min: 100
    board_value_min: 25
    min_board_fraction: 0.05      # less board than this share of the image = "no board"
    diff_threshold: 45.0          # B,G,R distance from the board colour model that makes a pixel "object"
    faint_fraction: 0.5           # pixels farther than this x diff_threshold join the object they touch; a blob of them alone: LOW_CONTRAST
                                  # (0.33 took the soft dark spot an empty board shows under the camera, up to 36 levels, for one)
    min_blob_area_px: 80.0
    edge_margin_px: 3             # band inside the hull boundary that is not searched
    model_alpha: 0.3              # EMA rate of the board colour model
    relight_jump: 0.15            # relative lightness jump that resets the model (a light change)
    max_contour_points: 400
    track_gate_px: 20.0           # /pincer/objects: an object keeps its id while its centroid moves at most this far per frame
    track_max_missed: 10          # frames an unseen object keeps its id before it is forgotten
    track_max_shift_px: 80.0      # the largest shift of the whole view per frame (the camera moving) that ids follow
    diagnostics_period_s: 1.0
