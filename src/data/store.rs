//! MCAP files of episodes: a writer, and a reader that validates schema and counts and
//! recovers every complete episode before any damage.
//!
//! An episode's steps are messages on `/step`; an `/episode` message (JSON metadata) follows
//! them and closes the episode, so a reader knows an episode is whole only when that message
//! arrives and its step count matches.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata, Record};
use mcap::{Compression, WriteOptions};

use super::episode::{Episode, EpisodeMeta, StepLayout};
use super::schema::{
    DATASET_METADATA, EPISODE_SCHEMA, EPISODE_TOPIC, MAX_STEP_DIM, STEP_MESSAGE_ENCODING,
    STEP_SCHEMA, STEP_SCHEMA_ENCODING, STEP_TOPIC, StepSchema, decode_step, encode_step,
};

/// Why an episode file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The file could not be opened or read.
    #[error("cannot open {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// Writing the file failed (I/O, MCAP, or an episode of another layout).
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What failed.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The step schema record is not valid JSON of a step layout.
    #[error("{path}: the step schema does not parse: {source}")]
    StepSchema {
        /// The file.
        path: PathBuf,
        /// The JSON error.
        #[source]
        source: serde_json::Error,
    },
    /// The file is not a simpl episode file (no MCAP magic, wrong schema or encoding).
    #[error("{path} is not a simpl episode file: {reason}")]
    Schema {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
}

/// Writes one MCAP file of episodes.
pub struct EpisodeWriter {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    layout: StepLayout,
    step_channel: u16,
    episode_channel: u16,
    sequence: u32,
    buf: Vec<u8>,
}

impl EpisodeWriter {
    /// Creates `path` with the dataset-level metadata record (generator config, version).
    pub fn create(
        path: &Path,
        layout: StepLayout,
        dataset: &BTreeMap<String, String>,
    ) -> Result<Self, StoreError> {
        let file = File::create(path).map_err(|source| StoreError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let err = |e: mcap::McapError| StoreError::Write {
            path: path.to_path_buf(),
            source: io_first(e),
        };
        let mut writer = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .calculate_chunk_crcs(true)
            .profile("simpl")
            .library(format!("simpl {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(err)?;
        let schema = serde_json::to_vec(&StepSchema::new(layout)).expect("schema serialises");
        let step_schema = writer
            .add_schema(STEP_SCHEMA, STEP_SCHEMA_ENCODING, &schema)
            .map_err(err)?;
        let step_channel = writer
            .add_channel(
                step_schema,
                STEP_TOPIC,
                STEP_MESSAGE_ENCODING,
                &BTreeMap::new(),
            )
            .map_err(err)?;
        let episode_schema = writer
            .add_schema(EPISODE_SCHEMA, "jsonschema", br#"{"type":"object"}"#)
            .map_err(err)?;
        let episode_channel = writer
            .add_channel(episode_schema, EPISODE_TOPIC, "json", &BTreeMap::new())
            .map_err(err)?;
        writer
            .write_metadata(&Metadata {
                name: DATASET_METADATA.into(),
                metadata: dataset.clone(),
            })
            .map_err(err)?;
        Ok(EpisodeWriter {
            path: path.to_path_buf(),
            writer,
            layout,
            step_channel,
            episode_channel,
            sequence: 0,
            buf: Vec::new(),
        })
    }

    fn err(&self, e: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> StoreError {
        StoreError::Write {
            path: self.path.clone(),
            source: e.into(),
        }
    }

    /// Appends an episode: its steps on `/step`, then its metadata on `/episode`; an episode of
    /// another layout is an error.
    pub fn write_episode(&mut self, episode: &Episode) -> Result<(), StoreError> {
        if episode.layout != self.layout {
            return Err(self.err(format!(
                "episode {} has layout {:?}, the file {:?}",
                episode.meta.index, episode.layout, self.layout
            )));
        }
        let index = episode.meta.index;
        for t in 0..episode.len() {
            encode_step(
                &mut self.buf,
                index,
                t as u32,
                episode.obs_at(t),
                episode.action_at(t),
                episode.rewards[t],
                episode.terminals[t],
                episode.timeouts[t],
                episode.qpos_at(t),
                episode.qvel_at(t),
            );
            let header = self.header(self.step_channel, index << 20 | t as u64);
            self.writer
                .write_to_known_channel(&header, &self.buf)
                .map_err(|e| self.err(io_first(e)))?;
        }
        let mut meta = episode.meta.clone();
        meta.steps = episode.len();
        let json = serde_json::to_vec(&meta).map_err(|e| self.err(e))?;
        let header = self.header(self.episode_channel, index << 20 | episode.len() as u64);
        self.writer
            .write_to_known_channel(&header, &json)
            .map_err(|e| self.err(io_first(e)))
    }

    /// The next message header; log time orders messages by (episode, step).
    fn header(&mut self, channel_id: u16, time: u64) -> MessageHeader {
        let sequence = self.sequence;
        self.sequence = self.sequence.wrapping_add(1);
        MessageHeader {
            channel_id,
            sequence,
            log_time: time,
            publish_time: time,
        }
    }

    /// Writes the summary and footer and flushes to disk.
    pub fn finish(mut self) -> Result<(), StoreError> {
        self.writer.finish().map_err(|e| self.err(io_first(e)))?;
        let path = self.path;
        let err = |e: std::io::Error| StoreError::Write {
            path: path.clone(),
            source: e.into(),
        };
        let file = self
            .writer
            .into_inner()
            .into_inner()
            .map_err(|e| err(e.into_error()))?;
        file.sync_all().map_err(err)
    }
}

/// The I/O error inside an MCAP write error, so a full disk reads "No space left on device"
/// rather than the MCAP crate's generic "I/O error from writing, or reading a compression stream".
fn io_first(e: mcap::McapError) -> Box<dyn std::error::Error + Send + Sync> {
    match e {
        mcap::McapError::Io(io) => Box::new(io),
        other => Box::new(other),
    }
}

/// The longest chunk the reader decompresses (a chunk's stated sizes are read before its CRC
/// can be checked, so a damaged size must not allocate without bound); the writer's chunks are
/// a few MiB.
const MAX_CHUNK_BYTES: usize = 256 << 20;

/// Every record of a file, chunks flattened, each chunk checked against its CRC before any of
/// its records is yielded, and the data and summary sections against theirs.
struct Records<'a> {
    reader: mcap::sans_io::LinearReader,
    rest: &'a [u8],
}

impl<'a> Records<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        let options = mcap::sans_io::LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(MAX_CHUNK_BYTES.max(bytes.len()));
        Records {
            reader: mcap::sans_io::LinearReader::new_with_options(options),
            rest: bytes,
        }
    }
}

impl Iterator for Records<'_> {
    type Item = Result<Record<'static>, mcap::McapError>;

    fn next(&mut self) -> Option<Self::Item> {
        use mcap::sans_io::LinearReadEvent;
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = need.min(self.rest.len());
                    self.reader.insert(n).copy_from_slice(&self.rest[..n]);
                    self.reader.notify_read(n);
                    self.rest = &self.rest[n..];
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    return Some(mcap::parse_record(opcode, data).map(Record::into_owned));
                }
                Err(e) => return Some(Err(e)),
            }
        }
        None
    }
}

