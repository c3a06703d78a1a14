//! A rosbag2 directory with MCAP storage: writing (chunked, compressed, metadata.yaml kept current while
//! recording), reading (linear, so a bag whose recorder was killed reads up to its last complete chunk),
//! and reindexing (a killed bag's MCAP rewritten with its summary and footer, metadata.yaml rebuilt).
use crate::metadata::{self, BagInfo, Epoch, FileInfo, MetadataFile, Nanos, Qos, TopicCount, TopicMetadata};
use anyhow::{anyhow, bail, Context, Result};
use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How the writer lays the MCAP out.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// "zstd", "lz4" or "none"
    pub compression: String,
    /// target uncompressed chunk size, bytes
    pub chunk_size: u64,
    /// a chunk is closed (and so safe on disk) at least this often, even when not full
    pub chunk_max_age: Duration,
    /// metadata.yaml is rewritten this often while recording
    pub metadata_every: Duration,
    pub ros_distro: String,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            compression: "zstd".into(),
            chunk_size: 4 << 20,
            chunk_max_age: Duration::from_secs(1),
            metadata_every: Duration::from_secs(2),
            ros_distro: "kilted".into(),
        }
    }
}

fn compression(name: &str) -> Result<Option<mcap::Compression>> {
    match name {
        "zstd" => Ok(Some(mcap::Compression::Zstd)),
        "lz4" => Ok(Some(mcap::Compression::Lz4)),
        "none" | "" => Ok(None),
        o => bail!("compression must be zstd, lz4 or none, got '{o}'"),
    }
}

/// The MCAP channel metadata rosbag2 writes: the offered QoS profiles (YAML) and the type hash.
fn channel_metadata(qos: &[Qos], type_hash: &str) -> BTreeMap<String, String> {
    let mut md = BTreeMap::new();
    md.insert("offered_qos_profiles".to_string(), metadata::qos_yaml(qos));
    if !type_hash.is_empty() {
        md.insert("topic_type_hash".to_string(), type_hash.to_string());
    }
    md
}

fn mcap_options(o: &WriterOptions) -> Result<mcap::WriteOptions> {
    Ok(mcap::WriteOptions::new()
        .profile("ros2")
        .library(concat!("pincer_bag ", env!("CARGO_PKG_VERSION")))
        .compression(compression(&o.compression)?)
        .chunk_size(Some(o.chunk_size))
        .compression_level(1)
        .compression_threads(0))
}

/// A topic as the bag knows it.
#[derive(Debug, Clone)]
pub struct TopicInfo {
    pub name: String,
    pub type_name: String,
    pub qos: Vec<Qos>,
    pub type_hash: String,
    pub count: u64,
}

/// Per-topic counts and the time span: what metadata.yaml is made of.
#[derive(Debug, Default, Clone)]
struct Tally {
    topics: Vec<TopicInfo>,
    first: Option<u64>,
    last: u64,
    count: u64,
}

impl Tally {
    fn add(&mut self, topic: usize, log_time: u64) {
        self.topics[topic].count += 1;
        self.count += 1;
        self.first = Some(self.first.map_or(log_time, |f| f.min(log_time)));
        self.last = self.last.max(log_time);
    }

    fn metadata(&self, file: &str, distro: &str) -> MetadataFile {
        let start = self.first.unwrap_or(0) as i64;
        let dur = self.first.map_or(0, |f| self.last - f) as i64;
        MetadataFile {
            rosbag2_bagfile_information: BagInfo {
                version: metadata::VERSION,
                storage_identifier: "mcap".into(),
                duration: Nanos { nanoseconds: dur },
                starting_time: Epoch { nanoseconds_since_epoch: start },
                message_count: self.count,
                topics_with_message_count: self
                    .topics
                    .iter()
                    .map(|t| TopicCount {
                        topic_metadata: TopicMetadata {
                            name: t.name.clone(),
                            type_name: t.type_name.clone(),
                            serialization_format: "cdr".into(),
                            offered_qos_profiles: t.qos.clone(),
                            type_description_hash: t.type_hash.clone(),
                        },
                        message_count: t.count,
                    })
                    .collect(),
                compression_format: String::new(),
                compression_mode: String::new(),
                relative_file_paths: vec![file.to_string()],
                files: vec![FileInfo {
                    path: file.into(),
                    starting_time: Epoch { nanoseconds_since_epoch: start },
                    duration: Nanos { nanoseconds: dur },
                    message_count: self.count,
                }],
                custom_data: None,
                ros_distro: distro.into(),
            },
        }
    }
}

