# One grasp of the grasp planner (nodes/grasp_planner), in the GraspPlan's frame (base), on the horizontal plane z.
float64 x
float64 y
float64 z
# the direction the fingers close along (rad, mod pi), and the gripper x axis's yaw (closing + pi/2)
float64 closing_angle
float64 gripper_yaw
# the object's extent between the jaws, metres
float64 width
float64 score
# the score's terms in words
string reason
