# Command for the electric parallel gripper, sent by grasp_exec (or a user).
std_msgs/Header header
# Target opening between the fingertips, metres; clamped to [0, max_position].
float64 position
# Force limit, newtons; 0 means the gripper's maximum.
float64 force_limit