/// Writes one bag directory: `<dir>/<dirname>_0.mcap` and `<dir>/metadata.yaml`.
pub struct BagWriter {
    dir: PathBuf,
    file: String,
    w: Option<mcap::Writer<File>>,
    tally: Tally,
    channels: Vec<u16>,
    by_name: BTreeMap<String, usize>,
    opts: WriterOptions,
    last_chunk: Instant,
    last_meta: Instant,
    pub bytes_in: u64,
}

impl BagWriter {
    /// Creates the bag directory; refuses one that exists (rosbag2 does the same), so nothing is overwritten.
    pub fn create(dir: &Path, opts: WriterOptions) -> Result<BagWriter> {
        if dir.exists() {
            bail!("{} already exists; choose a new bag name", dir.display())
        }
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let stem = dir.file_name().and_then(|s| s.to_str()).unwrap_or("bag").to_string();
        let file = format!("{stem}_0.mcap");
        // a plain File, not a BufWriter: a closed chunk is handed to the kernel at once, so SIGKILL loses at
        // most the chunk being filled
        let f = File::create(dir.join(&file)).with_context(|| format!("creating {file}"))?;
        let w = mcap_options(&opts)?.create(f).context("starting the MCAP file")?;
        let b = BagWriter {
            dir: dir.to_path_buf(),
            file,
            w: Some(w),
            tally: Tally::default(),
            channels: vec![],
            by_name: BTreeMap::new(),
            opts,
            last_chunk: Instant::now(),
            last_meta: Instant::now(),
            bytes_in: 0,
        };
        b.write_metadata()?;
        Ok(b)
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }
    pub fn file_path(&self) -> PathBuf {
        self.dir.join(&self.file)
    }

    /// Adds a topic with its full `ros2msg` definition; returns its index for [`BagWriter::write`].
    pub fn add_topic(&mut self, name: &str, type_name: &str, definition: &str, type_hash: &str, qos: Vec<Qos>) -> Result<usize> {
        if let Some(&i) = self.by_name.get(name) {
            return Ok(i);
        }
        let w = self.w.as_mut().ok_or_else(|| anyhow!("bag already finished"))?;
        let schema = w.add_schema(type_name, "ros2msg", definition.as_bytes())?;
        let ch = w.add_channel(schema, name, "cdr", &channel_metadata(&qos, type_hash))?;
        self.channels.push(ch);
        self.tally.topics.push(TopicInfo { name: name.into(), type_name: type_name.into(), qos, type_hash: type_hash.into(), count: 0 });
        let i = self.channels.len() - 1;
        self.by_name.insert(name.into(), i);
        Ok(i)
    }

    /// One serialized message (CDR with its 4-byte encapsulation header), times in ns since the epoch.
    pub fn write(&mut self, topic: usize, sequence: u32, log_time: u64, publish_time: u64, data: &[u8]) -> Result<()> {
        let ch = *self.channels.get(topic).ok_or_else(|| anyhow!("no topic #{topic}"))?;
        let w = self.w.as_mut().ok_or_else(|| anyhow!("bag already finished"))?;
        w.write_to_known_channel(&mcap::records::MessageHeader { channel_id: ch, sequence, log_time, publish_time }, data)?;
        self.tally.add(topic, log_time);
        self.bytes_in += data.len() as u64;
        self.tick()
    }

    /// Closes the open chunk when it is older than `chunk_max_age`, and refreshes metadata.yaml.
    pub fn tick(&mut self) -> Result<()> {
        if self.last_chunk.elapsed() >= self.opts.chunk_max_age {
            if let Some(w) = self.w.as_mut() {
                w.flush()?;
            }
            self.last_chunk = Instant::now();
        }
        if self.last_meta.elapsed() >= self.opts.metadata_every {
            self.write_metadata()?;
            self.last_meta = Instant::now();
        }
        Ok(())
    }

    pub fn topics(&self) -> &[TopicInfo] {
        &self.tally.topics
    }
    pub fn message_count(&self) -> u64 {
        self.tally.count
    }

    fn write_metadata(&self) -> Result<()> {
        self.tally
            .metadata(&self.file, &self.opts.ros_distro)
            .write(&self.dir)
            .with_context(|| format!("writing {}/metadata.yaml", self.dir.display()))
    }

    /// Writes the MCAP summary and footer and the final metadata.yaml.
    pub fn finish(mut self) -> Result<MetadataFile> {
        if let Some(mut w) = self.w.take() {
            w.finish()?;
        }
        self.write_metadata()?;
        Ok(self.tally.metadata(&self.file, &self.opts.ros_distro))
    }
}

