# Start an approach (to /pincer/approach/goal): step the hand over the object with a learned policy,
# handing off to the marker when one is seen (use_marker), until aligned, lost, or out of steps.
std_msgs/Header header
# "lspi" or "q" (a policy file config/policies/<policy>.json); empty = the node's default
string policy
# step budget; 0 = the node's default
uint32 max_steps
bool use_marker
# the object's height above the board when known (grasp_exec's parallax estimate), metres; 0 or NaN: unknown.
# The step's image scale starts from the depth of the object's top instead of the board's.
float64 object_height
