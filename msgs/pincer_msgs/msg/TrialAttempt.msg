# One grasp attempt of a trial.
uint32 attempt
# grasp_point, tool_id, sift (re-tracked patch) or servo (visual-servo fallback)
string pixel_source
# ok, no_force (gripper closed on nothing), dropped (force gone after the lift), not_lifted (the jaws hold, the wrist carries no more weight), lift_blocked, unreachable, no_target, timeout
string outcome
string message
# grasp position in base and yaw (rad)
geometry_msgs/Point position
float64 yaw
# gripper force after closing and after the lift, N
float64 force_closed
float64 force_lifted
