# A Cartesian move for the motion node (to /pincer/motion/goal): a pose of `tip` in header.frame_id (base).
std_msgs/Header header
# caller's id, echoed in the MotionResult (results go to every subscriber: keep ids apart from other clients')
uint32 id
# link to place at the pose: right_gripper (default when empty) or right_hand_camera_optical
string tip
geometry_msgs/Pose pose
# true: a straight line of the tip in Cartesian space (position linear, orientation slerp); false: one
# joint-space move to the IK solution
bool straight_line
# tip speed limit, m/s (0 = the node's default); the move takes the longer of this and the joint speed limits
float64 max_speed
# check_only: solve and report reachable / unreachable without moving
bool check_only
