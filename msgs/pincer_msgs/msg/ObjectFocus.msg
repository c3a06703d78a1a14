# Which object contour reports on /pincer/observation, the one the approach, grasp_point, tool_id and
# projection work on (published by grasp_exec on /pincer/focus): a track id of /pincer/objects, or ID_NONE
# for the largest blob. The focus ends when its track does (the object gone from view for longer than
# contour's track_max_missed frames); while the focused object is not in a frame, the observation says
# STATUS_NO_OBJECT.
uint32 ID_NONE=0
std_msgs/Header header
uint32 id
