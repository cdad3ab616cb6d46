//! One resumable-run skeleton for the three training phases: skills, meta-training and the
//! target-task runs.
//!
//! A run directory holds `config.toml` (what ran: the stage's kind, seed, git revision and
//! config, rewritten at every start the checkpoint accepts), `checkpoints/latest.safetensors` (the state, and in its
//! metadata the kind, fingerprint, seed and every row logged so far) and `metrics.csv` (those
//! rows as a table). One rule for every stage:
//!
//! - A checkpoint resumes under any config with the same **fingerprint**: the config without
//!   its length (steps, epochs, episodes) and without thread counts that do not change results.
//!   A finished run can be extended, and a run stopped early resumes exactly.
//! - **Rows live in the checkpoint**, written in one atomic rename with the state they describe,
//!   so a kill between two checkpoints never leaves rows and state disagreeing. `metrics.csv` is
//!   an output for people and tools; a resumed run never reads it.
//! - The **numerics** label (`crate::numerics`) is recorded beside the git revision; resuming
//!   under another one warns, since the rest of the run then differs from one run through.
//! - A finished run's checkpoint can be **sealed** (`seal`): its metadata and rows without
//!   tensors, read back as the finished run and refused as the start of a longer one.
#![warn(missing_docs)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;
use tch::Tensor;

use crate::nn::checkpoint::{StateError, load_tensors, save_tensors};
use crate::table::write_csv;

mod error;
mod seal;
pub use error::ResumeError;
pub use seal::{SEALED, Sealing, seal_checkpoint};

/// A stage's config, as the skeleton needs it.
pub trait RunConfig: Serialize + DeserializeOwned {
    /// The checkpoint's `kind` tag, e.g. `simpl-meta-training/1`.
    const KIND: &'static str;

    /// The config without the fields a resumed run may change (its length; thread counts that
    /// leave results bit-identical).
    fn fingerprint(&self) -> String;

    /// A stored fingerprint as this version writes it, if the config type canonicalises (so a
    /// checkpoint written before a field was left out of the fingerprint still resumes).
    fn canonical(stored: &str) -> Option<String> {
        let _ = stored;
        None
    }
}

/// A run directory that can be resumed.
#[derive(Debug)]
pub struct Resumable {
    dir: PathBuf,
    kind: &'static str,
    fingerprint: String,
    seed: u64,
    /// `config.toml`'s text, written once the checkpoint (if any) has accepted this run.
    config_toml: String,
}

/// What a checkpoint gives back.
pub struct Restored<R> {
    /// The named tensors (on the CPU).
    pub tensors: BTreeMap<String, Tensor>,
    /// The metadata map (the stage's own entries and the skeleton's).
    pub meta: BTreeMap<String, String>,
    /// The rows logged before the checkpoint; `None` for a checkpoint written before rows were
    /// kept in checkpoints.
    pub rows: Option<Vec<R>>,
}

/// The config and seed a run directory's `config.toml` records, for reading the run it
/// describes; a file of another kind of run is an error naming the kind.
pub fn read_run_config<C: RunConfig>(dir: &Path) -> Result<(C, u64), ResumeError> {
    #[derive(serde::Deserialize)]
    struct Recorded<C> {
        seed: toml::Value,
        config: C,
    }
    let path = dir.join("config.toml");
    let not_a_run = |message: String| ResumeError::NotARun {
        path: path.clone(),
        message,
    };
    let text = std::fs::read_to_string(&path)
        .map_err(|e| not_a_run(format!("{e}: is {} a run directory?", dir.display())))?;
    let kind: String = toml::from_str::<toml::Table>(&text)
        .map_err(|e| not_a_run(e.to_string()))?
        .get("kind")
        .and_then(|k| k.as_str().map(str::to_string))
        .unwrap_or_default();
    if !kind_matches(&kind, C::KIND) {
        return Err(not_a_run(format!(
            "a run of kind {kind:?}, not {:?}",
            C::KIND
        )));
    }
    let recorded: Recorded<C> = toml::from_str(&text).map_err(|e| not_a_run(e.to_string()))?;
    let seed = match &recorded.seed {
        toml::Value::Integer(i) => u64::try_from(*i).ok(),
        toml::Value::String(s) => s.parse().ok(),
        _ => None,
    }
    .ok_or_else(|| not_a_run(format!("seed {} is not a u64", recorded.seed)))?;
    Ok((recorded.config, seed))
}

