# How an approach ended (published by approach, once per goal).
string OUTCOME_ALIGNED=aligned
string OUTCOME_HOVER=hover
string OUTCOME_LOST=lost
string OUTCOME_LEFT_VIEW=left_view
string OUTCOME_BUDGET=budget
string OUTCOME_UNREACHABLE=unreachable
string OUTCOME_TIMEOUT=timeout
std_msgs/Header header
# aligned: centroid within the goal tolerance of the image centre; hover: moved to hover_height above a marker;
# lost: no object for several frames; left_view: the object left the image; budget: max_steps used;
# unreachable: the IK refused a step; timeout: the arm or the camera stopped answering
string outcome
string policy
uint32 steps
# |state| in pixels at the end (aligned and budget), and the camera pose at the end (base frame)
float64 final_error_px
geometry_msgs/Pose camera_pose
# marker id used for the hover, -1 if none
int32 marker_id
string message
