//! Presets: TOML files in `presets/` holding every tunable of a run.
//!
//! One top-level `env` (`maze`, `kitchen` or `ant`) names the environment of every phase: the
//! dataset phase 1 learns from, phase 2's training tasks and phase 3's target tasks. Each
//! section checks its own values (`validate`), and an error names the field from the top
//! (`meta.simpl.post_context`). A relative goal-file path is relative to the working
//! directory, as the data and run directories are (README, "Maze goal lists").

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::target::EnvKind;
use super::targets::TargetStage;
use crate::baselines::{BcMamlSettings, BcPearlSettings, MtrlSettings, PearlMetaSettings};
use crate::config::InvalidField;
use crate::data::ant::AntDataConfig;
use crate::data::kitchen::KitchenDataConfig;
use crate::data::maze::{MazeDataConfig, MazeDataError};
use crate::env::maze::{GoalSet, WallGeometry};
use crate::meta::MetaConfig;
use crate::planner::waypoint::WaypointConfig;
use crate::skill::eval::SkillEvalConfig;
use crate::skill::{BcConfig, SkillConfig};

/// Why a preset cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum PresetError {
    /// No bundled preset has that name and no file has that path.
    #[error("preset {name:?} not found (looked for {path}); available: {available}")]
    NotFound {
        /// The name or path asked for.
        name: String,
        /// Where it was looked for.
        path: PathBuf,
        /// The bundled presets' names.
        available: String,
    },
    /// The file cannot be read.
    #[error("cannot read preset {path}: {source}")]
    Io {
        /// The preset file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not TOML, or has an unknown key or a value of the wrong type.
    #[error("preset {path} is invalid: {message}")]
    Parse {
        /// The preset file.
        path: PathBuf,
        /// The parser's message (it names the line and key).
        message: String,
    },
    /// The dataset given to phase 1 is of another environment than the preset's.
    #[error("dataset {dir} holds {found} episodes, but the preset's env is {expected}")]
    OtherEnvDataset {
        /// The dataset folder.
        dir: PathBuf,
        /// The dataset's env (`maze`, `kitchen`).
        found: String,
        /// The preset's env.
        expected: String,
    },
    /// A value is out of its range, or settings contradict each other.
    #[error("preset {path}: field {source}")]
    Value {
        /// The preset file.
        path: PathBuf,
        /// The field, named from the top of the file, and what is wrong with it.
        #[source]
        source: InvalidField,
    },
}

/// The expert-rollout stage: the D4RL waypoint expert on a goal list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExpertStage {
    /// The maze layout's name (`simpl-seed0`: SiMPL's 20 × 20 maze).
    pub layout: String,
    /// The goals the expert drives to (a bundled list or a goals file).
    pub goals: GoalSet,
    /// Episodes per goal (each from a fresh reset).
    pub episodes_per_goal: usize,
    /// Worker threads for the rollouts; 0 uses every core.
    pub threads: usize,
    /// The waypoint controller's gains and thresholds.
    pub waypoint: WaypointConfig,
    /// How MuJoCo builds the walls (one box per cell, left out of written configs then).
    #[serde(skip_serializing_if = "WallGeometry::is_cells")]
    pub walls: WallGeometry,
}

impl Default for ExpertStage {
    fn default() -> Self {
        ExpertStage {
            layout: "simpl-seed0".into(),
            goals: GoalSet::Target,
            episodes_per_goal: 1,
            threads: 0,
            waypoint: WaypointConfig::default(),
            walls: WallGeometry::Cells,
        }
    }
}

impl ExpertStage {
    /// Checks the layout, the goal list (a goal file is read here) and the controller; an
    /// error names the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        if self.episodes_per_goal == 0 {
            return Err(InvalidField::new("episodes_per_goal", "must be at least 1"));
        }
        if let Err(e) = crate::env::maze::Layout::named(&self.layout) {
            return Err(InvalidField::new("layout", e.to_string()));
        }
        if let Err(e) = self.goals.goals() {
            return Err(InvalidField::new("goals", e.to_string()));
        }
        self.waypoint.validate().map_err(|e| e.within("waypoint"))
    }
}

