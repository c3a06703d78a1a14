# Scene values shared by several nodes: this file is their one source. launch passes it to every node before the
# node's own config/<node>.yaml; each node takes the names it declares (ROS 2's /** wildcard). The simulator
# (nodes/sim_bridge/pincer_sim/scene.py) and the Rust nodes (pincer_common::scene) read their defaults from it.
/**:
  ros__parameters:
    # the workspace board's colour, RGB 0..1: the simulator paints the board with it and contour's board filter
    # is centred on its hue. With objects of the board's colour, choose another (e.g. [0.15, 0.60, 0.20], green).
    board_rgb: [0.10, 0.22, 0.80]
    # the board's top surface in the robot's base frame, m: the simulator puts its table there (board 4 mm thick),
    # projection, approach and grasp_exec intersect rays with it
    board_plane_z: -0.196
    # the board's centre (x, y) and size in the base frame, m (the simulator's board; every placement reachable)
    board_center_xy: [0.58, -0.30]
    board_size_xy: [0.50, 0.40]
    # where a pick puts the object down (x, y in the base frame, m): on the table beside the board's far edge
    # (y -0.5), outside contour's board hull
    drop_zone_xy: [0.58, -0.65]
    # the parallel gripper's opening when fully open, m (two fingers of 27.5 mm stroke: urdf/generate_baxter.py)
    open_gap_m: 0.056
    # the hand camera's frame rate in sim time, Hz: the simulator renders at it, the perception nodes count the
    # frames they missed against it (frames_missed on /diagnostics)
    camera_hz: 10.0
