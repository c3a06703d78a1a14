# Scene values shared by several nodes: this file is their one source. launch passes it to every node before the
# node's own config/<node>.yaml; each node takes the names it declares (ROS 2's /** wildcard). The simulator
# (nodes/sim_bridge/pincer_sim/scene.py) and the Rust nodes (pincer_common::scene) read their defaults from it.
/**:
  ros__parameters:
    # the workspace board's colour, RGB 0..1: the simulator paints the board with it and contour's board filter
    # is centred on its hue. With objects of the board's colour, choose another (e.g. [0.15, 0.60, 0.20], green).
    board_rgb: [0.10, 0.22, 0.80]
