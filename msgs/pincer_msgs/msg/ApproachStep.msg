# One approach step (published by approach).
std_msgs/Header header
uint32 step
# state: image centre minus the object's centroid, pixels, and scaled to the policy's training depth
float64 state_u
float64 state_v
float64 scaled_u
float64 scaled_v
# forward | back | left | right (1 step of the hand in base: +x, -x, +y, -y)
string action
# camera height above the board when the frame was taken, metres
float64 camera_height
# pixels one step moves the centroid: from the board's depth at first, then measured after each step
float64 px_per_step
