# sim_bridge: the pybullet world standing in for Baxter. Units: m, rad, s, Hz, N.
sim_bridge:
  ros__parameters:
    seed: 1
    object: box                 # box | cylinder | screwdriver | stapler | path/to/object.urdf
    with_marker: false
    marker_id: 0
    physics_hz: 240.0
    solver_iterations: 150      # pybullet contact solver iterations per step: at 80 a 20 N squeeze lost thin light parts
    real_time_factor: 1.0       # pacing target: sim seconds per wall second, or max (or 0: as fast as the graph keeps up); settable at run time
    keep_up_topics: [/pincer/object/observation, /pincer/grasp/candidates, /pincer/marker/detections]   # each answers every frame
    keep_up_lag_frames: 1       # the next frame waits until each of keep_up_topics has answered the frame this many before the last
    keep_up_timeout_s: 1.0      # wall seconds the simulator waits for a slow topic before it goes on (a stall, on /diagnostics)
    renderer: egl               # egl (Mesa llvmpipe, ~3x faster) | tiny (pybullet's CPU renderer)
    camera_width: 640
    camera_height: 400
    camera_fovy_deg: 50.0
    # each stream goes out every n-th physics step, n = round(physics_hz / rate): a rate that does not divide
    # physics_hz runs at physics_hz / n (logged as a warning; camera_hz must divide it)
    joint_state_hz: 120.0
    clock_hz: 120.0
    command_hz: 48.0            # joint and gripper commands, /sim/reset and parameter sets are read at this rate of sim time
    gripper_state_hz: 48.0
    wrench_hz: 48.0
    ground_truth_hz: 10.0
    diagnostics_period_s: 2.0
    gripper_max_force: 40.0
    base_xyz: [0.0, 0.0, 0.93]  # robot base in the world frame
    start_joints: [0.5404, -1.2782, 0.2351, 1.6175, -0.0711, 1.2397, 0.0035]
    render_reuse_tolerance: 1.0e-5   # m, rad: a frame where no body and no joint moved more than this since the last render reuses it (fresh noise); < 0 renders every frame; settable at run time
    exposure: 1.0               # camera gain on the render (the light level); settable at run time
    slip_closes: 0              # tests: the next N closes of the jaws slip (a grasp that fails in place); settable at run time
    start_time_s: 0.0           # sim time of the first step; launch sets it when it restarts the simulator under a running graph
    gui: false                  # pybullet's GUI window (needs a display); the trial's --gui sets it
