# Ground truth of every object in the simulated scene (sim_bridge, /sim/ground_truth/objects).
std_msgs/Header header
# object names in the order placed (a name repeats when the scene holds the same object twice)
string[] names
# world-frame pose of each object's base link
geometry_msgs/Pose[] poses
# whether each object still rests on the board: its lowest point within 5 mm of the board top, its centre over it
bool[] on_board
# whether any part of each object lies in the jaws' grasp region now: the box between the fingers' inner faces,
# as deep and as long as the fingers
bool[] in_jaws
