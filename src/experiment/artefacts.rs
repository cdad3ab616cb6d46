//! The trained artefacts beside a committed report, so a user can start from them instead of
//! training: a report directory's `artefacts/` holds the phase-1 skill model
//! (`skills.safetensors`), the meta-trained networks (`meta.safetensors`, when the preset has
//! a meta stage) and the resolved preset that made them (`preset.toml`), with `manifest.json`
//! giving each file's size and sha256, checked whenever the artefacts are opened.
//!
//! [`publish`] makes a report directory from a finished run directory: the report, its tables,
//! figures and stage timings, each target run's metrics and config, and the artefacts; never
//! the checkpoints (replay buffers, optimiser moments), which are for resuming, not for using.
//! [`TrainedArtefacts::open`] reads either kind of directory: a report's artefacts (checked
//! against the manifest) or a run directory's own files (nothing to check them against).

use std::fs;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::preset::{Preset, PresetError};
use super::target::Artefacts;
use crate::resumable::git_revision;

/// The folder of a report directory that holds its artefacts.
pub const ARTEFACTS_DIR: &str = "artefacts";
/// The manifest's name inside [`ARTEFACTS_DIR`].
pub const MANIFEST: &str = "manifest.json";
const SKILLS: &str = "skills.safetensors";
const META: &str = "meta.safetensors";
const PRESET: &str = "preset.toml";

/// Why artefacts could not be published or opened.
#[derive(Debug, thiserror::Error)]
pub enum ArtefactError {
    /// The directory is neither a report directory (`artefacts/manifest.json`) nor a run
    /// directory (`skills/skills.safetensors`).
    #[error(
        "{dir}: no trained artefacts here: a report directory has {ARTEFACTS_DIR}/{MANIFEST}, a run directory skills/{SKILLS}"
    )]
    NotASource {
        /// The directory given.
        dir: PathBuf,
    },
    /// A file the manifest lists, or the command needs, is not there.
    #[error("{path}: missing ({what})")]
    Missing {
        /// The file that should be there.
        path: PathBuf,
        /// What it is and why it is needed.
        what: String,
    },
    /// A file's content is not the one the manifest was written for.
    #[error(
        "{path}: sha256 {found} does not match the manifest's {expected} ({bytes} bytes, manifest {expected_bytes}): the file was changed after it was published"
    )]
    Tampered {
        /// The file.
        path: PathBuf,
        /// The manifest's sha256.
        expected: String,
        /// The file's sha256.
        found: String,
        /// The manifest's size in bytes.
        expected_bytes: u64,
        /// The file's size in bytes.
        bytes: u64,
    },
    /// The manifest cannot be parsed.
    #[error("{path}: not a manifest of artefacts: {source}")]
    Manifest {
        /// The manifest.
        path: PathBuf,
        /// The parse error.
        #[source]
        source: serde_json::Error,
    },
    /// The preset that made the artefacts cannot be loaded.
    #[error(transparent)]
    Preset(#[from] PresetError),
    /// A file cannot be read, copied or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
}

/// One published file: its name in [`ARTEFACTS_DIR`], size and sha256.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestFile {
    /// File name inside the artefacts folder.
    pub name: String,
    /// Size in bytes.
    pub bytes: u64,
    /// sha256 of the content, lowercase hex.
    pub sha256: String,
}

/// `artefacts/manifest.json`: which run made the artefacts, and their checksums.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The preset's name.
    pub preset: String,
    /// The run directory they were published from.
    pub run: String,
    /// The git revision of the code that published them (the code that trained them is in
    /// each stage's `config.toml`).
    pub git_revision: String,
    /// The files, skills first.
    pub files: Vec<ManifestFile>,
}

/// What [`publish`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Published {
    /// The manifest written.
    pub manifest: Manifest,
    /// Report files copied beside the artefacts (tables, figures, timings, configs).
    pub report_files: usize,
    /// Their bytes.
    pub report_bytes: u64,
}

