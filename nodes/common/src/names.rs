//! The graph's topic and action names: the one place each is defined, used by every node that publishes,
//! subscribes, serves or calls it. A node's names change at start-up by remapping (`-r from:=to`), as in
//! ROS 2, not by parameters.

/// simulator's raw hand-camera stream and its camera_info (sim_bridge)
pub const CAMERA_RAW: &str = "/cameras/right_hand_camera/image_raw";
pub const CAMERA_RAW_INFO: &str = "/cameras/right_hand_camera/camera_info";
/// camera_ingest's checked copy of each frame and its camera_info
pub const IMAGE: &str = "/pincer/camera/image";
pub const CAMERA_INFO: &str = "/pincer/camera/camera_info";
/// contour
pub const OBSERVATION: &str = "/pincer/object/observation";
/// every object on the board (pincer_msgs/DetectedObjects, contour)
pub const OBJECTS: &str = "/pincer/objects";
/// which object contour reports on OBSERVATION (pincer_msgs/ObjectFocus, grasp_exec)
pub const FOCUS: &str = "/pincer/focus";
pub const WORKSPACE: &str = "/pincer/workspace/polygon";
/// aruco_pose
pub const MARKER_DETECTIONS: &str = "/pincer/marker/detections";
pub const MARKER_POSE: &str = "/pincer/marker/pose";
/// grasp_point, tool_id
pub const GRASP_CANDIDATES: &str = "/pincer/grasp/candidates";
pub const TOOL_CLASSIFICATION: &str = "/pincer/tool/classification";
/// grasp_exec's grasp plan; projection's target, pose and debug image
pub const GRASP_PLAN: &str = "/pincer/grasp/plan";
pub const GRASP_TARGET: &str = "/pincer/grasp/target";
pub const GRASP_POSE: &str = "/pincer/grasp/pose";
pub const DEBUG_IMAGE: &str = "/pincer/debug/image/compressed";
/// the robot (sim_bridge)
pub const JOINT_STATES: &str = "/robot/joint_states";
pub const JOINT_COMMAND: &str = "/robot/limb/right/joint_command";
pub const GRIPPER_STATE: &str = "/robot/end_effector/right_gripper/state";
pub const GRIPPER_COMMAND: &str = "/robot/end_effector/right_gripper/command";
/// the force and torque the wrist carries (the right_hand joint, in its frame)
pub const WRIST_WRENCH: &str = "/robot/limb/right/wrench";
/// approach's steps
pub const APPROACH_STEP: &str = "/pincer/approach/step";
/// actions
pub const MOTION_ACTION: &str = "/pincer/motion";
pub const APPROACH_ACTION: &str = "/pincer/approach";
pub const TRIAL_ACTION: &str = "/pincer/trial";
