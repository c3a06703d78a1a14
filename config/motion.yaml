# motion: Cartesian goals to joint trajectories (nodes/motion). Units: m, rad, s.
# Every parameter but urdf and base_frame may be set while the node runs (`param set`); it applies from the next goal.
motion:
  ros__parameters:
    use_sim_time: true
    urdf: urdf/baxter_right_arm.urdf
    base_frame: base
    default_tip: right_gripper      # right_gripper | right_hand_camera_optical
    waypoint_spacing_m: 0.01        # straight lines: one IK waypoint per cm of tip travel
    max_tip_speed: 0.25             # m/s (a goal may ask for less, or up to 4x more)
    max_joint_speed: 1.5            # rad/s, every joint
    max_joint_step: 0.25            # rad between waypoints; more means the IK changed branch: refused
    min_duration_s: 0.15            # shortest move (approach's 1 cm steps take 0.15 s)
    position_tol_m: 0.0005
    orientation_tol_rad: 0.003
    arrive_tol_rad: 0.003           # reached: every joint this close to the plan's last point
    arrive_timeout_s: 3.0           # failed: not there this long after the plan's duration (sim time)
