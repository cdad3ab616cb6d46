//! A dataset: a folder of MCAP shards and a `manifest.json` that records, for every shard,
//! how many episodes and transitions it holds. The manifest is what lets the loader say
//! exactly how much a damaged shard lost, and lets a killed generator resume.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use super::episode::{Episode, StepLayout};
use super::store::{StoreError, read_episodes};
use crate::rng;

/// File name of a dataset's manifest, in the dataset folder.
pub const MANIFEST: &str = "manifest.json";
pub const FORMAT: &str = "simpl-dataset/1";

/// One shard as the manifest records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardInfo {
    /// The shard's file name, relative to the dataset folder (`shard-00000.mcap`).
    pub file: String,
    /// Episodes the shard holds.
    pub episodes: usize,
    /// Transitions (steps) over those episodes.
    pub transitions: usize,
    /// Generator episode indices covered by the shard (dropped episodes included).
    pub first_index: u64,
    /// One past the last generator episode index the shard covers.
    pub end_index: u64,
}

/// A dataset's `manifest.json`: what made it, its step layout and its shards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The manifest format tag (`simpl-dataset/1`); any other is refused.
    pub format: String,
    /// The environment family the episodes are from (`maze`, `kitchen`).
    pub env: String,
    /// The episode source that made them (`waypoint-expert`, `ik-teleop`).
    pub generator: String,
    /// The generator's resolved config; a resumed run must match it.
    pub config: serde_json::Value,
    /// The crate version that wrote the dataset.
    pub crate_version: String,
    /// The per-step array sizes every shard shares.
    pub layout: StepLayout,
    /// A digest of the physics the episodes come from (`env::physics_digest`); absent in
    /// datasets written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics: Option<String>,
    /// The shards, in episode-index order.
    pub shards: Vec<ShardInfo>,
    /// False while the generator is still adding shards.
    pub complete: bool,
}

impl Manifest {
    /// Episodes over every shard.
    pub fn episodes(&self) -> usize {
        self.shards
            .iter()
            .fold(0, |n, s| n.saturating_add(s.episodes))
    }
    /// Transitions over every shard.
    pub fn transitions(&self) -> usize {
        self.shards
            .iter()
            .fold(0, |n, s| n.saturating_add(s.transitions))
    }

    /// Reads `dir`'s manifest; an unreadable file, bad JSON or another format is an error.
    pub fn load(dir: &Path) -> Result<Self, DataError> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path).map_err(|source| DataError::Io {
            path: path.clone(),
            source,
        })?;
        let manifest: Manifest = serde_json::from_str(&text).map_err(|e| DataError::Manifest {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        if manifest.format != FORMAT {
            return Err(DataError::Manifest {
                path,
                reason: format!("format {:?}, expected {FORMAT:?}", manifest.format),
            });
        }
        manifest.check_shards(&path)?;
        Ok(manifest)
    }

    /// The shard list's own consistency: plain file names inside the folder, each listed once,
    /// index ranges that follow each other, and counts that fit them.
    fn check_shards(&self, path: &Path) -> Result<(), DataError> {
        let bad = |reason: String| DataError::Manifest {
            path: path.to_path_buf(),
            reason,
        };
        let mut seen = std::collections::BTreeSet::new();
        let mut next = 0u64;
        for (i, s) in self.shards.iter().enumerate() {
            let plain = !s.file.is_empty()
                && !s.file.contains(['/', '\\'])
                && s.file != "."
                && s.file != "..";
            if !plain {
                return Err(bad(format!(
                    "shard {i} ({:?}) is not a file name inside the dataset folder",
                    s.file
                )));
            }
            if !seen.insert(&s.file) {
                return Err(bad(format!("shard {:?} is listed twice", s.file)));
            }
            if s.first_index != next || s.end_index < s.first_index {
                return Err(bad(format!(
                    "shard {:?} covers indices {}..{}, expected to start at {next}",
                    s.file, s.first_index, s.end_index
                )));
            }
            if s.episodes as u64 > s.end_index - s.first_index || s.transitions < s.episodes {
                return Err(bad(format!(
                    "shard {:?} claims {} episodes and {} transitions from {} indices",
                    s.file,
                    s.episodes,
                    s.transitions,
                    s.end_index - s.first_index
                )));
            }
            next = s.end_index;
        }
        Ok(())
    }

    /// Writes atomically (temporary file, then rename), so a kill never leaves half a manifest.
    pub fn save(&self, dir: &Path) -> Result<(), DataError> {
        let path = dir.join(MANIFEST);
        let tmp = dir.join(format!("{MANIFEST}.tmp"));
        let text = serde_json::to_string_pretty(self).expect("manifest serialises");
        std::fs::write(&tmp, text).map_err(|source| DataError::Write {
            path: tmp.clone(),
            source,
        })?;
        std::fs::rename(&tmp, &path).map_err(|source| DataError::Write { path, source })
    }
}

