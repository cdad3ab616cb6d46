//! Several target-task runs (tasks × seeds), in parallel or one at a time, kept run by run so
//! that the report can give means with standard errors, per-task tables and a figure.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tch::Device;

pub use super::curves::{Curve, RunScores, mean_std_se, method_name};
use super::target::{
    Artefacts, EnvKind, EpisodeRow, Method, TargetConfig, TargetError, run_target_with,
};
use super::task_lists::{TargetTasks, with_kitchen_tasks};
use crate::config::InvalidField;
use crate::env::EnvError;
use crate::env::kitchen::KitchenSceneKind;
use crate::env::maze::{GoalSet, Layout, MazeSite};

/// Which target tasks and seeds a preset runs for each method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetStage {
    /// The environment: the preset's top-level `env` (never written in `[target]`).
    pub env: EnvKind,
    /// The maze's target goals: SiMPL's 10 (`target`) or a CSV file (see `GoalSet`).
    pub goals: GoalSet,
    /// The maze the goals are in and the start (SiMPL's, left out of written configs then).
    #[serde(default, skip_serializing_if = "MazeSite::is_simpl")]
    pub maze: MazeSite,
    /// Indices into the goal list (maze) or into SiMPL's kitchen target tasks, or a kitchen
    /// task list whose every task is run (`"tasks/mine.csv"`).
    pub tasks: TargetTasks,
    /// Seeds; every task runs once per seed.
    pub seeds: Vec<u64>,
    /// Episodes per run (SiMPL's conditioning episodes included).
    pub episodes: usize,
    /// Low-level horizon (0: the task's).
    pub horizon: usize,
    /// The kitchen model the target episodes run in (left out of the written config when
    /// primitive); phases 1–2 may have run in another (the sim-to-sim study).
    #[serde(default, skip_serializing_if = "KitchenSceneKind::is_primitive")]
    pub kitchen_scene: KitchenSceneKind,
    /// Runs in parallel; 0 uses every core.
    pub threads: usize,
    /// Gradient steps per low-level transition of the methods that act on raw actions (SAC,
    /// PEARL-ft's SAC, BC+PEARL's fine-tuning): the paper's 1 costs 2000 updates per maze
    /// episode; quick presets lower it.
    pub sac_updates_per_transition: f64,
    /// SiMPL's conditioning episodes (the paper's 20).
    pub conditioning_episodes: usize,
    /// Hidden widths of the baselines' networks (SPiRL's residual policy and critics, SAC's
    /// policy and critics); empty keeps the paper's (maze 3 × 256, kitchen 5 × 128). SiMPL's
    /// widths are always its meta-trained networks'.
    pub baseline_hidden: Vec<i64>,
    /// Settings of the prior-regularised SAC (SPiRL, and SiMPL's fine-tuning) that replace the
    /// paper's, key by key (`[target.prior_sac]`, e.g. `target_kl = 2.0`); the rest stay the
    /// paper's for the env. SiMPL's network widths stay its meta-trained networks'.
    pub prior_sac: toml::Table,
    /// Flat SAC's settings that replace the paper's, key by key (`[target.sac]`).
    pub sac: toml::Table,
}

impl Default for TargetStage {
    fn default() -> Self {
        TargetStage {
            env: EnvKind::Maze,
            goals: GoalSet::Target,
            maze: MazeSite::default(),
            tasks: TargetTasks::Indices((0..10).collect()),
            seeds: vec![0],
            episodes: 200,
            horizon: 0,
            kitchen_scene: KitchenSceneKind::Primitive,
            threads: 0,
            sac_updates_per_transition: 1.0,
            conditioning_episodes: 20,
            baseline_hidden: Vec::new(),
            prior_sac: toml::Table::new(),
            sac: toml::Table::new(),
        }
    }
}

impl TargetStage {
    /// The maze goals of the stage's list (None for the kitchen).
    pub fn goal_list(&self) -> Result<Option<Vec<[f64; 2]>>, TargetError> {
        match self.env {
            EnvKind::Maze | EnvKind::Ant => site_goals(&self.goals, &self.maze).map(Some),
            EnvKind::Kitchen => Ok(None),
        }
    }

