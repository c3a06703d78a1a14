# The end of a grasp trial (published by grasp_exec on /pincer/trial/result, exactly once per TrialGoal;
# also written to result_dir/<trial_id>.json).
string REASON_GRASPED=grasped
string REASON_NO_OBJECT=no_object
# the object is seen, but no parallel-jaw grasp from above fits it (the grasp planner's summary in message)
string REASON_NO_GRASP=no_grasp
string REASON_OUT_OF_REACH=out_of_reach
string REASON_ATTEMPTS_EXHAUSTED=attempts_exhausted
string REASON_TIMEOUT=timeout
string REASON_ERROR=error
std_msgs/Header header
string trial_id
bool success
# grasped, no_object, out_of_reach, attempts_exhausted (and the fallback failed), timeout, error
string reason
string message
# attempts made (the visual-servo fallback counts as one)
uint32 attempts
bool used_fallback
TrialAttempt[] attempt_log
# stage names and their durations in sim seconds, in the order they ran
string[] stage_names
float64[] stage_seconds
float64 sim_seconds
# what grasped: grasp_point's classifier or tool_id's tool and rule
string grasp_source
string tool
# the object's height above the board from motion parallax at check_reach, and its one-sigma uncertainty, m
# (NaN: not measured)
float64 object_height
float64 object_height_sigma
