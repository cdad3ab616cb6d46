//! `simpl render`: a target run's policy, filmed offscreen into a GIF or MP4.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use simpl::env::EnvKind;
use simpl::experiment::pipeline::MethodArtefacts;
use simpl::experiment::target::{Artefacts, FilmSettings, TargetConfig, film_target_run};
use simpl::resumable::read_run_config;

use super::Common;

/// Film a target run's policy as its last checkpoint holds it (the episode it would collect
/// next, then the following episodes' streams with the learner frozen; nothing stored or
/// updated): offscreen MuJoCo frames with the episode's progress, success and completed
/// subtasks written over them.
#[derive(Args)]
pub struct RenderArgs {
    /// The target-run directory (e.g. `runs/maze-quick/targets/simpl-task0-seed0`).
    #[arg(long)]
    checkpoint: PathBuf,
    /// Episodes to film, one after the other.
    #[arg(long, default_value_t = 1)]
    episodes: usize,
    /// The video: `.gif`, or `.mp4` (encoded by ffmpeg when it is installed).
    #[arg(long)]
    out: PathBuf,
    /// Frame width in pixels [default: 320 in the maze, 400 in the kitchen].
    #[arg(long)]
    width: Option<usize>,
    /// Frame height in pixels [default: 320 in the maze, 300 in the kitchen].
    #[arg(long)]
    height: Option<usize>,
    /// A frame every N low-level steps [default: 10 in the maze, 2 in the kitchen].
    #[arg(long)]
    every: Option<usize>,
    /// Playback frames per second.
    #[arg(long, default_value_t = 15.0)]
    fps: f64,
    /// The skills artefact (the BC policy for BC+PEARL and BC+MAML) [default: the run
    /// directory's, two levels above the checkpoint].
    #[arg(long)]
    skills: Option<PathBuf>,
    /// The meta-trained networks (SiMPL, BC+PEARL) [default: the run directory's].
    #[arg(long)]
    meta: Option<PathBuf>,
    /// PEARL's artefact (PEARL, PEARL-ft) [default: the run directory's].
    #[arg(long)]
    pearl: Option<PathBuf>,
    /// MTRL's distilled policy [default: the run directory's].
    #[arg(long)]
    mtrl: Option<PathBuf>,
    /// BC+MAML's meta-trained policy [default: the run directory's].
    #[arg(long)]
    maml: Option<PathBuf>,
}

impl RenderArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        let (config, _) = read_run_config::<TargetConfig>(&self.checkpoint)
            .with_context(|| format!("--checkpoint {}", self.checkpoint.display()))?;
        let given = [
            &self.skills,
            &self.meta,
            &self.pearl,
            &self.mtrl,
            &self.maml,
        ];
        let inferred;
        let artefacts = if given.iter().any(|g| g.is_some()) {
            Artefacts {
                skills: self.skills.as_deref(),
                meta: self.meta.as_deref(),
                pearl: self.pearl.as_deref(),
                mtrl: self.mtrl.as_deref(),
                maml: self.maml.as_deref(),
            }
        } else {
            let Some(root) = self.checkpoint.parent().and_then(|p| p.parent()) else {
                bail!(
                    "--checkpoint {} is not inside a run directory (RUN/targets/NAME): give the artefacts (--skills, --meta, ...)",
                    self.checkpoint.display()
                );
            };
            inferred = MethodArtefacts::of(root, config.method);
            inferred.for_target()
        };
        let (every, width, height) = match config.env {
            EnvKind::Maze => (10, 320, 320),
            EnvKind::Ant => (2, 320, 320),
            EnvKind::Kitchen => (2, 400, 300),
        };
        let settings = FilmSettings {
            episodes: self.episodes,
            width: self.width.unwrap_or(width),
            height: self.height.unwrap_or(height),
            every: self.every.unwrap_or(every),
            fps: self.fps,
            camera: None,
        };
        let film = film_target_run(
            &self.checkpoint,
            artefacts,
            &settings,
            &self.out,
            common.torch_device()?,
        )
        .with_context(|| format!("filming {}", self.checkpoint.display()))?;
        for e in &film.episodes {
            let r = &e.row;
            println!(
                "episode {}: {} steps, return {:.2}, {}{}, {} frames",
                r.episode,
                r.steps,
                r.ret,
                if r.success { "success" } else { "no success" },
                if r.completed.is_empty() {
                    String::new()
                } else {
                    format!(", completed {}", r.completed)
                },
                e.frames
            );
        }
        println!(
            "{} frames ({:.1} frames/s of offscreen rendering) → {}",
            film.frames(),
            film.frames() as f64 / film.render_seconds.max(1e-9),
            film.path.display()
        );
        Ok(())
    }
}
