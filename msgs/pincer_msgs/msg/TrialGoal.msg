# Start one grasp trial (to /pincer/trial/goal); grasp_exec answers with exactly one TrialResult.
std_msgs/Header header
string trial_id
# grasp point source: "grasp_point" (shape-context classifier), "tool_id" (the hand-tool grasp region) or
# empty for the node's default
string grasp_source
# attempts before the visual-servo fallback; 0 = the node's default (5)
uint32 max_attempts
