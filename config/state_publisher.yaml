state_publisher:
  ros__parameters:
    use_sim_time: true
    urdf_path: urdf/baxter_right_arm.urdf
    base_xyz: [0.0, 0.0, 0.93]      # must match sim_bridge's base_xyz
