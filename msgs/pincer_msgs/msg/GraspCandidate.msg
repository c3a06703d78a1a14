# One scored grasp-point candidate (a 10x10 px patch of the object), in pixels: u right, v down.
# u, v: the centroid of the patch's object pixels; patch_u, patch_v: its top-left corner.
float64 u
float64 v
int32 patch_u
int32 patch_v
# larger is more likely a grasping point; above GraspCandidates.threshold the classifier says "yes"
float32 score
