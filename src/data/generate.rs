//! Resumable, deterministic dataset generation.
//!
//! Episode `i` is generated from its own random stream (seed, i), so the dataset does not
//! depend on the thread count. Episodes are produced in shards of consecutive indices; each
//! finished shard is written (temporary file, then rename) and recorded in the manifest, so a
//! killed run resumes at the first unfinished shard and ends with exactly the files an
//! uninterrupted run writes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;

use super::dataset::{DataError, FORMAT, MANIFEST, Manifest, ShardInfo};
use super::episode::{Episode, StepLayout};
use super::store::EpisodeWriter;

/// Something that can produce episode `i` on demand.
pub trait EpisodeSource: Sync {
    /// The generator's settings, recorded in the manifest; a resumed run must have the same.
    type Config: Serialize;
    /// Why an episode could not be made (not a rejection: the run stops on it).
    type Error: std::error::Error + Send + Sync + 'static;
    /// The environment family, as the manifest records it (`maze`, `kitchen`).
    fn env_name(&self) -> &str;
    /// The generator's name, as the manifest records it.
    fn generator_name(&self) -> &str;
    /// The settings `episode` runs with.
    fn config(&self) -> &Self::Config;
    /// Array sizes of the episodes it produces.
    fn layout(&self) -> StepLayout;
    /// Episode `index`, or `None` if the generator rejects it (too short, failed).
    fn episode(&self, index: u64) -> Result<Option<Episode>, Self::Error>;
    /// A digest of the physics the episodes come from (`env::physics_digest`), recorded in the
    /// manifest; a resumed or reused dataset must have the same.
    fn physics(&self) -> Option<String> {
        None
    }
}

/// Rejected episodes in a row after which a run stops, instead of writing empty shards forever
/// (as a maze config whose `drop_at_most` reaches `max_steps` would).
pub const MAX_DROPPED_IN_A_ROW: u64 = 1000;

/// When to stop and how to chunk the work.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// Stop once at least this many transitions are kept (the last episode is kept whole).
    pub transitions: Option<usize>,
    /// ... or once this many episodes are kept.
    pub episodes: Option<usize>,
    /// Episode indices per shard.
    pub shard_size: u64,
    /// Give up after this many indices without reaching the target.
    pub max_indices: u64,
}

/// Why dataset generation stopped.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    /// The dataset folder or its manifest could not be read or written.
    #[error(transparent)]
    Data(#[from] DataError),
    #[error(
        "{dir} holds a dataset made with a different config ({what}): delete that folder to make this one there, or (with `simpl data`) give another --out"
    )]
    /// The folder holds a dataset of another generator, config or step layout.
    ConfigMismatch {
        /// The dataset folder.
        dir: PathBuf,
        /// The existing dataset's generator and config.
        what: String,
    },
    /// The folder holds a dataset recorded under other physics (the model changed since).
    #[error(
        "{dir} was recorded with physics {recorded}, but the model now compiles to {now} (its MJCF, or the ant's controller, changed since): delete that folder to record the dataset again, or give another --out"
    )]
    PhysicsChanged {
        /// The dataset folder.
        dir: PathBuf,
        /// The digest the manifest records.
        recorded: String,
        /// The digest of the model today.
        now: String,
    },
    /// The source failed to make an episode.
    #[error("episode {index}: {source}")]
    Episode {
        /// The episode's generator index.
        index: u64,
        /// The source's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A shard could not be written.
    #[error("cannot write shard {path}: {message}")]
    Write {
        /// The shard file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// The generator rejected this many episodes in a row: its settings drop everything.
    #[error(
        "the generator rejected {dropped} episodes in a row (indices up to {last_index}): its settings drop every episode"
    )]
    AllDropped {
        /// Consecutive rejected episodes.
        dropped: u64,
        /// The last index tried.
        last_index: u64,
    },
    /// `Target::max_indices` episode indices were tried without reaching the target.
    #[error("gave up after {indices} episode indices with {kept} kept: the target is out of reach")]
    Exhausted {
        /// Indices tried.
        indices: u64,
        /// Episodes kept.
        kept: usize,
    },
}

/// What a run produced.
#[derive(Debug, Clone, Serialize)]
pub struct GenerateSummary {
    /// Episodes the dataset holds.
    pub episodes: usize,
    /// Transitions the dataset holds.
    pub transitions: usize,
    /// Shard files the dataset holds.
    pub shards: usize,
    /// Episode indices tried (kept + rejected).
    pub indices: u64,
    /// Shards already present when this run started (resumed work).
    pub resumed_shards: usize,
}

fn reached(target: &Target, episodes: usize, transitions: usize) -> bool {
    target.transitions.is_some_and(|t| transitions >= t)
        || target.episodes.is_some_and(|e| episodes >= e)
}

