# The hand tool seen in one checked camera frame (published by tool_id): type, size class, grasp region.
std_msgs/Header header
# the object observation's status for this frame (ObjectObservation.STATUS_*); the rest is empty unless a tool was seen
uint8 observation_status
bool has_tool
# brush, hex_key, open_end_wrench, combination_wrench, nail, washer, screwdriver
string tool
# the MLP's output per type, in the order of tool_names
string[] tool_names
float32[] scores
# small, medium, large (from the pixel area at the known camera height)
string size
float64 area_px
# grasp point (pixels) and the rule that placed it: centre (brush), ring (washer), centroid (the others)
float64 grasp_u
float64 grasp_v
string rule
# the grasp region: a rectangle +-30 px along the tool's long axis around the grasp point, across the tool,
# as 4 corners (x = u, y = v, z = 0); angle of the long axis (rad, from +u toward +v)
geometry_msgs/Point32[] region
float64 axis_angle