/// Why a dataset could not be loaded or saved.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// A file of the dataset could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A file or the folder of the dataset could not be written or created.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The manifest is not valid JSON of the expected format.
    #[error("dataset manifest {path} is invalid: {reason}")]
    Manifest {
        /// The manifest file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A shard could not be read as an episode file.
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(
        "dataset {dir} is damaged: {} — {recovered} of {expected} episodes readable, {lost} lost (`simpl data info --partial` lists the damage, `simpl data export --partial` exports the rest; `Dataset::load_partial` in the library)",
        damage.iter().map(|d| d.to_string()).collect::<Vec<_>>().join("; ")
    )]
    /// Shards are damaged or short; `Dataset::load_partial` still loads what is readable.
    Damaged {
        /// The dataset folder.
        dir: PathBuf,
        /// What went wrong, per damaged shard.
        damage: Vec<Damage>,
        /// Episodes still readable.
        recovered: usize,
        /// Episodes lost.
        lost: usize,
        /// Episodes the manifest promises.
        expected: usize,
    },
    #[error(
        "dataset {dir} is incomplete ({episodes} episodes so far): its generator has not finished; rerun it to resume"
    )]
    /// The manifest is not marked complete: its generator is still running or was killed.
    Incomplete {
        /// The dataset folder.
        dir: PathBuf,
        /// Episodes written so far.
        episodes: usize,
    },
    /// The shards disagree with the manifest (a different step layout).
    #[error("dataset {dir}: {reason}")]
    Invalid {
        /// The dataset folder.
        dir: PathBuf,
        /// What disagrees.
        reason: String,
    },
}

/// What went wrong in one shard.
#[derive(Debug, Clone, PartialEq)]
pub struct Damage {
    /// The shard file.
    pub file: PathBuf,
    /// What was wrong: the I/O error, the reader's damage report, or a count mismatch.
    pub reason: String,
    /// Episodes recovered from the shard.
    pub recovered: usize,
    /// Episodes the manifest says it holds.
    pub expected: usize,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} ({} of {} episodes recovered)",
            self.file.display(),
            self.reason,
            self.recovered,
            self.expected
        )
    }
}

/// The first of the shard's `env`, `generator` and `config` records that differs from the
/// manifest's, with the manifest's value.
fn contradiction(
    manifest: &Manifest,
    shard: &BTreeMap<String, String>,
) -> Option<(&'static str, String)> {
    let config = manifest.config.to_string();
    [
        ("env", &manifest.env),
        ("generator", &manifest.generator),
        ("config", &config),
    ]
    .into_iter()
    .find(|&(key, ours)| {
        shard.get(key).is_some_and(|v| match key {
            // JSON compared as values, not as text.
            "config" => {
                serde_json::from_str::<serde_json::Value>(v).ok().as_ref() != Some(&manifest.config)
            }
            _ => v != ours,
        })
    })
    .map(|(key, ours)| (key, ours.clone()))
}

/// A shard file (`*.mcap`, not a temporary `*.mcap.tmp`) in `dir` that the manifest does not
/// list: a complete dataset has none, so one means the manifest lost an entry.
fn unlisted_shard(dir: &Path, manifest: &Manifest) -> Option<String> {
    let listed: std::collections::BTreeSet<&str> =
        manifest.shards.iter().map(|s| s.file.as_str()).collect();
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".mcap") && !listed.contains(n.as_str()))
        .collect();
    names.sort();
    names.into_iter().next()
}

/// A loaded dataset.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// The folder it was loaded from.
    pub dir: PathBuf,
    /// Its manifest.
    pub manifest: Manifest,
    /// Every readable episode, in shard order.
    pub episodes: Vec<Episode>,
}