/// One message read back from a bag.
#[derive(Debug, Clone)]
pub struct BagMessage {
    pub topic: Arc<str>,
    pub type_name: Arc<str>,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

/// A channel as found in the MCAP: topic, type, schema text, QoS.
#[derive(Debug, Clone)]
pub struct ChannelInfo {
    pub topic: String,
    pub type_name: String,
    pub definition: String,
    pub qos: Vec<Qos>,
    pub type_hash: String,
}

/// How far a linear read of one MCAP file got.
#[derive(Debug, Clone)]
pub struct Scan {
    pub messages: u64,
    pub channels: Vec<ChannelInfo>,
    /// why the read stopped before the end (a killed recorder leaves a partial chunk and no footer)
    pub stopped: Option<String>,
    pub has_footer: bool,
}

/// A bag directory opened for reading.
pub struct BagReader {
    pub dir: PathBuf,
    pub metadata: Option<MetadataFile>,
    pub files: Vec<PathBuf>,
}

impl BagReader {
    /// Opens a bag directory (or a bare .mcap file). metadata.yaml is optional: without it, every .mcap in
    /// the directory is read.
    pub fn open(path: &Path) -> Result<BagReader> {
        if path.is_file() {
            return Ok(BagReader { dir: path.parent().unwrap_or(Path::new(".")).to_path_buf(), metadata: None, files: vec![path.to_path_buf()] });
        }
        if !path.is_dir() {
            bail!("{}: no such bag (want a rosbag2 directory or an .mcap file)", path.display())
        }
        let mp = path.join("metadata.yaml");
        let metadata = if mp.is_file() {
            let text = std::fs::read_to_string(&mp)?;
            Some(MetadataFile::from_yaml(&text).with_context(|| format!("{}: not rosbag2 metadata", mp.display()))?)
        } else {
            None
        };
        let mut files: Vec<PathBuf> = match &metadata {
            Some(m) if !m.rosbag2_bagfile_information.relative_file_paths.is_empty() => {
                if m.rosbag2_bagfile_information.storage_identifier != "mcap" {
                    bail!("{}: storage '{}' is not supported (only mcap)", path.display(), m.rosbag2_bagfile_information.storage_identifier)
                }
                m.rosbag2_bagfile_information.relative_file_paths.iter().map(|f| path.join(Path::new(f).file_name().unwrap_or_default())).collect()
            }
            _ => std::fs::read_dir(path)?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().map(|e| e == "mcap").unwrap_or(false))
                .collect(),
        };
        files.sort();
        if files.is_empty() {
            bail!("{}: no .mcap file in the bag", path.display())
        }
        for f in &files {
            if !f.is_file() {
                bail!("{}: listed in metadata.yaml but missing", f.display())
            }
        }
        Ok(BagReader { dir: path.to_path_buf(), metadata, files })
    }

    /// Reads every message in file order, calling `f` for each; stops at the first unreadable record (what
    /// a killed recorder leaves) and reports it in the returned scans. `f` returns false to stop early.
    pub fn for_each(&self, mut f: impl FnMut(BagMessage) -> bool) -> Result<Vec<Scan>> {
        let mut scans = vec![];
        'files: for path in &self.files {
            let file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
            // SAFETY: the map is read-only and dropped before returning; a bag is not modified while read
            let map = unsafe { memmap2::Mmap::map(&file) }.with_context(|| format!("mapping {}", path.display()))?;
            if !map.starts_with(b"\x89MCAP0\r\n") {
                bail!("{}: not an MCAP file (bad magic)", path.display())
            }
            let mut scan = Scan { messages: 0, channels: vec![], stopped: None, has_footer: mcap::read::footer(&map).is_ok() };
            // the sans-io reader with a record length limit: a damaged length field (a chunk's or a record's)
            // is an error here, not an allocation of its value (mcap's MessageStream sets no limit)
            let limit = map.len().max(MIN_RECORD_LIMIT);
            let mut reader = mcap::sans_io::MessageReader::new_with_options(
                mcap::sans_io::LinearReaderOptions::default().with_skip_end_magic(true).with_record_length_limit(limit),
            );
            let mut rest: &[u8] = &map;
            let mut known: BTreeMap<u16, (Arc<str>, Arc<str>)> = BTreeMap::new();
            while let Some(ev) = reader.next_event() {
                let m = match ev {
                    Ok(mcap::sans_io::MessageReadEvent::ReadRequest(n)) => {
                        let len = n.min(rest.len());
                        reader.insert(len).copy_from_slice(&rest[..len]);
                        reader.notify_read(len);
                        rest = &rest[len..];
                        continue;
                    }
                    Ok(mcap::sans_io::MessageReadEvent::Message(m)) => m,
                    Err(e) => {
                        scan.stopped = Some(e.to_string());
                        break;
                    }
                };
                let (topic, ty) = known
                    .entry(m.channel.id)
                    .or_insert_with(|| {
                        scan.channels.push(channel_info(&m.channel));
                        let ty = m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
                        (Arc::from(m.channel.topic.as_str()), Arc::from(ty.as_str()))
                    })
                    .clone();
                scan.messages += 1;
                let msg = BagMessage {
                    topic,
                    type_name: ty,
                    sequence: m.sequence,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                    data: m.data.into_owned(),
                };
                if !f(msg) {
                    scans.push(scan);
                    break 'files;
                }
            }
            scans.push(scan);
        }
        Ok(scans)
    }
}

