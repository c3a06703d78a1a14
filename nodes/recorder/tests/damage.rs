//! Bags under damage: truncated at any byte, bit-flipped, or not bags at all. Reading (`info`, `play`) and
//! `reindex` end with an error or a result, never a panic, and `reindex` keeps every chunk that was complete
//! before the cut. Seeded property tests (proptest); `PROPTEST_CASES` sets the cases per property
//! (256 by default in `cargo test`; docs/bags.md has the long run's counts).
use pincer_bag::bag::{reindex, BagReader, BagWriter, WriterOptions};
use proptest::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// A finished bag of 3 topics with many small chunks, its bytes and the (end offset, messages) of each chunk.
struct Sample {
    bytes: Vec<u8>,
    chunks: Vec<(u64, u64)>,
    messages: u64,
    name: String,
}

fn sample() -> &'static Sample {
    static S: OnceLock<Sample> = OnceLock::new();
    S.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let bag = dir.path().join("b");
        let opts = WriterOptions { chunk_size: 2048, compression: "zstd".into(), ..Default::default() };
        let mut w = BagWriter::create(&bag, opts).unwrap();
        let topics: Vec<usize> =
            ["/a", "/b", "/c"].iter().map(|t| w.add_topic(t, "std_msgs/msg/String", "string data\n", "RIHS01_x", vec![]).unwrap()).collect();
        let mut n = 0u64;
        for i in 0..300u32 {
            let body = format!("message {i} {}", "x".repeat((i % 37) as usize));
            let mut cdr = vec![0, 1, 0, 0];
            cdr.extend(((body.len() + 1) as u32).to_le_bytes());
            cdr.extend(body.as_bytes());
            cdr.push(0);
            w.write(topics[i as usize % 3], i, 1_000_000_000 + u64::from(i) * 10_000_000, 0, &cdr).unwrap();
            n += 1;
        }
        let path = w.file_path();
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().expect("a finished bag has a summary");
        let mut chunks: Vec<(u64, u64)> = summary
            .chunk_indexes
            .iter()
            .map(|c| {
                let msgs = summary.read_message_indexes(&bytes, c).unwrap().values().map(|v| v.len() as u64).sum();
                (c.chunk_start_offset + c.chunk_length, msgs)
            })
            .collect();
        chunks.sort();
        assert!(chunks.len() >= 10, "want many chunks, got {}", chunks.len());
        Sample { bytes, chunks, messages: n, name: path.file_name().unwrap().to_string_lossy().into_owned() }
    })
}

/// Every read path over a damaged copy: open + read all (info, play) and reindex. Returns reindex's count.
fn read_all(dir: &Path) -> (Result<u64, String>, Result<u64, String>) {
    let read = BagReader::open(dir).map_err(|e| e.to_string()).and_then(|r| {
        let mut n = 0u64;
        r.for_each(|_| {
            n += 1;
            true
        })
        .map(|_| n)
        .map_err(|e| e.to_string())
    });
    let re = reindex(dir).map(|r| r.messages).map_err(|e| e.to_string());
    (read, re)
}

fn damaged(bytes: &[u8], name: &str) -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join(name), bytes).unwrap();
    d
}

proptest! {
    #![proptest_config(ProptestConfig { failure_persistence: None, ..ProptestConfig::default() })]

    /// A bag cut at any byte: reindex keeps at least every message of the chunks that ended before the cut.
    #[test]
    fn a_bag_cut_anywhere_keeps_every_complete_chunk(frac in 0.0f64..1.0) {
        let s = sample();
        let cut = (frac * s.bytes.len() as f64) as usize;
        let d = damaged(&s.bytes[..cut], &s.name);
        let complete: u64 = s.chunks.iter().filter(|(end, _)| *end as usize <= cut).map(|c| c.1).sum();
        let (read, re) = read_all(d.path());
        if cut < 8 {
            prop_assert!(read.is_err() && re.is_err(), "a cut inside the magic must be an error");
        } else {
            let kept = re.map_err(|e| TestCaseError::fail(format!("reindex of a bag cut at {cut}: {e}")))?;
            prop_assert!(kept >= complete && kept <= s.messages, "cut at {cut}: kept {kept}, complete chunks hold {complete}");
            // the repaired bag reads whole
            let again = read_all(d.path()).0.map_err(TestCaseError::fail)?;
            prop_assert_eq!(again, kept);
        }
    }

    /// Bytes flipped anywhere: every read path ends, with a result or an error.
    #[test]
    fn flipped_bytes_never_panic(flips in proptest::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..8)) {
        let s = sample();
        let mut b = s.bytes.clone();
        for (i, x) in &flips {
            let k = i.index(b.len());
            b[k] ^= x;
        }
        let d = damaged(&b, &s.name);
        let (read, re) = read_all(d.path());
        if let Ok(n) = re {
            prop_assert!(n <= s.messages + 1000, "reindex invented {n} messages");
        }
        let _ = read;
    }

    /// Files that are not bags: random bytes, with and without the MCAP magic, and a metadata.yaml of junk.
    #[test]
    fn foreign_files_are_errors(junk in proptest::collection::vec(any::<u8>(), 0..4096), magic in any::<bool>(), yaml in ".{0,200}") {
        let mut b = if magic { b"\x89MCAP0\r\n".to_vec() } else { vec![] };
        b.extend(&junk);
        let d = damaged(&b, "x_0.mcap");
        let (read, re) = read_all(d.path());
        if !magic {
            prop_assert!(read.is_err() && re.is_err());
        }
        std::fs::write(d.path().join("metadata.yaml"), yaml.as_bytes()).unwrap();
        let _ = read_all(d.path());
    }
}
