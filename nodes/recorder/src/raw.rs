//! Untyped DDS readers and writers: messages are kept as their serialized CDR bytes (with the 4-byte
//! encapsulation header, as rosbag2 stores them), so any ROS 2 type can be recorded and replayed without
//! knowing its layout. Also the ROS <-> DDS name mangling (`rt/` topics, `pkg::msg::dds_::Type_` types).
use ros2_client::dds::rustdds::{
    self,
    no_key::{Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter},
    RepresentationIdentifier,
};

/// One serialized message: the encapsulation header (representation identifier + options) and the body.
#[derive(Debug, Clone)]
pub struct RawMsg(pub Vec<u8>);

#[derive(Debug, thiserror::Error)]
#[error("raw payload: {0}")]
pub struct RawError(String);

pub struct RawAdapter;

#[derive(Clone, Copy)]
pub struct RawDecoder;

const ENCODINGS: &[RepresentationIdentifier] = &[RepresentationIdentifier::CDR_LE, RepresentationIdentifier::CDR_BE];

impl DeserializerAdapter<RawMsg> for RawAdapter {
    type Error = RawError;
    type Decoded = RawMsg;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        ENCODINGS
    }
    fn transform_decoded(d: RawMsg) -> RawMsg {
        d
    }
}

impl DefaultDecoder<RawMsg> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl<'de> Decode<'de, RawMsg> for RawDecoder {
    type Error = RawError;
    fn decode_bytes(self, input: &'de [u8], encoding: RepresentationIdentifier) -> Result<RawMsg, RawError> {
        let mut v = Vec::with_capacity(input.len() + 4);
        v.extend_from_slice(&encoding.to_bytes());
        v.extend_from_slice(&[0, 0]);
        v.extend_from_slice(input);
        Ok(RawMsg(v))
    }
}

impl SerializerAdapter<RawMsg> for RawAdapter {
    type Error = RawError;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(value: &RawMsg) -> Result<bytes::Bytes, RawError> {
        match value.0.get(..2) {
            Some([0, 1]) => Ok(bytes::Bytes::copy_from_slice(&value.0[4..])),
            Some(h) => Err(RawError(format!("only little-endian CDR is replayed, this message's encapsulation is {h:02x?}"))),
            None => Err(RawError("message shorter than its CDR header".into())),
        }
    }
}

/// `/a/b` -> `rt/a/b` (ROS topics on DDS).
pub fn dds_topic(ros: &str) -> String {
    format!("rt{}", if ros.starts_with('/') { ros.to_string() } else { format!("/{ros}") })
}

/// `rt/a/b` -> `/a/b`; None for services, actions' internals are topics too (`rt/x/_action/...`).
pub fn ros_topic(dds: &str) -> Option<String> {
    dds.strip_prefix("rt/").map(|s| format!("/{s}"))
}

/// `pkg/msg/Type` -> `pkg::msg::dds_::Type_`.
pub fn dds_type(ros: &str) -> Option<String> {
    let (p, t) = crate::schema::split_type(ros).ok()?;
    Some(format!("{p}::msg::dds_::{t}_"))
}

/// `pkg::msg::dds_::Type_` -> `pkg/msg/Type`.
pub fn ros_type(dds: &str) -> Option<String> {
    let parts: Vec<&str> = dds.split("::").collect();
    match parts.as_slice() {
        [p, kind, "dds_", t] if t.ends_with('_') => Some(format!("{p}/{kind}/{}", &t[..t.len() - 1])),
        _ => None,
    }
}

/// The writers discovered on one ROS topic: (reliable, transient local) of each.
pub fn offered(dp: &rustdds::DomainParticipant, ros: &str) -> Vec<(bool, bool)> {
    let name = dds_topic(ros);
    dp.discovered_writers()
        .iter()
        .filter(|w| w.publication_topic_data.topic_name == name)
        .map(|w| {
            let d = &w.publication_topic_data;
            let reliable = matches!(d.reliability, Some(rustdds::policy::Reliability::Reliable { .. }));
            let tl = matches!(
                d.durability,
                Some(rustdds::policy::Durability::TransientLocal)
                    | Some(rustdds::policy::Durability::Transient)
                    | Some(rustdds::policy::Durability::Persistent)
            );
            (reliable, tl)
        })
        .collect()
}

/// Every ROS topic with a discovered writer (name, ROS type), own writers included.
pub fn published_topics(dp: &rustdds::DomainParticipant) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = dp
        .discovered_writers()
        .iter()
        .filter_map(|w| {
            let d = &w.publication_topic_data;
            Some((ros_topic(&d.topic_name)?, ros_type(&d.type_name)?))
        })
        .collect();
    v.sort();
    v.dedup();
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        assert_eq!(dds_topic("/cameras/x/image_raw"), "rt/cameras/x/image_raw");
        assert_eq!(ros_topic("rt/cameras/x/image_raw").as_deref(), Some("/cameras/x/image_raw"));
        assert_eq!(ros_topic("rq/sim/resetRequest"), None);
        assert_eq!(dds_type("sensor_msgs/msg/Image").as_deref(), Some("sensor_msgs::msg::dds_::Image_"));
        assert_eq!(ros_type("sensor_msgs::msg::dds_::Image_").as_deref(), Some("sensor_msgs/msg/Image"));
        assert_eq!(ros_type("DCPSParticipant"), None);
    }

    #[test]
    fn raw_bytes_survive_decode_and_encode() {
        let body = [1u8, 2, 3, 4, 5];
        let m = RawDecoder.decode_bytes(&body, RepresentationIdentifier::CDR_LE).unwrap();
        assert_eq!(m.0, vec![0, 1, 0, 0, 1, 2, 3, 4, 5]);
        assert_eq!(&RawAdapter::to_bytes(&m).unwrap()[..], &body);
        let be = RawDecoder.decode_bytes(&body, RepresentationIdentifier::CDR_BE).unwrap();
        assert!(RawAdapter::to_bytes(&be).is_err());
    }
}
