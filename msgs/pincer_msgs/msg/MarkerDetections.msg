# Every ArUco marker found in one camera image (published by aruco_pose for every frame, empty when
# none is seen, so consumers can pair it with other per-frame outputs by header.stamp).
std_msgs/Header header
MarkerPose[] markers
