//! Malformed CDR against the message types Pincer's nodes read or serve: each sample goes through the decoder a
//! ros2-client subscription uses (RustDDS's CDRDeserializerAdapter after the 4-byte encapsulation header),
//! mutated as a broken or hostile peer would send it: truncated, bytes flipped, a length prefix made huge, a
//! wrong encapsulation header, junk appended, or random bytes. Decoding must end with a value or an error,
//! never a panic or an abort. `PROPTEST_CASES` sets the cases per message type (256 in `cargo test`; the long
//! run's counts are in docs/faults.md).
use pincer_common::msg::pincer::*;
use pincer_common::msg::*;
use proptest::prelude::*;
use ros2_client::dds::rustdds::no_key::DeserializerAdapter;
use ros2_client::dds::rustdds::{CDRDeserializerAdapter, RepresentationIdentifier};
use serde::{de::DeserializeOwned, Serialize};

/// What a subscription does with a sample's payload: the encapsulation header picks the encoding, then CDR.
fn decode<T: DeserializeOwned>(payload: &[u8]) -> Result<T, String> {
    if payload.len() < 4 {
        return Err("shorter than the encapsulation header".into());
    }
    let rep = RepresentationIdentifier::from_bytes(&payload[..2]).map_err(|e| e.to_string())?;
    if !<CDRDeserializerAdapter<T> as DeserializerAdapter<T>>::supported_encodings().contains(&rep) {
        return Err(format!("unsupported encoding {rep:?}"));
    }
    <CDRDeserializerAdapter<T> as DeserializerAdapter<T>>::from_bytes(&payload[4..], rep).map_err(|e| e.to_string())
}

fn encode<T: Serialize>(m: &T) -> Vec<u8> {
    let mut v = vec![0, 1, 0, 0];
    v.extend(cdr_encoding::to_vec::<T, byteorder::LittleEndian>(m).unwrap());
    v
}

#[derive(Debug, Clone)]
enum Mutation {
    Truncate(usize),
    Flip(Vec<(usize, u8)>),
    HugeLength(usize, u32),
    Header([u8; 4]),
    Append(Vec<u8>),
    Random(Vec<u8>),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::Truncate),
        proptest::collection::vec((any::<usize>(), 1u8..=255), 1..8).prop_map(Mutation::Flip),
        (any::<usize>(), prop_oneof![Just(u32::MAX), Just(0x7fff_ffff), Just(0x0100_0000), any::<u32>()])
            .prop_map(|(i, v)| Mutation::HugeLength(i, v)),
        any::<[u8; 4]>().prop_map(Mutation::Header),
        proptest::collection::vec(any::<u8>(), 1..64).prop_map(Mutation::Append),
        proptest::collection::vec(any::<u8>(), 0..256).prop_map(Mutation::Random),
    ]
}

fn apply(valid: &[u8], m: &Mutation) -> Vec<u8> {
    let mut b = valid.to_vec();
    match m {
        Mutation::Truncate(i) => b.truncate(i % (b.len() + 1)),
        Mutation::Flip(f) => {
            for (i, x) in f {
                let k = i % b.len();
                b[k] ^= x;
            }
        }
        Mutation::HugeLength(i, v) => {
            // CDR lengths sit on 4-byte boundaries after the header
            let slots = b.len().saturating_sub(4) / 4;
            if slots > 0 {
                let k = 4 + 4 * (i % slots);
                b[k..k + 4].copy_from_slice(&v.to_le_bytes());
            }
        }
        Mutation::Header(h) => b[..4].copy_from_slice(h),
        Mutation::Append(x) => b.extend(x),
        Mutation::Random(x) => b = x.clone(),
    }
    b
}

fn header() -> Header {
    Header { stamp: Time { sec: 12, nanosec: 5 }, frame_id: "right_hand_camera_optical".into() }
}

fn pt(x: f32) -> Point32 {
    Point32 { x, y: x + 1.0, z: 0.0 }
}

/// One property per message type: a sample with content (so that its length prefixes exist), mutated.
macro_rules! fuzz {
    ($($test:ident: $ty:ty = $sample:expr;)*) => {$(
        proptest! {
            #![proptest_config(ProptestConfig { failure_persistence: None, ..ProptestConfig::default() })]
            #[test]
            fn $test(m in mutation()) {
                let sample: $ty = $sample;
                let valid = encode(&sample);
                let back = decode::<$ty>(&valid).ok();
                prop_assert_eq!(back.as_ref(), Some(&sample));
                let bad = apply(&valid, &m);
                if let Ok(v) = decode::<$ty>(&bad) {
                    let _ = encode(&v);
                }
            }
        }
    )*};
}

