# grasp_exec: the grasp trial state machine (nodes/grasp_exec). Units: m, rad, s (sim time), N.
# All but urdf, result_dir, board_plane_z and open_gap_m may be set while the node runs (from the next trial).
grasp_exec:
  ros__parameters:
    use_sim_time: true
    urdf: urdf/baxter_right_arm.urdf
    grasp_height: 0.015             # the grasp pixel is back-projected onto the board plane raised by this
    tcp_grasp_height: 0.011         # right_gripper above the board at the grasp: fingertips 1 mm above it
    pregrasp_height: 0.10           # TCP above the board before the straight descent, for a flat object
    lift_height: 0.10               # TCP above the board after the lift, for a flat object (a tall one: as far above its grasp)
    finger_above_tcp_m: 0.08        # finger length above the TCP, to the palm (urdf/generate_baxter.py: 90 mm fingers,
    fingertip_below_tcp_m: 0.01     #   TCP 10 mm above their tips): a tall object is gripped as low as the palm allows
    top_clearance_m: 0.015          # palm and fingertips keep this from the object's top (its parallax height)
    approach_height: 0.35           # camera height of the approach (reach check)
    descend_speed: 0.12             # m/s for the descent and the lift
    force_fraction: 0.1             # the grip holds when force > this x the gripper's max force
    grip_force_n: 20.0              # the jaws close with this force limit: at 40 N (the maximum) the simulator squeezes
                                    # the 2 mm strip out of the jaws in the lift (tests/test_sim.py), at 20 N it holds
    regrip_force_step: 1.5          # a grip that held at the close and dropped the object in the lift: the next closes with
                                    #   this many times the force, up to the gripper's maximum (1 = off)
    closed_gap_m: 0.0011            # ... and the fingers are not closed on nothing
    min_load_n: 0.02                # ... and the wrist carries at least this much more after the lift than at the
                                    #   pre-grasp (the held object's weight; the simulator's static residual is < 1 mN)
    lift_unmoved_iou: 0.8           # ... and the object's outline after the lift overlaps its outline from the pre-grasp
                                    #   (the same camera pose) by less than this IoU: seen as before, it stayed on the
                                    #   board (fingers dragging up its side can load the wrist); 0: not checked
    settle_s: 0.25                  # frames and forces are read this long after the arm stopped; frames in a row this far apart
    observe_frames: 3               # grasp pixel: median over this many frames
    frame_timeout_s: 3.0
    no_object_frames: 3             # an empty board for this many frames ends the trial: no_object
    approach_timeout_s: 60.0
    approach_silence_s: 25.0        # no approach step (feedback) for this long: the approach node is lost
    source_silence_s: 10.0          # the grasp source (grasp_point, tool_id) answered no frame for this long: it is lost
    motion_timeout_s: 15.0
    close_timeout_s: 3.0
    trial_timeout_s: 240.0
    max_attempts: 5                 # then one visual-servo attempt
    default_grasp_source: grasp_point   # grasp_point | tool_id (a TrialGoal may choose)
    approach_policy: lspi
    result_dir: out/trial/results   # <trial_id>.json per trial
    track_half_window_px: 160       # SIFT grasp patch: window half side around the grasp pixel (inside the object outline + 15 px)
    track_min_inliers: 4
    track_contrast: 0.005           # SIFT contrast threshold. 25 renders of the plain stapler knocked aside: at 0.005
                                    # 45-92 keypoints, found within 8 px in 23; at 0.02 9-26 keypoints, 20 (one not found)
                                    # (bench/track_knocked.py)
    # grasp planner (nodes/grasp_planner; docs/grasp_planner.md). The gripper: open_gap_m above and
    grasp_margin_m: 0.005           # clearance the object and its neighbours must leave around each open finger (the grasp's position error)
    finger_width_m: 0.022           # finger extent across the jaw line (urdf/generate_baxter.py FINGER_SIZE x)
    finger_thickness_m: 0.010       # finger extent along the jaw line (FINGER_SIZE y)
    friction_cone_deg: 25.0         # contact normals within this of the jaw line
    parallax_shift_m: 0.06          # sideways camera move at check_reach that measures the object's height (0 = off):
                                    # about 74 px of shift at the board from 0.35 m
    max_object_height: 0.20         # a parallax height above this (or below -1 cm) is not trusted
    # place (a Trial goal with place; drop_zone_xy, the row's centre, comes from config/scene.yaml)
    drop_slots: 5                   # spots along x in the drop zone, used in turn (centre, +1, -1, +2, -2)
    drop_spacing_m: 0.07
    place_clearance_m: 0.03         # the jaws open this far above the height the object was gripped at
    place_rise_m: 0.30              # then the hand rises straight this far above the board before it turns back to the board