/// The pipeline stages, in the order they run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    /// The waypoint expert on the preset's goal list (a physics sanity check).
    Expert,
    /// The offline dataset for skill extraction.
    Data,
    /// Phase 1: skill model training.
    Skills,
    /// Phase 1 evaluation: prior rollouts against N(0, I) skills and random actions.
    SkillEval,
    /// SPiRL (prior-regularised SAC over the skills) on the target tasks.
    Spirl,
    /// Flat SAC on the target tasks.
    Sac,
    /// Phase 2: SiMPL meta-training on the training tasks.
    Meta,
    /// Phase 3: SiMPL target-task learning (conditioning, then fine-tuning).
    Simpl,
    /// PEARL's meta-training on SiMPL's training tasks (flat actions, no offline data).
    PearlMeta,
    /// PEARL's meta-test on the target tasks (conditioning, then z* frozen, no updates).
    Pearl,
    /// PEARL-ft on the target tasks (conditioning, then SAC from PEARL's networks).
    PearlFt,
    /// The behaviour-cloning policy on the offline dataset (BC+PEARL's prior).
    Bc,
    /// BC+PEARL's meta-training: SiMPL's over raw actions, regularised toward the BC policy.
    BcPearlMeta,
    /// BC+PEARL on the target tasks (SiMPL's phase 3 over raw actions).
    BcPearl,
    /// MTRL's experts: SPiRL on each training task.
    MtrlExperts,
    /// MTRL's shared task-conditioned policy, distilled from the experts.
    MtrlDistill,
    /// MTRL on the target tasks (SPiRL's learner from the distilled policy).
    Mtrl,
    /// BC+MAML's meta-training: MAML (REINFORCE inside, TRPO outside) over the BC policy.
    BcMamlMeta,
    /// BC+MAML on the target tasks (REINFORCE steps from the meta-trained policy).
    BcMaml,
}

fn maze() -> EnvKind {
    EnvKind::Maze
}

fn all_stages() -> Vec<Stage> {
    vec![Stage::Expert, Stage::Data, Stage::Skills, Stage::SkillEval]
}

/// A whole run's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    /// The run's name: its directory under the output root.
    pub name: String,
    /// The seed of every stage (phase 3 also runs each of `target.seeds`).
    #[serde(default)]
    pub seed: u64,
    /// The stages to run, in order (default: expert, data, skills, skill-eval).
    #[serde(default = "all_stages")]
    pub stages: Vec<Stage>,
    /// The waypoint expert's stage.
    #[serde(default)]
    pub expert: ExpertStage,
    /// The environment of every phase (the dataset, the training and the target tasks).
    #[serde(default = "maze")]
    pub env: EnvKind,
    /// The maze dataset (used when `env` is the maze).
    #[serde(default)]
    pub data: MazeDataConfig,
    /// The kitchen dataset (used when `env` is the kitchen).
    #[serde(default)]
    pub kitchen_data: KitchenDataConfig,
    /// The ant maze dataset and the controller it is generated with (used when `env` is the
    /// ant maze).
    #[serde(default)]
    pub ant_data: AntDataConfig,
    /// Worker threads of the data stage, maze or kitchen (0: every core); the dataset is the
    /// same whatever the number.
    #[serde(default)]
    pub data_threads: usize,
    /// Phase 1 (the skill model).
    #[serde(default)]
    pub skills: SkillConfig,
    /// Phase 1's evaluation (prior rollouts against N(0, I) skills and random actions).
    #[serde(default)]
    pub skill_eval: SkillEvalConfig,
    /// Phase 2 (meta-training).
    #[serde(default)]
    pub meta: MetaConfig,
    /// Target tasks and seeds for the SiMPL, SPiRL, SAC and PEARL stages.
    #[serde(default)]
    pub target: TargetStage,
    /// PEARL's meta-training (its training tasks, horizon and scene are `[meta]`'s).
    #[serde(default)]
    pub pearl: PearlMetaSettings,
    /// The behaviour-cloning policy (BC+PEARL's prior).
    #[serde(default)]
    pub bc: BcConfig,
    /// BC+PEARL's meta-training (its training tasks, horizon and scene are `[meta]`'s).
    #[serde(default)]
    pub bc_pearl: BcPearlSettings,
    /// MTRL's experts and distillation (on `[meta]`'s training tasks).
    #[serde(default)]
    pub mtrl: MtrlSettings,
    /// BC+MAML's meta-training and adaptation (on `[meta]`'s training tasks).
    #[serde(default)]
    pub bc_maml: BcMamlSettings,
}