/// The content of `config.toml`.
#[derive(Serialize)]
struct ConfigFile<'c, C> {
    kind: &'static str,
    /// An integer, or a string for a seed above TOML's 2⁶³ − 1.
    seed: toml::Value,
    git_revision: String,
    simpl_version: &'static str,
    /// The networks' code paths (`crate::numerics`): runs compute alike only under one label.
    numerics: String,
    config: &'c C,
}

impl Resumable {
    /// Creates `dir` and `dir/checkpoints`; [`Resumable::restore`] then checks the checkpoint
    /// and writes `config.toml`.
    pub fn open<C: RunConfig>(dir: &Path, config: &C, seed: u64) -> Result<Self, ResumeError> {
        let checkpoints = dir.join("checkpoints");
        crate::files::create_dir_all(&checkpoints).map_err(|source| ResumeError::Io {
            path: checkpoints,
            source,
        })?;
        Self::reader(dir, config, seed)
    }

    /// The run in `dir` for reading ([`Resumable::peek`]): nothing is created or written.
    pub fn reader<C: RunConfig>(dir: &Path, config: &C, seed: u64) -> Result<Self, ResumeError> {
        let file = ConfigFile {
            kind: C::KIND,
            seed: i64::try_from(seed)
                .map_or_else(|_| toml::Value::from(seed.to_string()), toml::Value::from),
            git_revision: git_revision(),
            simpl_version: env!("CARGO_PKG_VERSION"),
            numerics: crate::numerics::label(),
            config,
        };
        let config_toml = toml::to_string_pretty(&file).map_err(|source| ResumeError::Config {
            path: dir.join("config.toml"),
            source,
        })?;
        Ok(Self {
            dir: dir.to_path_buf(),
            kind: C::KIND,
            fingerprint: config.fingerprint(),
            seed,
            config_toml,
        })
    }

    /// The run directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// `checkpoints/latest.safetensors`.
    pub fn checkpoint_path(&self) -> PathBuf {
        self.dir.join("checkpoints").join("latest.safetensors")
    }

    /// The checkpoint's state, or `None` for a fresh directory; then writes `config.toml`. A
    /// checkpoint of another kind, config fingerprint or seed is refused, and `config.toml`
    /// keeps describing the run that wrote it.
    pub fn restore<C: RunConfig, R: DeserializeOwned>(
        &self,
    ) -> Result<Option<Restored<R>>, ResumeError> {
        let restored = self.read_checkpoint::<C, R>()?;
        // A sealed run is read back, not run: its config.toml keeps describing the run (binary,
        // numerics, length) that computed it.
        if !restored.as_ref().is_some_and(Restored::is_sealed) {
            let path = self.dir.join("config.toml");
            std::fs::write(&path, &self.config_toml)
                .map_err(|source| ResumeError::Io { path, source })?;
        }
        Ok(restored)
    }

    /// The checkpoint's state, or `None` for a run without one, leaving the directory as it
    /// is (for reading a run, not resuming it).
    pub fn peek<C: RunConfig, R: DeserializeOwned>(
        &self,
    ) -> Result<Option<Restored<R>>, ResumeError> {
        self.read_checkpoint::<C, R>()
    }