fuzz! {
    clock: Clock = Clock { clock: Time { sec: 3, nanosec: 7 } };
    image: Image = Image { header: header(), height: 2, width: 3, encoding: "bgr8".into(), is_bigendian: 0, step: 9, data: Bytes(vec![7; 18]) };
    compressed_image: CompressedImage = CompressedImage { header: header(), format: "jpeg".into(), data: Bytes(vec![1, 2, 3]) };
    camera_info: CameraInfo = CameraInfo { header: header(), height: 400, width: 640, distortion_model: "plumb_bob".into(), d: vec![0.0; 5], ..Default::default() };
    joint_state: JointState = JointState { header: header(), name: vec!["s0".into(), "s1".into()], position: vec![0.1, 0.2], velocity: vec![0.0; 2], effort: vec![] };
    polygon_stamped: PolygonStamped = PolygonStamped { header: header(), polygon: Polygon { points: vec![pt(1.0), pt(2.0), pt(3.0)] } };
    pose_stamped: PoseStamped = PoseStamped { header: header(), pose: Pose::default() };
    pose_2d: Pose2D = Pose2D { x: 0.03, y: -0.01, theta: 0.5 };
    wrench_stamped: WrenchStamped = WrenchStamped { header: header(), wrench: Wrench::default() };
    tf_message: TFMessage = TFMessage { transforms: vec![TransformStamped { header: header(), child_frame_id: "right_hand".into(), transform: Transform::default() }] };
    joint_trajectory: JointTrajectory = JointTrajectory { header: header(), joint_names: vec!["s0".into()], points: vec![JointTrajectoryPoint { positions: vec![0.5], velocities: vec![0.0], ..Default::default() }] };
    diagnostic_array: DiagnosticArray = DiagnosticArray { header: header(), status: vec![DiagnosticStatus { level: 1, name: "n".into(), message: "m".into(), hardware_id: "h".into(), values: vec![KeyValue { key: "k".into(), value: "v".into() }] }] };
    object_observation: ObjectObservation = ObjectObservation { header: header(), status_text: "ok".into(), contour: vec![pt(1.0), pt(4.0)], ..Default::default() };
    object_focus: ObjectFocus = ObjectFocus { header: header(), id: 2 };
    detected_objects: DetectedObjects = DetectedObjects { header: header(), status_text: "ok".into(), objects: vec![DetectedObject { id: 3, contour: vec![pt(1.0), pt(2.0)], touching_ids: vec![1, 2], ..Default::default() }], ..Default::default() };
    grasp_candidates: GraspCandidates = GraspCandidates { header: header(), classifier: "svm".into(), candidates: vec![GraspCandidate::default(), GraspCandidate::default()], ..Default::default() };
    grasp_plan: GraspPlan = GraspPlan { header: header(), trial_id: "t".into(), grasps: vec![PlannedGrasp::default()], summary: "s".into(), ..Default::default() };
    grasp_target: GraspTarget = GraspTarget { header: header(), ..Default::default() };
    gripper_command: GripperCommand = GripperCommand { header: header(), position: 0.05, force_limit: 20.0 };
    gripper_state: GripperState = GripperState { header: header(), position: 0.01, ..Default::default() };
    marker_detections: MarkerDetections = MarkerDetections { header: header(), markers: vec![MarkerPose { header: header(), dictionary: "4x4_50".into(), ..Default::default() }] };
    tool_classification: ToolClassification = ToolClassification { header: header(), ..Default::default() };
    reset_scene_request: ResetSceneRequest = ResetSceneRequest { object_type: "stapler".into(), seed: 4, ..Default::default() };
    motion_goal: MotionGoal = MotionGoal { frame_id: "base".into(), tip: "right_gripper".into(), ..Default::default() };
    approach_goal: ApproachGoal = ApproachGoal { policy: "lspi".into(), object_height: 0.03, ..Default::default() };
    trial_goal: TrialGoal = TrialGoal { trial_id: "t1".into(), grasp_source: "grasp_point".into(), max_attempts: 2, place: true, pick_last: vec![Point { x: 0.5, y: -0.3, z: 0.0 }] };
    approach_step: ApproachStep = ApproachStep { header: header(), ..Default::default() };
}
