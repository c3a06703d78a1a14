# Where and how to grasp the object (published by projection), in header.frame_id (base).
# The pose is the right_gripper frame at the grasp: z pointing down into the object, x along the
# object's long side, y across it (the fingers close along y, across the narrow side).
std_msgs/Header header
geometry_msgs/Pose pose
# the pixel that was back-projected and the depth Z along the optical axis used (x/X = f/Z)
float64 pixel_u
float64 pixel_v
float64 depth
# where Z came from: the plane of the detected marker, the plane of the object's top at its height from
# motion parallax (grasp_exec's GraspPlan.object_height), or the board plane + grasp_height
string DEPTH_SOURCE_MARKER=marker
string DEPTH_SOURCE_PARALLAX=parallax
string DEPTH_SOURCE_BOARD=board
string depth_source
# height in base of the horizontal plane the pixel was projected onto, metres
float64 plane_z
# long-side direction in base (rad, mod pi) and the object's size across the jaws, metres
float64 yaw
float64 width
# the object observation's status (ObjectObservation.STATUS_*)
uint8 observation_status
# source of the pixel: "centroid" or a grasp-point classifier's name
string pixel_source
