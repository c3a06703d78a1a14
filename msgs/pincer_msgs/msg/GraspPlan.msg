# The grasp planner's ranked, distinct grasps for one attempt of a trial (published by grasp_exec on
# /pincer/grasp/plan), best first. header.stamp: the camera frame the plan was made from; frame base.
std_msgs/Header header
string trial_id
uint32 attempt
# index into grasps of the one the attempt takes; -1 when it takes none
int32 chosen
# the object's height above the board from motion parallax and its one-sigma uncertainty, metres (NaN: not
# measured); the grasps lie on the plane of the object's top
float64 object_height
float64 object_height_sigma
# the gripper planned for: fingertip gap when open, each finger's extent across and along the jaw line, metres
float64 jaw_opening
float64 finger_width
float64 finger_thickness
# what the planner looked at and turned down (Plan::summary)
string summary
PlannedGrasp[] grasps
