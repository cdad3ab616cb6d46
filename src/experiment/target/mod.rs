//! Target-task runs (`simpl train`): one method on one target task, episode by episode, with
//! metrics per episode, a success plot, and checkpoints (weights, optimiser moments,
//! coefficients and replay buffer) from which a killed run resumes exactly.

use std::path::Path;

use indicatif::{ProgressBar, ProgressStyle};
use tch::Device;

use crate::env::EnvError;
use crate::nn::checkpoint::CheckpointError;
use crate::nn::one_torch_thread;
use crate::plot::{PlotError, Series, line_chart};
use crate::resumable::{Resumable, ResumeError};
use crate::skill::FrozenError;

use crate::experiment::episode_rows::rolling;
pub use crate::experiment::episode_rows::{EpisodeRow, read_rows};
mod agent;
mod config;
mod env;
mod film;
pub mod paths;
mod run;
mod zero_shot;

pub use crate::env::EnvKind;
pub use config::{Method, TargetConfig};
use env::make_env;
pub use film::{Film, FilmError, FilmSettings, FilmedEpisode, Look, default_look, film_target_run};
use run::TargetRun;
pub use zero_shot::{ZeroShot, zero_shot};

/// Why a target-task run could not be set up, run or resumed.
#[derive(Debug, thiserror::Error)]
pub enum TargetError {
    /// The target task's environment could not be built, or a step failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The skill artefact could not be loaded.
    #[error(transparent)]
    Frozen(#[from] FrozenError),
    /// A safetensors file could not be read or written.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The success plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// The run cannot be set up as configured: a task index out of range, a missing artefact,
    /// skills for another state size, or an invalid learner setting.
    #[error("target run: {0}")]
    Config(String),
    /// The meta-trained artefact could not be loaded (SiMPL).
    #[error(transparent)]
    Meta(#[from] crate::meta::MetaError),
    /// PEARL's meta-trained artefact could not be loaded (PEARL, PEARL-ft).
    #[error(transparent)]
    Pearl(#[from] Box<crate::baselines::PearlMetaError>),
    /// MTRL's distilled policy could not be loaded.
    #[error(transparent)]
    Mtrl(#[from] Box<crate::baselines::MtrlError>),
    /// BC+MAML's meta-trained policy could not be loaded.
    #[error(transparent)]
    BcMaml(#[from] Box<crate::baselines::BcMamlError>),
    /// A goal list could not be named, read or used.
    #[error(transparent)]
    Goals(#[from] crate::env::maze::GoalsError),
    /// The meta-trained policy or critics could not be copied for fine-tuning (SiMPL).
    #[error(transparent)]
    FineTune(#[from] crate::meta::adapt::CopyError),
    /// The run directory could not be opened, resumed or saved to.
    #[error(transparent)]
    Run(#[from] ResumeError),
    /// The maze paths of recorded episodes could not be written.
    #[error(transparent)]
    Paths(#[from] paths::PathsError),
    /// The runs' worker threads could not start.
    #[error("cannot start the target runs' threads: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
}

/// The trained artefacts a target run starts from.
#[derive(Debug, Clone, Copy, Default)]
pub struct Artefacts<'a> {
    /// `skills.safetensors` of phase 1 (SPiRL and SiMPL).
    pub skills: Option<&'a Path>,
    /// `meta.safetensors` of phase 2 (SiMPL).
    pub meta: Option<&'a Path>,
    /// `pearl.safetensors` of PEARL's meta-training (PEARL, PEARL-ft).
    pub pearl: Option<&'a Path>,
    /// `mtrl.safetensors` of MTRL's distillation.
    pub mtrl: Option<&'a Path>,
    /// `bc-maml.safetensors` of BC+MAML's meta-training.
    pub maml: Option<&'a Path>,
}

/// Runs (or resumes) a target-task run in `dir`. `skills` is required for SPiRL.
pub fn run_target(
    dir: &Path,
    config: &TargetConfig,
    skills_path: Option<&Path>,
    device: Device,
    stop_after: Option<usize>,
) -> Result<Vec<EpisodeRow>, TargetError> {
    let artefacts = Artefacts {
        skills: skills_path,
        ..Artefacts::default()
    };
    run_target_with(dir, config, artefacts, device, stop_after)
}

/// Runs (or resumes) a target-task run in `dir` from the given artefacts (skills for SPiRL,
/// skills and the meta-trained agent for SiMPL). `stop_after` ends the call after that many
/// episodes in total (for resumption tests).
pub fn run_target_with(
    dir: &Path,
    config: &TargetConfig,
    artefacts: Artefacts<'_>,
    device: Device,
    stop_after: Option<usize>,
) -> Result<Vec<EpisodeRow>, TargetError> {
    one_torch_thread();
    let run_dir = Resumable::open(dir, config, config.seed)?;
    let mut env = make_env(config)?;
    let mut run = TargetRun::new(config, &env, artefacts, device)?;
    let end = stop_after.map_or(config.episodes, |s| s.min(config.episodes));
    if let Some(restored) = run_dir.restore::<TargetConfig, EpisodeRow>()? {
        if restored.is_sealed() {
            run.rows = run_dir.sealed_rows(restored, end)?;
        } else {
            run.restore(&run_dir, restored)?;
        }
    }
    let start = run.rows.len();
    let bar = ProgressBar::new(config.episodes as u64).with_style(
        ProgressStyle::with_template("{msg} {bar:30} {pos}/{len} episodes eta {eta}")
            .expect("static template"),
    );
    bar.set_message(format!(
        "{:?} {:?} task {}",
        config.method, config.env, config.task
    ));
    bar.set_position(start as u64);
    for episode in start..end {
        run.episode(&mut env, episode)?;
        // Before the checkpoint: a resumed run records the episode again, to the same file.
        if config.env == EnvKind::Maze && paths::recorded(episode, config.episodes) {
            paths::record(dir, episode, &run.last_path)?;
        }
        bar.inc(1);
        let done = episode + 1;
        if done % config.checkpoint_every == 0 || done == end {
            run.save(&run_dir)?;
            run_dir.write_metrics(&run.rows)?;
        }
    }
    bar.finish_and_clear();
    run_dir.write_metrics(&run.rows)?;
    let rows = run.rows;
    let series = vec![Series {
        name: format!("{:?} success (rolling 10)", config.method),
        points: rolling(&rows, 10),
    }];
    line_chart(
        &dir.join("success"),
        &format!(
            "{:?} on {:?} target task {}",
            config.method, config.env, config.task
        ),
        "episode",
        "success",
        &series,
    )?;
    Ok(rows)
}
