//! Presets: TOML files in `presets/` holding every tunable of a run.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::target::EnvKind;
use super::targets::TargetStage;
use crate::config::InvalidField;
use crate::data::kitchen::KitchenDataConfig;
use crate::data::maze::{MazeDataConfig, MazeDataError};
use crate::env::maze::GoalSet;
use crate::meta::MetaConfig;
use crate::planner::waypoint::WaypointConfig;
use crate::skill::SkillConfig;
use crate::skill::eval::SkillEvalConfig;

#[derive(Debug, thiserror::Error)]
pub enum PresetError {
    #[error("preset {name:?} not found (looked for {path}); available: {available}")]
    NotFound {
        name: String,
        path: PathBuf,
        available: String,
    },
    #[error("cannot read preset {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("preset {path} is invalid: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("preset {path}: field {source}")]
    Value {
        path: PathBuf,
        #[source]
        source: InvalidField,
    },
}

/// The expert-rollout stage: the D4RL waypoint expert on a goal list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExpertStage {
    pub layout: String,
    pub goals: GoalSet,
    pub episodes_per_goal: usize,
    /// Worker threads for the rollouts; 0 uses every core.
    pub threads: usize,
    pub waypoint: WaypointConfig,
}

impl Default for ExpertStage {
    fn default() -> Self {
        ExpertStage {
            layout: "simpl-seed0".into(),
            goals: GoalSet::Target,
            episodes_per_goal: 1,
            threads: 0,
            waypoint: WaypointConfig::default(),
        }
    }
}

/// Which offline dataset phase 1 learns from (and where skills are evaluated).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DatasetKind {
    /// The waypoint-expert maze data (`[data]`).
    #[default]
    Maze,
    /// The IK-planned kitchen data (`[kitchen_data]`).
    Kitchen,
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
}

fn all_stages() -> Vec<Stage> {
    vec![Stage::Expert, Stage::Data, Stage::Skills, Stage::SkillEval]
}

