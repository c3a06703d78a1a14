# The object on the blue workspace board, seen in one checked camera image (published by contour).
# Pixel coordinates: u right, v down, origin at the top-left pixel's centre.
uint8 STATUS_OK=0
# no blue board in view: every other field is zero
uint8 STATUS_NO_BOARD=1
# the board is seen but nothing on it
uint8 STATUS_NO_OBJECT=2
# more than one blob on the board: the largest is reported, blob_count says how many
uint8 STATUS_SEVERAL_BLOBS=3
# the object crosses the board's edge or the image border: the visible part is reported
uint8 STATUS_TOUCHES_EDGE=4
# no object, but something on the board differs from it too little to be segmented (an object of nearly the
# board's colour): choose another board colour (config/scene.yaml board_rgb)
uint8 STATUS_LOW_CONTRAST=5
std_msgs/Header header
uint8 status
string status_text
# blobs on the board at least min_blob_area_px large
uint32 blob_count
float64 area_px
float64 centroid_u
float64 centroid_v
# minimum-area rectangle: centre, long side, short side, direction of the long side (rad, from +u toward +v, in (-pi/2, pi/2])
float64 rect_center_u
float64 rect_center_v
float64 rect_long
float64 rect_short
float64 rect_angle
# outer contour of the object (x = u, y = v, z = 0)
geometry_msgs/Point32[] contour
# board colour model in use (median B, G, R of the board) and the board's share of the image
float32[3] board_bgr
float32 board_fraction