    fn read_checkpoint<C: RunConfig, R: DeserializeOwned>(
        &self,
    ) -> Result<Option<Restored<R>>, ResumeError> {
        let path = self.checkpoint_path();
        if !path.exists() {
            return Ok(None);
        }
        let (tensors, meta) = load_tensors(&path)?;
        let mismatch = |what| ResumeError::Mismatch {
            path: path.clone(),
            what,
        };
        // Checkpoints of meta-training and target runs written before kinds existed have none.
        if meta
            .get("kind")
            .is_some_and(|k| !kind_matches(k, self.kind))
        {
            return Err(mismatch("kind"));
        }
        // Checkpoints written before fingerprints existed hold the whole config.
        let stored = meta.get("fingerprint").cloned().or_else(|| {
            meta.get("config")
                .and_then(|j| serde_json::from_str::<C>(j).ok())
                .map(|c| c.fingerprint())
        });
        let same = stored.as_deref().is_some_and(|s| {
            s == self.fingerprint || C::canonical(s).is_some_and(|c| c == self.fingerprint)
        });
        if !same {
            return Err(mismatch("config"));
        }
        if meta
            .get("seed")
            .is_some_and(|s| *s != self.seed.to_string())
        {
            return Err(mismatch("seed"));
        }
        if meta.get(SEALED).is_none_or(|v| v != "true") {
            crate::numerics::warn_if_written_under_another(&path, meta.get("numerics"));
        }
        let rows = if meta.contains_key("rows") {
            Some(StateError::json(&meta, "rows").map_err(|source| self.corrupt(source))?)
        } else {
            None
        };
        Ok(Some(Restored {
            tensors,
            meta,
            rows,
        }))
    }

    /// Writes the checkpoint: `tensors`, the stage's `meta` entries, and the skeleton's
    /// (kind, fingerprint, seed, git revision and `rows`).
    pub fn save<R: Serialize>(
        &self,
        tensors: &[(String, Tensor)],
        mut meta: BTreeMap<String, String>,
        rows: &[R],
    ) -> Result<(), ResumeError> {
        meta.insert("kind".into(), self.kind.into());
        meta.insert("fingerprint".into(), self.fingerprint.clone());
        meta.insert("seed".into(), self.seed.to_string());
        meta.insert("git_revision".into(), git_revision());
        meta.insert("numerics".into(), crate::numerics::label());
        meta.insert(
            "rows".into(),
            serde_json::to_string(rows).expect("rows serialise"),
        );
        save_tensors(&self.checkpoint_path(), tensors, &meta)?;
        Ok(())
    }

    /// Writes `metrics.csv` from `rows`.
    pub fn write_metrics<R: Serialize + Default>(&self, rows: &[R]) -> Result<(), ResumeError> {
        write_csv(&self.dir.join("metrics.csv"), rows)?;
        Ok(())
    }

    /// The error for a state that does not fit, naming the checkpoint.
    pub fn corrupt(&self, source: StateError) -> ResumeError {
        ResumeError::Corrupt {
            path: self.checkpoint_path(),
            source,
        }
    }
}

/// The kind tags phase-1 checkpoints carried before the skeleton are still skills checkpoints.
fn kind_matches(stored: &str, kind: &str) -> bool {
    stored == kind || (kind == SKILLS_KIND && stored == "simpl-skill-checkpoint/1")
}

/// The kind tag of phase-1 (skill model) runs.
pub const SKILLS_KIND: &str = "simpl-skill-training/1";