/// A whole run's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    pub name: String,
    #[serde(default)]
    pub seed: u64,
    #[serde(default = "all_stages")]
    pub stages: Vec<Stage>,
    #[serde(default)]
    pub expert: ExpertStage,
    #[serde(default)]
    pub dataset: DatasetKind,
    #[serde(default)]
    pub data: MazeDataConfig,
    #[serde(default)]
    pub kitchen_data: KitchenDataConfig,
    #[serde(default)]
    pub skills: SkillConfig,
    #[serde(default)]
    pub skill_eval: SkillEvalConfig,
    /// Phase 2 (meta-training).
    #[serde(default)]
    pub meta: MetaConfig,
    /// Target tasks and seeds for the SiMPL, SPiRL and SAC stages.
    #[serde(default)]
    pub target: TargetStage,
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
        let preset: Preset = toml::from_str(text).map_err(|e| PresetError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        preset.validate(path)?;
        Ok(preset)
    }

    fn validate(&self, path: &Path) -> Result<(), PresetError> {
        let invalid = |source: InvalidField| PresetError::Value {
            path: path.to_path_buf(),
            source,
        };
        let bad = |field: &str, problem: String| invalid(InvalidField::new(field, problem));
        if self.skills.horizon == 0 || self.skills.batch == 0 || self.skills.z_dim == 0 {
            return Err(bad(
                "skills",
                "horizon, batch and z_dim must be at least 1".into(),
            ));
        }
        if !(self.skills.lr.is_finite() && self.skills.lr > 0.0) {
            return Err(bad(
                "skills.lr",
                format!("must be positive, got {}", self.skills.lr),
            ));
        }
        if !(0.0..1.0).contains(&self.skills.validation_fraction) {
            return Err(bad(
                "skills.validation_fraction",
                format!("must be in [0, 1), got {}", self.skills.validation_fraction),
            ));
        }
        if self.skills.validate_every == 0 || self.skills.checkpoint_every == 0 {
            return Err(bad(
                "skills",
                "validate_every and checkpoint_every must be at least 1".into(),
            ));
        }
        if self.data.transitions == 0 {
            return Err(bad("data.transitions", "must be at least 1".into()));
        }
        if self.skill_eval.episodes == 0 || self.skill_eval.horizon == 0 {
            return Err(bad(
                "skill_eval",
                "episodes and horizon must be at least 1".into(),
            ));
        }
        if self.target.tasks.is_empty() || self.target.seeds.is_empty() || self.target.episodes == 0
        {
            return Err(bad(
                "target",
                "tasks, seeds and episodes must not be empty".into(),
            ));
        }
        self.target
            .validate()
            .map_err(|e| invalid(e.within("target")))?;
        self.meta
            .validate()
            .map_err(|e| invalid(e.within("meta")))?;
        if self.dataset == DatasetKind::Kitchen {
            self.kitchen_data
                .validate()
                .map_err(|e| invalid(e.within("kitchen_data")))?;
        } else {
            // The layout and noise, as the maze source checks them when it is built.
            self.data.validate().map_err(|e| match e {
                MazeDataError::Invalid(field) => invalid(field.within("data")),
                other => bad("data", other.to_string()),
            })?;
        }
        // Goal files are read and checked here, before any stage runs.
        if self.meta.env == EnvKind::Maze
            && let Err(e) = self.meta.goals.goals()
        {
            return Err(bad("meta.goals", e.to_string()));
        }
        if let Err(e) = self.expert.goals.goals() {
            return Err(bad("expert.goals", e.to_string()));
        }
        let kitchen = self.dataset == DatasetKind::Kitchen;
        for (field, env) in [("meta.env", self.meta.env), ("target.env", self.target.env)] {
            if (env == EnvKind::Kitchen) != kitchen
                && self
                    .stages
                    .iter()
                    .any(|s| matches!(s, Stage::Meta | Stage::Simpl | Stage::Spirl))
            {
                return Err(bad(
                    field,
                    format!(
                        "is {env:?} but the skills come from the {:?} dataset",
                        self.dataset
                    ),
                ));
            }
        }
        if let Some(i) = self.stages.iter().position(|s| *s == Stage::Simpl)
            && !self.stages[..i].contains(&Stage::Meta)
        {
            return Err(bad(
                "stages",
                "\"simpl\" (phase 3) needs \"meta\" (phase 2) before it".into(),
            ));
        }
        if self.expert.episodes_per_goal == 0 {
            return Err(bad("expert.episodes_per_goal", "must be at least 1".into()));
        }
        if let Err(e) = crate::env::maze::Layout::named(&self.expert.layout) {
            return Err(bad("expert.layout", e.to_string()));
        }
        let wp = &self.expert.waypoint;
        for (field, v) in [
            ("expert.waypoint.p_gain", wp.p_gain),
            ("expert.waypoint.d_gain", wp.d_gain),
            ("expert.waypoint.waypoint_radius", wp.waypoint_radius),
            ("expert.waypoint.velocity_threshold", wp.velocity_threshold),
            ("expert.waypoint.jitter", wp.jitter),
        ] {
            if !v.is_finite() {
                return Err(bad(field, format!("must be finite, got {v}")));
            }
        }
        if wp.waypoint_radius <= 0.0 {
            return Err(bad(
                "expert.waypoint.waypoint_radius",
                format!("must be positive, got {}", wp.waypoint_radius),
            ));
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_presets_parse() {
        for name in available_presets() {
            Preset::load(&name).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        assert!(available_presets().contains(&"maze-quick".to_string()));
        // The maze presets below the paper's budget use the leaky encoder head (the paper's
        // ReLU head dies there: docs/maze-reproduction.md); the paper presets keep ReLU.
        for (name, slope) in [("maze-quick", 0.1), ("maze-long", 0.1), ("maze-paper", 0.0)] {
            let p = Preset::load(name).unwrap();
            assert_eq!(p.meta.simpl.encoder_head_slope, slope, "{name}");
        }
        // Every issue preset runs the three phases and SPiRL; the paper presets SAC too (at
        // the few updates a quick preset affords, flat SAC tells nothing: issue 13).
        for name in ["maze-quick", "maze-paper", "kitchen-quick", "kitchen-paper"] {
            let p = Preset::load(name).unwrap();
            let sac = name.ends_with("-paper").then_some(Stage::Sac);
            for stage in [Stage::Skills, Stage::Meta, Stage::Simpl, Stage::Spirl]
                .into_iter()
                .chain(sac)
            {
                assert!(p.stages.contains(&stage), "{name} lacks {stage:?}");
            }
        }
        // The paper presets hold the reference's phase-2 values exactly.
        assert_eq!(
            Preset::load("maze-paper").unwrap().meta,
            MetaConfig::paper(EnvKind::Maze)
        );
        assert_eq!(
            Preset::load("kitchen-paper").unwrap().meta,
            MetaConfig::paper(EnvKind::Kitchen)
        );
    }

    #[test]
    fn bad_phase_settings_name_the_problem() {
        let p = Path::new("x.toml");
        let zero = Preset::parse("name = \"a\"\n[meta.simpl]\npost_context = 0\n", p).unwrap_err();
        assert!(zero.to_string().contains("post_context"), "{zero}");
        let small = Preset::parse("name = \"a\"\n[meta]\nenc_buffer = 10\n", p).unwrap_err();
        assert!(small.to_string().contains("enc_buffer"), "{small}");
        let order =
            Preset::parse("name = \"a\"\nstages = [\"skills\", \"simpl\"]\n", p).unwrap_err();
        assert!(order.to_string().contains("\"meta\""), "{order}");
        let env = Preset::parse(
            "name = \"a\"\nstages = [\"skills\", \"meta\"]\n[meta]\nenv = \"kitchen\"\n",
            p,
        )
        .unwrap_err();
        assert!(env.to_string().contains("meta.env"), "{env}");
    }

    #[test]
    fn every_section_is_validated_when_the_preset_loads() {
        let p = Path::new("x.toml");
        let field = |text: &str| match Preset::parse(text, p) {
            Err(PresetError::Value { source, .. }) => source.field,
            other => panic!("{text}: expected a bad value, got {other:?}"),
        };
        let kitchen = "name = \"a\"\ndataset = \"kitchen\"\nstages = [\"data\"]\n";
        assert_eq!(
            field(&format!(
                "{kitchen}[kitchen_data.teleop]\nspeed = [2.0, 1.0]\n"
            )),
            "kitchen_data.teleop.speed"
        );
        assert_eq!(
            field(&format!("{kitchen}[kitchen_data]\nshard_size = 0\n")),
            "kitchen_data.shard_size"
        );
        assert_eq!(
            field("name = \"a\"\n[data]\naction_noise = -1.0\n"),
            "data.action_noise"
        );
        assert_eq!(
            field("name = \"a\"\n[meta.simpl]\nencoder_hidden = 6\n"),
            "meta.simpl.encoder_hidden"
        );
    }

    #[test]
    fn goal_files_are_checked_when_the_preset_loads() {
        let dir = tempfile::tempdir().unwrap();
        let good = dir.path().join("good.csv");
        std::fs::write(&good, "x,y\n12,7\n1,19\n").unwrap();
        let bad = dir.path().join("bad.csv");
        std::fs::write(&bad, "x,y\n12,7\n13,16\n").unwrap();
        let p = Path::new("x.toml");
        let with = |table: &str, file: &Path| {
            Preset::parse(
                &format!(
                    "name = \"a\"\n[{table}]\ngoals = {:?}\n",
                    file.display().to_string()
                ),
                p,
            )
        };
        let preset = with("meta", &good).unwrap();
        assert_eq!(preset.meta.goals, GoalSet::File(good.clone()));
        assert_eq!(preset.meta.goals.goals().unwrap().len(), 2);
        let e = with("meta", &bad).unwrap_err().to_string();
        assert!(e.contains("meta.goals"), "{e}");
        assert!(
            e.contains("bad.csv line 3") && e.contains("cell (13, 16)"),
            "{e}"
        );
        let e = with("expert", &dir.path().join("missing.csv"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("expert.goals") && e.contains("missing.csv"),
            "{e}"
        );
        let target = |tasks: &str| {
            Preset::parse(
                &format!(
                    "name = \"a\"\n[target]\ngoals = {:?}\ntasks = {tasks}\n",
                    good.display().to_string()
                ),
                p,
            )
        };
        let preset = target("[0, 1]").unwrap();
        assert_eq!(preset.target.goals, GoalSet::File(good.clone()));
        let e = target("[0, 2]").unwrap_err().to_string();
        assert!(
            e.contains("target.tasks") && e.contains("has 2 tasks"),
            "{e}"
        );
        let e = with("target", &bad).unwrap_err().to_string();
        assert!(
            e.contains("target.goals") && e.contains("cell (13, 16)"),
            "{e}"
        );
        let e = Preset::parse("name = \"a\"\n[target]\ntasks = [10]\n", p).unwrap_err();
        let e = e.to_string();
        assert!(
            e.contains("target.tasks") && e.contains("has 10 tasks"),
            "{e}"
        );
        let e = Preset::parse("name = \"a\"\n[meta]\ngoals = \"train30\"\n", p).unwrap_err();
        assert!(e.to_string().contains("train40"), "{e}");
    }

    #[test]
    fn bad_presets_name_the_problem() {
        let p = Path::new("x.toml");
        let unknown = Preset::parse("name = \"a\"\nsed = 1\n", p).unwrap_err();
        assert!(unknown.to_string().contains("sed"), "{unknown}");
        let zero = Preset::parse("name = \"a\"\n[expert]\nepisodes_per_goal = 0\n", p).unwrap_err();
        assert!(
            zero.to_string().contains("expert.episodes_per_goal"),
            "{zero}"
        );
        let layout = Preset::parse("name = \"a\"\n[expert]\nlayout = \"mars\"\n", p).unwrap_err();
        assert!(layout.to_string().contains("mars"), "{layout}");
        let missing = Preset::load("no-such-preset").unwrap_err();
        assert!(missing.to_string().contains("maze-quick"), "{missing}");
    }
}
