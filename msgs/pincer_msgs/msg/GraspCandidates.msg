# Grasp-point candidates of one checked camera frame (published by grasp_point), best first.
std_msgs/Header header
# the classifier that scored them: "svm" (RBF-SVM) or "lr" (logistic regression)
string classifier
# the score above which the classifier says "grasping point"
float32 threshold
# the object observation's status for this frame (ObjectObservation.STATUS_*); no candidates unless an object was seen
uint8 observation_status
# side of the square patches, pixels
uint32 patch_px
# patches scored this frame, and the time features + classifier took, milliseconds
uint32 patches
float32 scoring_ms
# the grasp pixel: the mean of the best consensus_k candidates' pixels, or the best one's own pixel when that
# mean falls off the object; meaningful only when there are candidates
float64 grasp_u
float64 grasp_v
uint32 consensus_k
# the best candidates, best first (at most the node's top_k)
GraspCandidate[] candidates