    /// The run of `method` on `task` with `seed` as this stage makes it: the same config
    /// whether the pipeline or `simpl train`/`simpl adapt --preset` starts it.
    pub fn config(
        &self,
        method: Method,
        task: usize,
        seed: u64,
    ) -> Result<TargetConfig, TargetError> {
        let mut config = TargetConfig {
            task,
            seed,
            episodes: self.episodes,
            horizon: self.horizon,
            kitchen_scene: self.kitchen_scene,
            conditioning_episodes: self.conditioning_episodes,
            maze: self.maze.clone(),
            ..TargetConfig::paper(method, self.env)
        };
        // The raw-action learners: SAC, PEARL-ft (the SAC baseline's settings) and BC+PEARL
        // (one transition per low-level step).
        if matches!(method, Method::Sac | Method::PearlFt | Method::BcPearl) {
            config.updates_per_transition = self.sac_updates_per_transition;
        }
        if !self.baseline_hidden.is_empty() && !method.is_simpl_like() {
            config.prior_sac.hidden = self.baseline_hidden.clone();
            config.sac.hidden = self.baseline_hidden.clone();
        }
        config.prior_sac = overlay(&config.prior_sac, &self.prior_sac)
            .map_err(|e| TargetError::Config(format!("[target.prior_sac]: {e}")))?;
        config.sac = overlay(&config.sac, &self.sac)
            .map_err(|e| TargetError::Config(format!("[target.sac]: {e}")))?;
        with_kitchen_tasks(with_goals(config, &self.goals)?, &self.tasks.kitchen_list())
    }

    /// Checks the goal list, that every task indexes into it, and the SAC overrides; an error
    /// names the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        for (field, empty) in [
            ("tasks", self.tasks == TargetTasks::Indices(Vec::new())),
            ("seeds", self.seeds.is_empty()),
            ("episodes", self.episodes == 0),
        ] {
            if empty {
                return Err(InvalidField::new(field, "must not be empty (or 0)"));
            }
        }
        let paper = TargetConfig::paper(Method::Spirl, self.env);
        overlay(&paper.prior_sac, &self.prior_sac)
            .map_err(|e| InvalidField::new("prior_sac", e.to_string()))?
            .validate()
            .map_err(|e| e.within("prior_sac"))?;
        overlay(&paper.sac, &self.sac)
            .map_err(|e| InvalidField::new("sac", e.to_string()))?
            .validate()
            .map_err(|e| e.within("sac"))?;
        if self.baseline_hidden.iter().any(|&h| h < 1) {
            return Err(InvalidField::new(
                "baseline_hidden",
                format!("must list positive widths, got {:?}", self.baseline_hidden),
            ));
        }
        let goals_err = |e: TargetError| InvalidField::new("goals", e.to_string());
        let n = match self.env {
            EnvKind::Maze | EnvKind::Ant => {
                let goals = self.goal_list().map_err(goals_err)?;
                goals.map_or(0, |g| g.len())
            }
            EnvKind::Kitchen if self.goals != GoalSet::Target => {
                return Err(InvalidField::new(
                    "goals",
                    format!(
                        "`goals` ({}) applies to the maze; the kitchen's target tasks are fixed",
                        self.goals
                    ),
                ));
            }
            EnvKind::Kitchen => self
                .tasks
                .kitchen_list()
                .tasks()
                .map_err(|e| InvalidField::new("tasks", e.to_string()))?
                .len(),
        };
        let indices = match (&self.tasks, self.env) {
            (TargetTasks::Every(list), EnvKind::Maze) => {
                return Err(InvalidField::new(
                    "tasks",
                    format!("{list} is a kitchen task list; the maze's tasks index its `goals`"),
                ));
            }
            (tasks, _) => tasks
                .indices()
                .map_err(|e| InvalidField::new("tasks", e.to_string()))?,
        };
        if let Some(t) = indices.iter().find(|&&t| t >= n) {
            let list = match self.env {
                EnvKind::Maze | EnvKind::Ant => format!("goal list {}", self.goals),
                EnvKind::Kitchen => format!("kitchen task list {}", self.tasks.kitchen_list()),
            };
            return Err(InvalidField::new(
                "tasks",
                format!(
                    "task {t} does not exist: the {list} has {n} tasks (0-{})",
                    n.saturating_sub(1)
                ),
            ));
        }
        // Whether the runs can take this list at all (one task stands for all).
        if let Some(&task) = indices.first() {
            let config = TargetConfig {
                task,
                maze: self.maze.clone(),
                ..TargetConfig::paper(Method::Spirl, self.env)
            };
            with_goals(config, &self.goals).map_err(goals_err)?;
        }
        Ok(())
    }
}

