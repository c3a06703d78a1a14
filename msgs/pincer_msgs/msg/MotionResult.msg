# How a MotionGoal ended (published by motion, once per goal, same id).
string OUTCOME_REACHED=reached
string OUTCOME_REACHABLE=reachable
string OUTCOME_UNREACHABLE=unreachable
string OUTCOME_FAILED=failed
std_msgs/Header header
uint32 id
# reached: the joints arrived; reachable: a check_only goal can be reached; unreachable: refused, nothing was
# sent (IK or joint limits, see message); failed: the trajectory was sent but the arm did not arrive in time
string outcome
string message
# waypoints in the sent trajectory and its duration (sim s)
uint32 waypoints
float64 duration
# tip position error at the end (reached), metres
float64 position_error