/// The smallest record length limit when reading: a record (a chunk, or a message in one) may be longer than
/// a small compressed file, never longer than this.
const MIN_RECORD_LIMIT: usize = 256 << 20;

fn channel_info(c: &mcap::Channel) -> ChannelInfo {
    ChannelInfo {
        topic: c.topic.clone(),
        type_name: c.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
        definition: c.schema.as_ref().map(|s| String::from_utf8_lossy(&s.data).into_owned()).unwrap_or_default(),
        qos: c.metadata.get("offered_qos_profiles").map(|s| metadata::parse_qos_yaml(s)).unwrap_or_default(),
        type_hash: c.metadata.get("topic_type_hash").cloned().unwrap_or_default(),
    }
}

/// What reindex did.
#[derive(Debug, Clone)]
pub struct Reindexed {
    pub messages: u64,
    pub rewritten: bool,
    pub stopped: Option<String>,
    pub bytes_before: u64,
    pub bytes_after: u64,
}

/// Repairs a bag: an MCAP without its footer (a killed recorder) is rewritten from everything readable
/// (all complete chunks) with a summary and footer, and metadata.yaml is rebuilt from the messages.
pub fn reindex(dir: &Path) -> Result<Reindexed> {
    if !dir.is_dir() {
        bail!("{}: not a bag directory", dir.display())
    }
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(dir)?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().map(|e| e == "mcap").unwrap_or(false)).collect();
    files.sort();
    let [file] = files.as_slice() else { bail!("{}: want exactly one .mcap file, found {}", dir.display(), files.len()) };
    let bytes_before = std::fs::metadata(file)?.len();
    let reader = BagReader { dir: dir.to_path_buf(), metadata: None, files: vec![file.clone()] };
    let name = file.file_name().and_then(|s| s.to_str()).unwrap_or("bag_0.mcap").to_string();
    let tmp = dir.join(format!(".{name}.reindex"));
    let _ = std::fs::remove_file(&tmp);
    // first pass: counts, times and channels (with their schema text and QoS) of everything readable
    let mut tally = Tally::default();
    let mut index: BTreeMap<String, usize> = BTreeMap::new();
    let scan = reader
        .for_each(|m| {
            let i = *index.entry(m.topic.to_string()).or_insert_with(|| {
                tally.topics.push(TopicInfo {
                    name: m.topic.to_string(),
                    type_name: m.type_name.to_string(),
                    qos: vec![],
                    type_hash: String::new(),
                    count: 0,
                });
                tally.topics.len() - 1
            });
            tally.add(i, m.log_time);
            true
        })?
        .pop()
        .ok_or_else(|| anyhow!("nothing read"))?;
    for c in &scan.channels {
        if let Some(&i) = index.get(&c.topic) {
            tally.topics[i].qos = c.qos.clone();
            tally.topics[i].type_hash = c.type_hash.clone();
        }
    }
    let rewritten = !scan.has_footer;
    if rewritten {
        let mut w = mcap_options(&WriterOptions::default())?.create(File::create(&tmp)?)?;
        let mut chans: BTreeMap<String, u16> = BTreeMap::new();
        for c in &scan.channels {
            let s = w.add_schema(&c.type_name, "ros2msg", c.definition.as_bytes())?;
            chans.insert(c.topic.clone(), w.add_channel(s, &c.topic, "cdr", &channel_metadata(&c.qos, &c.type_hash))?);
        }
        let mut failed: Option<mcap::McapError> = None;
        reader.for_each(|m| {
            let ch = chans[&*m.topic];
            match w.write_to_known_channel(
                &mcap::records::MessageHeader { channel_id: ch, sequence: m.sequence, log_time: m.log_time, publish_time: m.publish_time },
                &m.data,
            ) {
                Ok(()) => true,
                Err(e) => {
                    failed = Some(e);
                    false
                }
            }
        })?;
        if let Some(e) = failed {
            let _ = std::fs::remove_file(&tmp);
            return Err(anyhow!("rewriting {}: {e}", file.display()));
        }
        w.finish()?;
        std::fs::rename(&tmp, file)?;
    }
    tally.metadata(&name, "kilted").write(dir)?;
    Ok(Reindexed { messages: tally.count, rewritten, stopped: scan.stopped, bytes_before, bytes_after: std::fs::metadata(file)?.len() })
}