/// The git revision the binary was built from (`build.rs`), `-dirty` when its sources had
/// uncommitted changes, or `unknown` outside a checkout.
pub fn git_revision() -> String {
    env!("SIMPL_GIT_REVISION").to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Serialize, Deserialize, Clone)]
    struct Toy {
        steps: usize,
        lr: f64,
    }

    impl RunConfig for Toy {
        const KIND: &'static str = "toy/1";
        fn fingerprint(&self) -> String {
            serde_json::to_string(&Toy {
                steps: 0,
                ..self.clone()
            })
            .unwrap()
        }
    }

    #[derive(Serialize, Deserialize, Default, Debug, PartialEq)]
    struct Row {
        step: usize,
        loss: f64,
    }

    #[test]
    fn a_checkpoint_resumes_under_a_longer_run_and_refuses_another_config_or_seed() {
        let dir = tempfile::tempdir().unwrap();
        let config = Toy {
            steps: 10,
            lr: 1e-3,
        };
        let run = Resumable::open(dir.path(), &config, 7).unwrap();
        assert!(run.restore::<Toy, Row>().unwrap().is_none());
        let toml = std::fs::read_to_string(dir.path().join("config.toml")).unwrap();
        assert!(toml.contains("git_revision = "), "{toml}");
        assert!(
            toml.contains(&format!("numerics = \"{}\"", crate::numerics::label())),
            "{toml}"
        );
        assert!(
            toml.contains("kind = \"toy/1\"") && toml.contains("seed = 7"),
            "{toml}"
        );
        assert!(
            toml.contains("[config]") && toml.contains("lr = 0.001"),
            "{toml}"
        );

        let rows = vec![
            Row { step: 1, loss: 0.5 },
            Row {
                step: 2,
                loss: 0.25,
            },
        ];
        let w = Tensor::from_slice(&[1.0f32, 2.0]);
        run.save(&[("w".into(), w)], BTreeMap::new(), &rows)
            .unwrap();
        run.write_metrics(&rows).unwrap();
        let csv = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
        assert_eq!(csv, "step,loss\n1,0.5\n2,0.25\n");

        let longer = Resumable::open(
            dir.path(),
            &Toy {
                steps: 20,
                ..config.clone()
            },
            7,
        )
        .unwrap();
        let r = longer.restore::<Toy, Row>().unwrap().unwrap();
        assert_eq!(r.rows.unwrap(), rows);
        assert_eq!(r.tensors["w"].size(), vec![2]);
        assert_eq!(r.meta["kind"], "toy/1");

        let other_lr = Resumable::open(
            dir.path(),
            &Toy {
                lr: 1e-2,
                ..config.clone()
            },
            7,
        )
        .unwrap();
        let e = other_lr.restore::<Toy, Row>().err().unwrap();
        assert!(
            matches!(e, ResumeError::Mismatch { what: "config", .. }),
            "{e}"
        );
        // A refused run leaves the config of the run that wrote the checkpoint.
        let kept = std::fs::read_to_string(dir.path().join("config.toml")).unwrap();
        assert!(
            kept.contains("lr = 0.001") && kept.contains("steps = 20"),
            "{kept}"
        );
        let other_seed = Resumable::open(dir.path(), &config, 8).unwrap();
        let e = other_seed.restore::<Toy, Row>().err().unwrap();
        assert!(e.to_string().contains("another seed"), "{e}");
    }

    #[test]
    fn a_seed_toml_cannot_hold_as_an_integer_is_written_as_a_string() {
        let dir = tempfile::tempdir().unwrap();
        let run = Resumable::open(dir.path(), &Toy { steps: 1, lr: 0.1 }, u64::MAX).unwrap();
        run.restore::<Toy, Row>().unwrap();
        let toml = std::fs::read_to_string(dir.path().join("config.toml")).unwrap();
        assert!(toml.contains(&format!("seed = \"{}\"", u64::MAX)), "{toml}");
    }

    #[test]
    fn a_checkpoint_of_another_kind_is_refused_and_old_ones_are_read() {
        let dir = tempfile::tempdir().unwrap();
        let config = Toy {
            steps: 10,
            lr: 1e-3,
        };
        let run = Resumable::open(dir.path(), &config, 0).unwrap();
        let w = || vec![("w".to_string(), Tensor::from_slice(&[1.0f32]))];
        // A checkpoint from before the skeleton: the whole config, no kind, no rows.
        let old = BTreeMap::from([(
            "config".to_string(),
            serde_json::to_string(&Toy {
                steps: 5,
                ..config.clone()
            })
            .unwrap(),
        )]);
        save_tensors(&run.checkpoint_path(), &w(), &old).unwrap();
        let r = run.restore::<Toy, Row>().unwrap().unwrap();
        assert!(r.rows.is_none());

        let other = BTreeMap::from([("kind".to_string(), "other/1".to_string())]);
        save_tensors(&run.checkpoint_path(), &w(), &other).unwrap();
        let e = run.restore::<Toy, Row>().err().unwrap();
        assert!(
            matches!(e, ResumeError::Mismatch { what: "kind", .. }),
            "{e}"
        );
    }
}