/// Where named presets live: `presets/` of the crate.
pub fn presets_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("presets")
}

impl Preset {
    /// Loads a preset from a path, or by name from `presets/<name>.toml`.
    pub fn load(name_or_path: &str) -> Result<Self, PresetError> {
        let as_path = Path::new(name_or_path);
        let path = if as_path.extension().is_some_and(|e| e == "toml") || as_path.is_file() {
            as_path.to_path_buf()
        } else {
            presets_dir().join(format!("{name_or_path}.toml"))
        };
        if !path.is_file() {
            return Err(PresetError::NotFound {
                name: name_or_path.into(),
                path,
                available: available_presets().join(", "),
            });
        }
        let text = std::fs::read_to_string(&path).map_err(|source| PresetError::Io {
            path: path.clone(),
            source,
        })?;
        Self::parse(&text, &path)
    }

    /// Parses TOML text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, PresetError> {
        let parse_error = |message: String| PresetError::Parse {
            path: path.to_path_buf(),
            message,
        };
        let table: toml::Table = toml::from_str(text).map_err(|e| parse_error(e.to_string()))?;
        // The environment is named once, at the top: a per-section one could disagree.
        let moved = |field: &str| PresetError::Value {
            path: path.to_path_buf(),
            source: InvalidField::new(
                field,
                "is set by the preset's top-level `env` (one environment for every phase)"
                    .to_string(),
            ),
        };
        if table.contains_key("dataset") {
            return Err(moved("dataset"));
        }
        for section in ["meta", "target"] {
            if table
                .get(section)
                .and_then(toml::Value::as_table)
                .is_some_and(|t| t.contains_key("env"))
            {
                return Err(moved(&format!("{section}.env")));
            }
        }
        let mut preset: Preset = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| parse_error(e.to_string()))?;
        preset.meta.env = preset.env;
        preset.target.env = preset.env;
        preset.validate(path)?;
        Ok(preset)
    }

    /// Whether `dataset` is of this preset's environment (phase 1 on the other one would fail
    /// only at skill evaluation).
    pub fn check_dataset(&self, dataset: &crate::data::Dataset) -> Result<(), PresetError> {
        let expected = match self.env {
            EnvKind::Maze => "maze",
            EnvKind::Kitchen => "kitchen",
            EnvKind::Ant => "ant",
        };
        if dataset.manifest.env != expected {
            return Err(PresetError::OtherEnvDataset {
                dir: dataset.dir.clone(),
                found: dataset.manifest.env.clone(),
                expected: expected.into(),
            });
        }
        Ok(())
    }

    /// The preset as TOML, in the form `parse` reads back (the environment once, at the top).
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        let mut value = toml::Table::try_from(self)?;
        for section in ["meta", "target"] {
            if let Some(t) = value.get_mut(section).and_then(toml::Value::as_table_mut) {
                t.remove("env");
            }
        }
        toml::to_string_pretty(&value)
    }

    fn validate(&self, path: &Path) -> Result<(), PresetError> {
        let invalid = |source: InvalidField| PresetError::Value {
            path: path.to_path_buf(),
            source,
        };
        let bad = |field: &str, problem: String| invalid(InvalidField::new(field, problem));
        // The name is the run's folder under `--out`: one plain component.
        let plain = !self.name.is_empty()
            && self.name != "."
            && self.name != ".."
            && !self.name.contains(['/', '\\'])
            && Path::new(&self.name).is_relative();
        if !plain {
            return Err(bad(
                "name",
                format!(
                    "{:?} must be a plain folder name (no path separators, not empty, `.` or `..`)",
                    self.name
                ),
            ));
        }
        if self.stages.is_empty() {
            return Err(bad("stages", "must list at least one stage".into()));
        }
        self.validate_simulators().map_err(invalid)?;
        self.skills
            .validate()
            .map_err(|e| invalid(e.within("skills")))?;
        self.skill_eval
            .validate()
            .map_err(|e| invalid(e.within("skill_eval")))?;
        self.target
            .validate()
            .map_err(|e| invalid(e.within("target")))?;
        self.meta
            .validate()
            .map_err(|e| invalid(e.within("meta")))?;
        if self.env == EnvKind::Kitchen {
            self.kitchen_data
                .validate()
                .map_err(|e| invalid(e.within("kitchen_data")))?;
        } else if self.env == EnvKind::Ant {
            self.validate_ant().map_err(invalid)?;
        } else {
            // The layout and noise, as the maze source checks them when it is built.
            self.data.validate().map_err(|e| match e {
                MazeDataError::Invalid(field) => invalid(field.within("data")),
                other => bad("data", other.to_string()),
            })?;
        }
        // Without a `meta` stage, phase 3 starts from the run's `meta/meta.safetensors` (a
        // sweep's cells get it from the shared phase-2 unit); with one, it must come first.
        if let Some(i) = self.stages.iter().position(|s| *s == Stage::Simpl)
            && self.stages[i..].contains(&Stage::Meta)
        {
            return Err(bad(
                "stages",
                "\"simpl\" (phase 3) needs \"meta\" (phase 2) before it".into(),
            ));
        }
        self.pearl
            .validate()
            .map_err(|e| invalid(e.within("pearl")))?;
        self.bc.validate().map_err(|e| invalid(e.within("bc")))?;
        self.mtrl
            .validate()
            .map_err(|e| invalid(e.within("mtrl")))?;
        self.bc_maml
            .validate()
            .map_err(|e| invalid(e.within("bc_maml")))?;
        self.bc_pearl
            .meta_config(&self.meta)
            .validate()
            .map_err(|e| invalid(e.within("bc_pearl")))?;
        for (needs, first) in [
            (Stage::Pearl, Stage::PearlMeta),
            (Stage::PearlFt, Stage::PearlMeta),
            (Stage::BcPearlMeta, Stage::Bc),
            (Stage::BcPearl, Stage::BcPearlMeta),
            (Stage::BcPearl, Stage::Bc),
            (Stage::MtrlDistill, Stage::MtrlExperts),
            (Stage::Mtrl, Stage::MtrlDistill),
            (Stage::BcMamlMeta, Stage::Bc),
            (Stage::BcMaml, Stage::BcMamlMeta),
            (Stage::BcMaml, Stage::Bc),
        ] {
            if let Some(i) = self.stages.iter().position(|s| *s == needs)
                && self.stages[i..].contains(&first)
            {
                return Err(bad(
                    "stages",
                    format!(
                        "{} needs {} before it",
                        serde_json::to_string(&needs).expect("stage name"),
                        serde_json::to_string(&first).expect("stage name")
                    ),
                ));
            }
        }
        let t = &self.target;
        let conditions = |s: &Stage| {
            matches!(
                s,
                Stage::Simpl | Stage::Pearl | Stage::PearlFt | Stage::BcPearl
            )
        };
        if self.stages.iter().any(conditions) && t.conditioning_episodes >= t.episodes {
            return Err(bad(
                "target.conditioning_episodes",
                format!(
                    "({}) must be fewer than `episodes` ({}): SiMPL and PEARL act on what they inferred after conditioning",
                    t.conditioning_episodes, t.episodes
                ),
            ));
        }
        self.expert
            .validate()
            .map_err(|e| invalid(e.within("expert")))?;
        Ok(())
    }
}

fn available_presets() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(presets_dir())
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            if p.extension()? != "toml" {
                return None;
            }
            Some(p.file_stem()?.to_string_lossy().into_owned())
        })
        .collect();
    names.sort();
    names
}

mod ant;
mod simulators;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod walls_tests;
