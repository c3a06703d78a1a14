//! rosbag2's `metadata.yaml`, version 9 (Jazzy and later), and the offered-QoS profile records.
use serde::{Deserialize, Serialize};

pub const VERSION: u32 = 9;

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Nanos {
    pub nanoseconds: i64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Epoch {
    pub nanoseconds_since_epoch: i64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SecNsec {
    pub sec: i64,
    pub nsec: i64,
}

impl SecNsec {
    /// rosbag2's "infinite" duration
    pub fn infinite() -> Self {
        SecNsec { sec: 9223372036, nsec: 854775807 }
    }
}

/// One offered QoS profile as rosbag2 writes it (history and depth are not discovered over DDS: rosbag2
/// writes `unknown` and 0 for them too).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Qos {
    pub history: String,
    pub depth: u32,
    pub reliability: String,
    pub durability: String,
    pub deadline: SecNsec,
    pub lifespan: SecNsec,
    pub liveliness: String,
    pub liveliness_lease_duration: SecNsec,
    pub avoid_ros_namespace_conventions: bool,
}

impl Qos {
    pub fn offered(reliable: bool, transient_local: bool) -> Qos {
        Qos {
            history: "unknown".into(),
            depth: 0,
            reliability: if reliable { "reliable" } else { "best_effort" }.into(),
            durability: if transient_local { "transient_local" } else { "volatile" }.into(),
            deadline: SecNsec::infinite(),
            lifespan: SecNsec::infinite(),
            liveliness: "automatic".into(),
            liveliness_lease_duration: SecNsec::infinite(),
            avoid_ros_namespace_conventions: false,
        }
    }
    pub fn reliable(&self) -> bool {
        self.reliability == "reliable"
    }
    pub fn transient_local(&self) -> bool {
        self.durability == "transient_local"
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: String,
    pub offered_qos_profiles: Vec<Qos>,
    #[serde(default)]
    pub type_description_hash: String,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TopicCount {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FileInfo {
    pub path: String,
    pub starting_time: Epoch,
    pub duration: Nanos,
    pub message_count: u64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct BagInfo {
    pub version: u32,
    pub storage_identifier: String,
    pub duration: Nanos,
    pub starting_time: Epoch,
    pub message_count: u64,
    pub topics_with_message_count: Vec<TopicCount>,
    pub compression_format: String,
    pub compression_mode: String,
    pub relative_file_paths: Vec<String>,
    pub files: Vec<FileInfo>,
    #[serde(default)]
    pub custom_data: Option<std::collections::BTreeMap<String, String>>,
    #[serde(default)]
    pub ros_distro: String,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct MetadataFile {
    pub rosbag2_bagfile_information: BagInfo,
}

impl MetadataFile {
    pub fn to_yaml(&self) -> String {
        serde_yaml::to_string(self).unwrap_or_default()
    }
    pub fn from_yaml(text: &str) -> Result<MetadataFile, serde_yaml::Error> {
        serde_yaml::from_str(text)
    }

    /// Writes `metadata.yaml` into `dir` atomically (a temporary file renamed over it), so a reader or a
    /// kill never sees half a file.
    pub fn write(&self, dir: &std::path::Path) -> std::io::Result<()> {
        let tmp = dir.join(".metadata.yaml.tmp");
        std::fs::write(&tmp, self.to_yaml())?;
        std::fs::rename(tmp, dir.join("metadata.yaml"))
    }
}

/// The `offered_qos_profiles` value of an MCAP channel's metadata: the same records as YAML text.
pub fn qos_yaml(q: &[Qos]) -> String {
    serde_yaml::to_string(q).unwrap_or_default()
}

pub fn parse_qos_yaml(s: &str) -> Vec<Qos> {
    serde_yaml::from_str(s).unwrap_or_default()
}
