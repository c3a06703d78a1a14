# One object on the workspace board in one camera frame: an entry of pincer_msgs/DetectedObjects (contour).
# Pixel coordinates: u right, v down, origin at the top-left pixel's centre.
uint8 STATUS_OK=0
# the object crosses the board's edge or the image border: the visible part is reported
uint8 STATUS_TOUCHES_EDGE=4
# the blob holds two or more objects that were seen apart and now touch: touching_ids names them all
uint8 STATUS_TOUCHING=6
# stays the same across frames while the object does not move more than contour's track_gate_px per frame;
# never reused for another object
uint32 id
uint8 status
string status_text
float64 area_px
float64 centroid_u
float64 centroid_v
# minimum-area rectangle: centre, long side, short side, direction of the long side (rad, from +u toward +v, in (-pi/2, pi/2])
float64 rect_center_u
float64 rect_center_v
float64 rect_long
float64 rect_short
float64 rect_angle
# outer contour (x = u, y = v, z = 0)
geometry_msgs/Point32[] contour
# ids of every object inside this blob when it holds more than one (status TOUCHING), else empty
uint32[] touching_ids