/// `base` with the keys of `overrides` replaced (a nested table is merged key by key); an
/// unknown key or a value of the wrong type is an error naming it.
fn overlay<T: Serialize + serde::de::DeserializeOwned>(
    base: &T,
    overrides: &toml::Table,
) -> Result<T, toml::de::Error> {
    fn merge(into: &mut toml::Table, from: &toml::Table) {
        for (key, value) in from {
            match (into.get_mut(key), value) {
                (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
                _ => {
                    into.insert(key.clone(), value.clone());
                }
            }
        }
    }
    let mut table = toml::Table::try_from(base).expect("settings serialise to TOML");
    merge(&mut table, overrides);
    toml::Value::Table(table).try_into()
}

/// `config` set to learn target task `config.task` of `goals` (the maze's goal list). A run of
/// SiMPL's own target list in SiMPL's maze keeps its config as it was, so earlier checkpoints
/// still fit; another puts the goal itself into the run's config, and so into its checkpoint
/// fingerprint: a run directory resumed with another goal is refused.
pub fn with_goals(config: TargetConfig, goals: &GoalSet) -> Result<TargetConfig, TargetError> {
    if *goals == GoalSet::Target && config.maze.is_simpl() {
        return Ok(config);
    }
    if config.env == EnvKind::Kitchen {
        return Err(TargetError::Config(format!(
            "goals {goals}: a goal list applies to the maze, not the kitchen"
        )));
    }
    let list = site_goals(goals, &config.maze)?;
    if config.task >= list.len() {
        return Err(TargetError::Config(format!(
            "task {} does not exist: {goals} has {} goals",
            config.task,
            list.len()
        )));
    }
    Ok(TargetConfig {
        goal: Some(list[config.task]),
        ..config
    })
}

/// The goals of `goals`, checked in `site`'s maze.
fn site_goals(goals: &GoalSet, site: &MazeSite) -> Result<Vec<[f64; 2]>, TargetError> {
    let layout = Layout::named(&site.layout).map_err(EnvError::from)?;
    Ok(goals.goals_in(&layout, site.start)?)
}

/// An episode's score: success in the maze, completed subtasks in the kitchen.
pub(crate) fn score(r: &EpisodeRow, env: EnvKind) -> f64 {
    match env {
        EnvKind::Maze | EnvKind::Ant => f64::from(u8::from(r.success)),
        EnvKind::Kitchen => r.subtasks as f64,
    }
}

/// The completed subtasks of a kitchen run's episodes, or nothing (unknown) when a row's names
/// disagree with its count: rows written before the `completed` column.
fn kitchen_completed(rows: &[EpisodeRow], env: EnvKind) -> Vec<String> {
    let names = |r: &EpisodeRow| r.completed.split('+').filter(|n| !n.is_empty()).count();
    if env.is_maze_like() || rows.iter().any(|r| names(r) != r.subtasks) {
        return Vec::new();
    }
    rows.iter().map(|r| r.completed.clone()).collect()
}

fn jobs(stage: &TargetStage) -> Result<Vec<(usize, u64)>, TargetError> {
    let tasks = stage.tasks.indices()?;
    Ok(tasks
        .into_iter()
        .flat_map(|t| stage.seeds.iter().map(move |&s| (t, s)))
        .collect())
}

/// One (task, seed) run in `dir/<method>-task<t>-seed<s>`.
fn run_job(
    dir: &Path,
    method: Method,
    stage: &TargetStage,
    artefacts: Artefacts<'_>,
    device: Device,
    (task, seed): (usize, u64),
) -> Result<Vec<EpisodeRow>, TargetError> {
    let config = stage.config(method, task, seed)?;
    let run = dir.join(run_dir_name(method, task, seed));
    run_target_with(&run, &config, artefacts, device, None)
}

/// The directory name of `method`'s run on `task` with `seed` in a stage's targets folder.
pub fn run_dir_name(method: Method, task: usize, seed: u64) -> String {
    format!(
        "{}-task{task}-seed{seed}",
        format!("{method:?}").to_lowercase()
    )
}

fn curve(
    method: Method,
    stage: &TargetStage,
    jobs: &[(usize, u64)],
    results: Vec<Vec<EpisodeRow>>,
) -> Curve {
    let conditioning = results
        .first()
        .map_or(0, |r| r.iter().take_while(|row| row.conditioning).count());
    let runs = jobs
        .iter()
        .zip(results)
        .map(|(&(task, seed), rows)| RunScores {
            task,
            seed,
            scores: rows.iter().map(|r| score(r, stage.env)).collect(),
            completed: kitchen_completed(&rows, stage.env),
        })
        .collect();
    Curve {
        method,
        conditioning,
        runs,
    }
}

/// Runs every (task, seed) of `stage` with `method` on `stage.threads` workers, each run in
/// `dir/<method>-task<t>-seed<s>`. Each run draws from its own seeded streams, so its
/// results do not depend on the number of workers.
pub fn run_targets(
    dir: &Path,
    method: Method,
    stage: &TargetStage,
    artefacts: Artefacts<'_>,
    device: Device,
) -> Result<Curve, TargetError> {
    let jobs = jobs(stage)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(stage.threads)
        .build()?;
    let results: Vec<Vec<EpisodeRow>> = pool.install(|| {
        jobs.par_iter()
            .map(|&job| run_job(dir, method, stage, artefacts, device, job))
            .collect::<Result<_, _>>()
    })?;
    Ok(curve(method, stage, &jobs, results))
}

/// As `run_targets`, but one run at a time on the calling thread (for running beside another
/// stage that has the other core), checking `stop` before each run: `Ok(None)` when it was
/// set. A stopped stage loses nothing: its finished runs are done, the others resume later.
pub fn run_targets_one_by_one(
    dir: &Path,
    method: Method,
    stage: &TargetStage,
    artefacts: Artefacts<'_>,
    device: Device,
    stop: &AtomicBool,
) -> Result<Option<Curve>, TargetError> {
    let jobs = jobs(stage)?;
    let mut results = Vec::with_capacity(jobs.len());
    for &job in &jobs {
        if stop.load(Ordering::SeqCst) {
            return Ok(None);
        }
        results.push(run_job(dir, method, stage, artefacts, device, job)?);
    }
    Ok(Some(curve(method, stage, &jobs, results)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sac_settings_under_target_replace_the_papers_key_by_key() {
        let stage = TargetStage {
            prior_sac: toml::from_str("target_kl = 2.0\nbatch = 64").unwrap(),
            sac: toml::from_str("lr = 1e-4").unwrap(),
            ..TargetStage::default()
        };
        let paper = TargetConfig::paper(Method::Spirl, EnvKind::Maze);
        let c = stage.config(Method::Spirl, 0, 0).unwrap();
        assert_eq!((c.prior_sac.target_kl, c.prior_sac.batch), (2.0, 64));
        assert_eq!(c.prior_sac.alpha_init, paper.prior_sac.alpha_init);
        assert_eq!(c.prior_sac.hidden, paper.prior_sac.hidden);
        assert_eq!(c.sac.lr, 1e-4);
        assert!(stage.validate().is_ok());
        let typo = TargetStage {
            prior_sac: toml::from_str("target_k = 2.0").unwrap(),
            ..TargetStage::default()
        };
        let e = typo.validate().unwrap_err();
        assert!(
            e.field == "prior_sac" && e.to_string().contains("target_k"),
            "{e}"
        );
        let wrong = TargetStage {
            sac: toml::from_str("batch = \"many\"").unwrap(),
            ..TargetStage::default()
        };
        assert_eq!(wrong.validate().unwrap_err().field, "sac");
        let zero = TargetStage {
            prior_sac: toml::from_str("batch = 0").unwrap(),
            ..TargetStage::default()
        };
        assert_eq!(zero.validate().unwrap_err().field, "prior_sac.batch");
        let lr = TargetStage {
            sac: toml::from_str("lr = -1.0").unwrap(),
            ..TargetStage::default()
        };
        assert_eq!(lr.validate().unwrap_err().field, "sac.lr");
    }

    #[test]
    fn a_stage_makes_the_same_run_for_the_pipeline_and_the_command_line() {
        let stage = crate::experiment::Preset::load("maze-quick")
            .unwrap()
            .target;
        let spirl = stage.config(Method::Spirl, 3, 1).unwrap();
        assert_eq!((spirl.task, spirl.seed), (3, 1));
        assert_eq!(spirl.episodes, stage.episodes);
        assert_eq!(spirl.prior_sac.hidden, stage.baseline_hidden);
        // SiMPL's networks come from the meta-trained agent, not from the baseline widths.
        let simpl = stage.config(Method::Simpl, 3, 1).unwrap();
        assert_eq!(simpl.conditioning_episodes, stage.conditioning_episodes);
        assert_eq!(
            simpl.prior_sac.hidden,
            TargetConfig::paper(Method::Simpl, EnvKind::Maze)
                .prior_sac
                .hidden
        );
        // A goal list other than SiMPL's puts the task's goal into the config.
        let file = tempfile::tempdir().unwrap();
        let path = file.path().join("g.csv");
        std::fs::write(&path, "x,y\n12,7\n1,19\n").unwrap();
        let custom = TargetStage {
            goals: GoalSet::File(path),
            ..stage
        };
        assert_eq!(
            custom.config(Method::Sac, 1, 0).unwrap().goal,
            Some([1.0, 19.0])
        );
    }

    #[test]
    fn kitchen_rows_without_their_subtask_names_are_unknown_not_zero() {
        let row = |subtasks: usize, completed: &str| EpisodeRow {
            subtasks,
            completed: completed.into(),
            ..EpisodeRow::default()
        };
        let rows = [row(0, ""), row(2, "microwave+kettle")];
        assert_eq!(
            kitchen_completed(&rows, EnvKind::Kitchen),
            vec!["".to_string(), "microwave+kettle".to_string()]
        );
        // A row from before the column: 1 subtask, no names.
        let old = [row(0, ""), row(1, "")];
        assert!(kitchen_completed(&old, EnvKind::Kitchen).is_empty());
        assert!(kitchen_completed(&rows, EnvKind::Maze).is_empty());
    }

    #[test]
    fn a_custom_goal_list_puts_the_goal_into_the_config() {
        use crate::resumable::RunConfig;
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("goals.csv");
        std::fs::write(&file, "x,y\n12,7\n1,19\n").unwrap();
        let base = TargetConfig {
            task: 1,
            ..TargetConfig::paper(Method::Spirl, EnvKind::Maze)
        };
        let same = with_goals(base.clone(), &GoalSet::Target).unwrap();
        assert_eq!(same.fingerprint(), base.fingerprint());
        let custom = with_goals(base.clone(), &GoalSet::File(file.clone())).unwrap();
        assert_eq!(custom.goal, Some([1.0, 19.0]));
        assert_ne!(custom.fingerprint(), base.fingerprint());
        let missing = TargetConfig { task: 2, ..base };
        let e = with_goals(missing, &GoalSet::File(file)).unwrap_err();
        assert!(e.to_string().contains("task 2"), "{e}");
    }
}
