# State of the electric parallel gripper (Baxter SDK style), published by sim_bridge.
std_msgs/Header header
# Opening between the fingertips, metres (0 = fully closed, max_position = fully open).
float64 position
float64 max_position
# Grip force: what the fingers' drive feels, newtons: per finger, the net of its contacts' normal forces
# along its opening axis (not below zero), summed over both fingers. Pressing down on something is no grip.
float64 force
# The most force the gripper can apply, newtons.
float64 max_force
# Force limit currently commanded, newtons.
float64 force_limit
# True while the fingers are still travelling towards the commanded position.
bool moving
# True when force > 10% of max_force with the fingers not fully closed.
bool gripping
