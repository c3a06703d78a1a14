# approach: learned stepping over the object, marker hand-off, hover (nodes/approach).
# Every parameter but urdf, policy_dir and board_plane_z may be set while the node runs (`param set`); it applies from the next approach.
approach:
  ros__parameters:
    use_sim_time: true
    urdf: urdf/baxter_right_arm.urdf
    policy_dir: config/policies   # lspi.json, q.json (pincer_approach_train writes them)
    default_policy: lspi          # the policy a goal with an empty name uses
    max_steps: 60
    step_m: 0.01                  # one hand step, metres
    approach_height: 0.35         # the camera first goes this high above the board (the policies' training depth)
    hover_height: 0.20            # camera above the marker after the hand-off
    marker_min_side_px: 30.0      # smaller markers are not used for the hand-off
    hover_corrections: 2          # the marker measured again from the hover view, the residual moved: at most this often
    hover_tolerance_m: 0.001      # no correction when the hover view is within this of the new target
    lost_frames: 3                # frames without an object before "lost"
    move_time_s: 0.15             # each step's duration asked of motion (sim time): 1 cm in 0.15 s
    settle_s: 0.1                 # wait after arriving before the frame that decides the next step
    wait_timeout_s: 10.0          # longest wait for motion's answer or a fresh frame (sim time)