/// Generates (or resumes) a dataset in `dir`.
pub fn generate<S: EpisodeSource>(
    dir: &Path,
    source: &S,
    target: Target,
) -> Result<GenerateSummary, GenerateError> {
    crate::files::create_dir_all(dir).map_err(|source| DataError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let config = serde_json::to_value(source.config()).expect("generator config serialises");
    let mut manifest = if dir.join(MANIFEST).exists() {
        let m = Manifest::load(dir)?;
        if m.config != config
            || m.layout != source.layout()
            || m.generator != source.generator_name()
        {
            return Err(GenerateError::ConfigMismatch {
                dir: dir.to_path_buf(),
                what: format!("generator {} with config {}", m.generator, m.config),
            });
        }
        // Datasets written before digests were recorded carry none and are taken as they are.
        if let (Some(recorded), Some(now)) = (&m.physics, source.physics())
            && *recorded != now
        {
            return Err(GenerateError::PhysicsChanged {
                dir: dir.to_path_buf(),
                recorded: recorded.clone(),
                now,
            });
        }
        m
    } else {
        Manifest {
            format: FORMAT.into(),
            env: source.env_name().into(),
            generator: source.generator_name().into(),
            config: config.clone(),
            crate_version: env!("CARGO_PKG_VERSION").into(),
            layout: source.layout(),
            physics: source.physics(),
            shards: Vec::new(),
            complete: false,
        }
    };
    let resumed_shards = manifest.shards.len();
    let mut next_index = manifest.shards.last().map_or(0, |s| s.end_index);
    let goal = target
        .transitions
        .map_or(target.episodes.unwrap_or(0) as u64, |t| t as u64);
    let bar = ProgressBar::new(goal).with_style(
        ProgressStyle::with_template("{msg} {bar:30} {pos}/{len} {per_sec} eta {eta}")
            .expect("static template"),
    );
    bar.set_message(format!("{} data", source.env_name()));
    let progress = |m: &Manifest| if target.transitions.is_some() { m.transitions() } else { m.episodes() } as u64;
    bar.set_position(progress(&manifest));

    let mut dataset_meta = BTreeMap::new();
    dataset_meta.insert("env".to_string(), source.env_name().to_string());
    dataset_meta.insert("generator".to_string(), source.generator_name().to_string());
    dataset_meta.insert("config".to_string(), config.to_string());
    dataset_meta.insert(
        "crate_version".to_string(),
        env!("CARGO_PKG_VERSION").to_string(),
    );

    let mut dropped_in_a_row = 0u64;
    while !manifest.complete {
        if reached(&target, manifest.episodes(), manifest.transitions()) {
            manifest.complete = true;
            manifest.save(dir)?;
            break;
        }
        if next_index >= target.max_indices {
            return Err(GenerateError::Exhausted {
                indices: next_index,
                kept: manifest.episodes(),
            });
        }
        let end = (next_index + target.shard_size).min(target.max_indices);
        let produced: Vec<Result<Option<Episode>, GenerateError>> = (next_index..end)
            .into_par_iter()
            .map(|i| {
                source.episode(i).map_err(|e| GenerateError::Episode {
                    index: i,
                    source: Box::new(e),
                })
            })
            .collect();
        // Keep episodes in index order until the target is reached.
        let (mut episodes, mut transitions) = (manifest.episodes(), manifest.transitions());
        let mut kept = Vec::new();
        let mut last = end;
        for (offset, result) in produced.into_iter().enumerate() {
            let Some(ep) = result? else {
                dropped_in_a_row += 1;
                if dropped_in_a_row >= MAX_DROPPED_IN_A_ROW {
                    return Err(GenerateError::AllDropped {
                        dropped: dropped_in_a_row,
                        last_index: next_index + offset as u64,
                    });
                }
                continue;
            };
            dropped_in_a_row = 0;
            {
                episodes += 1;
                transitions += ep.len();
                kept.push(ep);
                if reached(&target, episodes, transitions) {
                    last = next_index + offset as u64 + 1;
                    break;
                }
            }
        }
        let file = format!("shard-{:05}.mcap", manifest.shards.len());
        write_shard(dir, &file, source.layout(), &dataset_meta, &kept)?;
        manifest.shards.push(ShardInfo {
            file,
            episodes: kept.len(),
            transitions: kept.iter().map(Episode::len).sum(),
            first_index: next_index,
            end_index: last,
        });
        manifest.complete = reached(&target, episodes, transitions);
        manifest.save(dir)?;
        bar.set_position(progress(&manifest));
        next_index = last;
    }
    bar.finish_and_clear();
    Ok(GenerateSummary {
        episodes: manifest.episodes(),
        transitions: manifest.transitions(),
        shards: manifest.shards.len(),
        indices: manifest.shards.last().map_or(0, |s| s.end_index),
        resumed_shards,
    })
}

fn write_shard(
    dir: &Path,
    file: &str,
    layout: StepLayout,
    meta: &BTreeMap<String, String>,
    episodes: &[Episode],
) -> Result<(), GenerateError> {
    let path = dir.join(file);
    let tmp = dir.join(format!("{file}.tmp"));
    let werr = |e: &dyn std::fmt::Display| GenerateError::Write {
        path: path.clone(),
        message: e.to_string(),
    };
    let written = (|| {
        let mut writer = EpisodeWriter::create(&tmp, layout, meta).map_err(|e| werr(&e))?;
        for ep in episodes {
            writer.write_episode(ep).map_err(|e| werr(&e))?;
        }
        writer.finish().map_err(|e| werr(&e))?;
        std::fs::rename(&tmp, &path).map_err(|e| werr(&e))
    })();
    // A failed write (a full disk) leaves no temporary file behind.
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}