/// What a file held, and where it was damaged if it was.
#[derive(Debug, Clone)]
pub struct FileContents {
    /// The file read.
    pub path: PathBuf,
    /// The step layout its schema declares.
    pub layout: StepLayout,
    /// The dataset-level metadata record (env, generator, config, crate version).
    pub dataset: BTreeMap<String, String>,
    /// Every complete episode before any damage, in file order.
    pub episodes: Vec<Episode>,
    /// Set if reading stopped early: what was wrong.
    pub damage: Option<String>,
}

/// Reads every complete episode of a file. Schema problems are errors; damage to the data
/// (truncation, a bad chunk CRC, a malformed message) stops the read and is reported in
/// `damage`, with the episodes before it returned.
pub fn read_episodes(path: &Path) -> Result<FileContents, StoreError> {
    let bytes = std::fs::read(path).map_err(|source| StoreError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let schema_err = |reason: String| StoreError::Schema {
        path: path.to_path_buf(),
        reason,
    };
    if bytes.len() < 8 || &bytes[..8] != b"\x89MCAP0\r\n" {
        return Err(schema_err("no MCAP magic at the start".into()));
    }
    let records = Records::new(&bytes);

    let mut layout: Option<StepLayout> = None;
    let mut step_schema = None;
    let mut channels: BTreeMap<u16, &'static str> = BTreeMap::new();
    let mut dataset = BTreeMap::new();
    let mut episodes = Vec::new();
    let mut current: Option<Episode> = None;
    let mut damage = None;
    let mut finished = false;

    for record in records {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                damage = Some(format!(
                    "unreadable record after {} complete episodes: {e}",
                    episodes.len()
                ));
                break;
            }
        };
        match record {
            Record::Schema { header, data } if header.name == STEP_SCHEMA => {
                if header.encoding != STEP_SCHEMA_ENCODING {
                    return Err(schema_err(format!(
                        "step schema encoding {:?}, expected {STEP_SCHEMA_ENCODING:?}",
                        header.encoding
                    )));
                }
                let s: StepSchema =
                    serde_json::from_slice(&data).map_err(|source| StoreError::StepSchema {
                        path: path.to_path_buf(),
                        source,
                    })?;
                let l = s.layout;
                if [l.obs_dim, l.action_dim, l.nq, l.nv]
                    .iter()
                    .any(|&d| d > MAX_STEP_DIM)
                {
                    return Err(schema_err(format!(
                        "the step schema declares arrays of {l:?}, over the {MAX_STEP_DIM} values a step may hold"
                    )));
                }
                layout = Some(l);
                step_schema = Some(header.id);
            }
            Record::Schema { .. } => {}
            Record::Channel(ch) => {
                let role = match ch.topic.as_str() {
                    STEP_TOPIC => {
                        if Some(ch.schema_id) != step_schema
                            || ch.message_encoding != STEP_MESSAGE_ENCODING
                        {
                            return Err(schema_err(format!(
                                "channel {STEP_TOPIC} has encoding {:?} / schema {}, expected {STEP_MESSAGE_ENCODING:?}",
                                ch.message_encoding, ch.schema_id
                            )));
                        }
                        STEP_TOPIC
                    }
                    EPISODE_TOPIC => EPISODE_TOPIC,
                    other => return Err(schema_err(format!("unexpected channel {other:?}"))),
                };
                channels.insert(ch.id, role);
            }
            Record::Metadata(m) if m.name == DATASET_METADATA => dataset = m.metadata,
            Record::Message { header, data } => {
                let Some(layout) = layout else {
                    return Err(schema_err("a message precedes the step schema".into()));
                };
                match channels.get(&header.channel_id).copied() {
                    Some(STEP_TOPIC) => {
                        let Some(step) = decode_step(&data, &layout) else {
                            damage = Some(format!(
                                "malformed step message (sequence {}) after {} complete episodes",
                                header.sequence,
                                episodes.len()
                            ));
                            break;
                        };
                        let ep = current.get_or_insert_with(|| {
                            Episode::new(placeholder_meta(step.episode), layout)
                        });
                        if ep.meta.index != step.episode || ep.len() != step.t as usize {
                            damage = Some(format!(
                                "step {} of episode {} out of order (expected step {} of episode {}) after {} complete episodes",
                                step.t,
                                step.episode,
                                ep.len(),
                                ep.meta.index,
                                episodes.len()
                            ));
                            break;
                        }
                        ep.push(
                            &step.obs,
                            &step.action,
                            step.reward,
                            step.terminal,
                            step.timeout,
                            &step.qpos,
                            &step.qvel,
                        );
                    }
                    Some(_) => {
                        let meta: EpisodeMeta = match serde_json::from_slice(&data) {
                            Ok(m) => m,
                            Err(e) => {
                                damage = Some(format!(
                                    "malformed episode record after {} complete episodes: {e}",
                                    episodes.len()
                                ));
                                break;
                            }
                        };
                        let mut ep = current
                            .take()
                            .unwrap_or_else(|| Episode::new(placeholder_meta(meta.index), layout));
                        if ep.meta.index != meta.index || ep.len() != meta.steps {
                            damage = Some(format!(
                                "episode {} declares {} steps but {} were read",
                                meta.index,
                                meta.steps,
                                ep.len()
                            ));
                            break;
                        }
                        if !meta.final_obs.is_empty() && meta.final_obs.len() != layout.obs_dim {
                            damage = Some(format!(
                                "episode {} has a final observation of {} values, the step schema's observations have {}",
                                meta.index,
                                meta.final_obs.len(),
                                layout.obs_dim
                            ));
                            break;
                        }
                        ep.meta = meta;
                        episodes.push(ep);
                    }
                    None => {
                        return Err(schema_err(format!(
                            "message on unknown channel {}",
                            header.channel_id
                        )));
                    }
                }
            }
            Record::DataEnd(_) | Record::Footer(_) => finished = true,
            _ => {}
        }
    }
    if damage.is_none() && !finished {
        damage = Some(format!(
            "file ends without its footer (truncated) after {} complete episodes",
            episodes.len()
        ));
    }
    if damage.is_none() && current.as_ref().is_some_and(|e| !e.is_empty()) {
        damage = Some("the last episode has no closing record".into());
    }
    let layout = layout.ok_or_else(|| schema_err("no step schema record".into()))?;
    Ok(FileContents {
        path: path.to_path_buf(),
        layout,
        dataset,
        episodes,
        damage,
    })
}

fn placeholder_meta(index: u64) -> EpisodeMeta {
    EpisodeMeta {
        index,
        env: String::new(),
        task: String::new(),
        seed: 0,
        generator: String::new(),
        steps: 0,
        subtask_completions: Vec::new(),
        extra: BTreeMap::new(),
        final_obs: Vec::new(),
    }
}