/// The sha256 of a file, lowercase hex, and its size.
pub fn sha256_file(path: &Path) -> Result<(String, u64), ArtefactError> {
    crate::files::sha256(path).map_err(|source| ArtefactError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ArtefactError + '_ {
    move |source| ArtefactError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Whether a run directory's file belongs in its report: text, tables and figures, never the
/// checkpoints or the networks outside `artefacts/`; of each target run only its metrics and
/// config.
fn is_report_file(relative: &Path) -> bool {
    let parts: Vec<&str> = relative.iter().filter_map(|p| p.to_str()).collect();
    if parts.contains(&"checkpoints") {
        return false;
    }
    let name = parts.last().copied().unwrap_or_default();
    // `targets/<method>-task<T>-seed<S>/…`; `targets/<method>/` holds the stage's timing.
    let target_run = parts.len() == 3 && parts[0] == "targets" && parts[1].contains("-task");
    if target_run {
        return name == "metrics.csv" || name == "config.toml";
    }
    ["md", "csv", "json", "png", "toml"]
        .iter()
        .any(|ext| name.ends_with(&format!(".{ext}")))
}

fn copy_report_files(
    run: &Path,
    report: &Path,
    relative: &Path,
    count: &mut (usize, u64),
) -> Result<(), ArtefactError> {
    let here = run.join(relative);
    let mut entries: Vec<_> = fs::read_dir(&here)
        .map_err(io(&here))?
        .collect::<Result<_, _>>()
        .map_err(io(&here))?;
    entries.sort_by_key(|e| e.file_name());
    for entry in entries {
        let rel = relative.join(entry.file_name());
        let kind = entry.file_type().map_err(io(&entry.path()))?;
        if kind.is_dir() {
            if rel != Path::new(ARTEFACTS_DIR) {
                copy_report_files(run, report, &rel, count)?;
            }
        } else if kind.is_file() && is_report_file(&rel) {
            let to = report.join(&rel);
            if let Some(parent) = to.parent() {
                crate::files::create_dir_all(parent).map_err(io(parent))?;
            }
            count.0 += 1;
            count.1 += fs::copy(entry.path(), &to).map_err(io(&to))?;
        }
    }
    Ok(())
}

/// Copies the report of the finished run in `run` into `report` and puts its trained
/// artefacts into `report/artefacts/` with their manifest. Files already in `report` are
/// replaced, others left as they are.
pub fn publish(run: &Path, report: &Path) -> Result<Published, ArtefactError> {
    let config = run.join("config.toml");
    let preset = Preset::load(&config.display().to_string())?;
    let skills = run.join("skills").join(SKILLS);
    if !skills.is_file() {
        return Err(ArtefactError::Missing {
            path: skills,
            what: "the phase-1 skill model: the run has not finished its skills stage".into(),
        });
    }
    let meta = run.join("meta").join(META);
    let has_meta = preset.stages.contains(&super::preset::Stage::Meta);
    if has_meta && !meta.is_file() {
        return Err(ArtefactError::Missing {
            path: meta,
            what: "the meta-trained networks: the run has not finished its meta stage".into(),
        });
    }
    let mut count = (0, 0);
    copy_report_files(run, report, Path::new(""), &mut count)?;
    let dir = report.join(ARTEFACTS_DIR);
    crate::files::create_dir_all(&dir).map_err(io(&dir))?;
    let mut sources = vec![(SKILLS, skills)];
    if has_meta {
        sources.push((META, meta));
    }
    sources.push((PRESET, config));
    let mut files = Vec::new();
    for (name, from) in sources {
        let to = dir.join(name);
        fs::copy(&from, &to).map_err(io(&to))?;
        let (sha256, bytes) = sha256_file(&to)?;
        files.push(ManifestFile {
            name: name.into(),
            bytes,
            sha256,
        });
    }
    let manifest = Manifest {
        preset: preset.name.clone(),
        run: run.display().to_string(),
        git_revision: git_revision(),
        files,
    };
    let path = dir.join(MANIFEST);
    let text = serde_json::to_string_pretty(&manifest).expect("a manifest serialises");
    fs::write(&path, text + "\n").map_err(io(&path))?;
    Ok(Published {
        manifest,
        report_files: count.0,
        report_bytes: count.1,
    })
}

/// Trained artefacts to start from: a report directory's (checked against its manifest) or a
/// run directory's.
#[derive(Debug, Clone)]
pub struct TrainedArtefacts {
    dir: PathBuf,
    skills: PathBuf,
    meta: Option<PathBuf>,
    preset: PathBuf,
    manifest: Option<Manifest>,
}

impl TrainedArtefacts {
    /// Opens `dir`: with `artefacts/manifest.json`, every listed file must be there with the
    /// listed size and sha256; otherwise `dir` must be a run directory with its skills.
    pub fn open(dir: &Path) -> Result<Self, ArtefactError> {
        let artefacts = dir.join(ARTEFACTS_DIR);
        let manifest_path = artefacts.join(MANIFEST);
        if manifest_path.is_file() {
            let text = fs::read_to_string(&manifest_path).map_err(io(&manifest_path))?;
            let manifest: Manifest =
                serde_json::from_str(&text).map_err(|source| ArtefactError::Manifest {
                    path: manifest_path.clone(),
                    source,
                })?;
            for f in &manifest.files {
                let path = artefacts.join(&f.name);
                if !path.is_file() {
                    return Err(ArtefactError::Missing {
                        path,
                        what: format!("listed in {}", manifest_path.display()),
                    });
                }
                let (found, bytes) = sha256_file(&path)?;
                if found != f.sha256 {
                    return Err(ArtefactError::Tampered {
                        path,
                        expected: f.sha256.clone(),
                        found,
                        expected_bytes: f.bytes,
                        bytes,
                    });
                }
            }
            let listed = |name: &str| {
                manifest
                    .files
                    .iter()
                    .any(|f| f.name == name)
                    .then(|| artefacts.join(name))
            };
            let required = |name: &str, what: &str| {
                listed(name).ok_or_else(|| ArtefactError::Missing {
                    path: artefacts.join(name),
                    what: format!("{what}; {} does not list it", manifest_path.display()),
                })
            };
            return Ok(TrainedArtefacts {
                dir: dir.to_path_buf(),
                skills: required(SKILLS, "the phase-1 skill model")?,
                meta: listed(META),
                preset: required(PRESET, "the preset that made the artefacts")?,
                manifest: Some(manifest),
            });
        }
        let skills = dir.join("skills").join(SKILLS);
        if !skills.is_file() {
            return Err(ArtefactError::NotASource {
                dir: dir.to_path_buf(),
            });
        }
        let meta = dir.join("meta").join(META);
        Ok(TrainedArtefacts {
            dir: dir.to_path_buf(),
            skills,
            meta: meta.is_file().then_some(meta),
            preset: dir.join("config.toml"),
            manifest: None,
        })
    }

    /// The directory they were opened from.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The manifest they were checked against (None for a run directory).
    pub fn manifest(&self) -> Option<&Manifest> {
        self.manifest.as_ref()
    }

    /// The phase-1 skill model.
    pub fn skills(&self) -> &Path {
        &self.skills
    }

    /// The meta-trained networks, which SiMPL needs.
    pub fn meta(&self) -> Result<&Path, ArtefactError> {
        self.meta.as_deref().ok_or_else(|| ArtefactError::Missing {
            path: match &self.manifest {
                Some(_) => self.dir.join(ARTEFACTS_DIR).join(META),
                None => self.dir.join("meta").join(META),
            },
            what: "the meta-trained networks SiMPL needs: the run had no finished meta stage"
                .into(),
        })
    }

    /// The preset that made them.
    pub fn preset(&self) -> Result<Preset, ArtefactError> {
        if !self.preset.is_file() {
            return Err(ArtefactError::Missing {
                path: self.preset.clone(),
                what: "the preset that made the artefacts".into(),
            });
        }
        Ok(Preset::load(&self.preset.display().to_string())?)
    }

    /// As a target run takes them: the skills, and the meta-trained networks when there are.
    pub fn for_target(&self) -> Artefacts<'_> {
        Artefacts {
            skills: Some(&self.skills),
            meta: self.meta.as_deref(),
            ..Artefacts::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_report_keeps_tables_figures_and_configs_but_no_checkpoints() {
        for (path, kept) in [
            ("report.md", true),
            ("config.toml", true),
            ("meta/metrics.csv", true),
            ("meta/success.png", true),
            ("meta/success.svg", false),
            ("meta/meta.safetensors", false),
            ("skills/checkpoints/latest.safetensors", false),
            ("skills/eval/visits-prior.png", true),
            ("targets/curves.png", true),
            ("targets/simpl/timing.json", true),
            ("targets/simpl-task0-seed0/metrics.csv", true),
            ("targets/simpl-task0-seed0/config.toml", true),
            ("targets/simpl-task0-seed0/success.png", false),
        ] {
            assert_eq!(is_report_file(Path::new(path)), kept, "{path}");
        }
    }

    #[test]
    fn the_sha256_of_a_file_is_the_standard_one() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("abc");
        fs::write(&path, "abc").unwrap();
        let (hex, bytes) = sha256_file(&path).unwrap();
        assert_eq!(bytes, 3);
        assert_eq!(
            hex,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn a_directory_without_artefacts_is_refused_with_what_it_lacks() {
        let dir = tempfile::tempdir().unwrap();
        let e = TrainedArtefacts::open(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains(&dir.path().display().to_string()) && e.contains(MANIFEST),
            "{e}"
        );
    }
}