impl Dataset {
    /// Loads every shard; any damage is an error that says what was lost.
    pub fn load(dir: &Path) -> Result<Self, DataError> {
        let (dataset, damage) = Self::load_partial(dir)?;
        if damage.is_empty() {
            return Ok(dataset);
        }
        let expected = dataset.manifest.episodes();
        Err(DataError::Damaged {
            dir: dir.to_path_buf(),
            recovered: dataset.episodes.len(),
            // A shard holding more than the manifest says loses none, but is damage too.
            lost: expected.saturating_sub(dataset.episodes.len()),
            expected,
            damage,
        })
    }

    /// Loads what is readable and lists the damage, for a caller that accepts a partial
    /// dataset explicitly.
    pub fn load_partial(dir: &Path) -> Result<(Self, Vec<Damage>), DataError> {
        let manifest = Manifest::load(dir)?;
        if !manifest.complete {
            return Err(DataError::Incomplete {
                dir: dir.to_path_buf(),
                episodes: manifest.episodes(),
            });
        }
        if let Some(unlisted) = unlisted_shard(dir, &manifest) {
            return Err(DataError::Invalid {
                dir: dir.to_path_buf(),
                reason: format!(
                    "{unlisted} is in the folder but not in the complete manifest (was the manifest edited or replaced?)"
                ),
            });
        }
        // No capacity from the manifest's counts: they are checked against the shards below.
        let mut episodes = Vec::new();
        let mut damage = Vec::new();
        for shard in &manifest.shards {
            let path = dir.join(&shard.file);
            let contents = match read_episodes(&path) {
                Ok(c) => c,
                Err(StoreError::Io { path, source }) => {
                    damage.push(Damage {
                        file: path,
                        reason: source.to_string(),
                        recovered: 0,
                        expected: shard.episodes,
                    });
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            if contents.layout != manifest.layout {
                return Err(DataError::Invalid {
                    dir: dir.to_path_buf(),
                    reason: format!(
                        "{} has layout {:?}, the manifest {:?}",
                        path.display(),
                        contents.layout,
                        manifest.layout
                    ),
                });
            }
            // A shard records what wrote it; the manifest must say the same.
            if contents.damage.is_none()
                && let Some((key, ours)) = contradiction(&manifest, &contents.dataset)
            {
                return Err(DataError::Invalid {
                    dir: dir.to_path_buf(),
                    reason: format!(
                        "{} was written with {key} {}, the manifest says {ours}",
                        path.display(),
                        contents.dataset[key],
                    ),
                });
            }
            let n = contents.episodes.len();
            let steps: usize = contents.episodes.iter().map(Episode::len).sum();
            let reason = match contents.damage {
                Some(reason) => Some(reason),
                None if n != shard.episodes => Some(format!(
                    "holds {n} episodes, the manifest says {}",
                    shard.episodes
                )),
                None if steps != shard.transitions => Some(format!(
                    "holds {steps} transitions, the manifest says {}",
                    shard.transitions
                )),
                None => None,
            };
            if let Some(reason) = reason {
                damage.push(Damage {
                    file: path,
                    reason,
                    recovered: n.min(shard.episodes),
                    expected: shard.episodes,
                });
            }
            episodes.extend(contents.episodes);
        }
        Ok((
            Dataset {
                dir: dir.to_path_buf(),
                manifest,
                episodes,
            },
            damage,
        ))
    }

    /// Transitions over the loaded episodes.
    pub fn transitions(&self) -> usize {
        self.episodes.iter().map(Episode::len).sum()
    }

    /// Splits episodes (not windows) into train and validation sets, by a seeded shuffle.
    pub fn split(&self, validation_fraction: f64, seed: u64) -> (Vec<&Episode>, Vec<&Episode>) {
        let mut order: Vec<usize> = (0..self.episodes.len()).collect();
        order.shuffle(&mut rng::stream(seed, "dataset-split", 0));
        let n_val =
            ((self.episodes.len() as f64) * validation_fraction.clamp(0.0, 1.0)).round() as usize;
        let (val, train) = order.split_at(n_val.min(order.len()));
        let pick = |ix: &[usize]| {
            let mut v: Vec<usize> = ix.to_vec();
            v.sort_unstable();
            v.into_iter().map(|i| &self.episodes[i]).collect()
        };
        (pick(train), pick(val))
    }
}
