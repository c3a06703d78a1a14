# One ArUco marker seen in a camera image (published by aruco_pose). The pose is the marker centre in
# header.frame_id (the camera optical frame), x/y in the marker plane, z out of the marker face.
std_msgs/Header header
int32 id
string dictionary
# side of the black square, metres (the parameter used for solvePnP)
float64 side
geometry_msgs/Pose pose
# corners in pixels, OpenCV order (top-left, top-right, bottom-right, bottom-left as drawn): u0 v0 u1 v1 ...
float32[8] corners
# RMS reprojection error of the corners, pixels
float64 reprojection_error
