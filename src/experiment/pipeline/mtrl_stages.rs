//! MTRL's two training stages: the experts (SPiRL on each of `[meta]`'s training tasks, with
//! the target runner) and the distillation of their policies into one task-conditioned policy.

use std::rc::Rc;

use super::{Ctx, PipelineError};
use crate::baselines::{Expert, MtrlDistillConfig, distill};
use crate::env::EnvKind;
use crate::experiment::target::{Artefacts, Method, TargetError};
use crate::experiment::targets::{TargetStage, run_targets};
use crate::experiment::task_lists::TargetTasks;
use crate::nn::checkpoint::{StateError, load_tensors};
use crate::rl::{Checkpointed, PriorSac, ReplayBuffer};
use crate::skill::FrozenSkills;

/// The experts' runs: SPiRL's target stage on the training tasks, one seed (the preset's),
/// `[mtrl] expert_episodes` each, in the training tasks' horizon and scene.
pub(super) fn experts_stage(ctx: &Ctx<'_>) -> Result<TargetStage, PipelineError> {
    let p = ctx.preset;
    let mut stage = TargetStage {
        episodes: p.mtrl.expert_episodes,
        seeds: vec![p.seed],
        horizon: p.meta.horizon,
        kitchen_scene: p.meta.kitchen_scene,
        maze: p.meta.maze.clone(),
        ..p.target.clone()
    };
    match p.env {
        EnvKind::Maze | EnvKind::Ant => {
            let n = p.meta.goals.goals().map_err(TargetError::from)?.len();
            stage.goals = p.meta.goals.clone();
            stage.tasks = TargetTasks::Indices((0..n).collect());
        }
        EnvKind::Kitchen => stage.tasks = TargetTasks::Every(p.meta.tasks.clone()),
    }
    Ok(stage)
}

/// Runs (or resumes) the experts; the report's line on them.
pub(super) fn run_experts(ctx: &Ctx<'_>) -> Result<String, PipelineError> {
    let stage = experts_stage(ctx)?;
    let artefacts = Artefacts {
        skills: Some(&ctx.skills),
        ..Artefacts::default()
    };
    let curve = run_targets(
        &ctx.mtrl_dir.join("experts"),
        Method::Spirl,
        &stage,
        artefacts,
        ctx.device,
    )?;
    let last: Vec<f64> = curve
        .runs
        .iter()
        .map(|r| {
            let tail = &r.scores[r.scores.len().saturating_sub(10)..];
            tail.iter().sum::<f64>() / tail.len().max(1) as f64
        })
        .collect();
    let mean = last.iter().sum::<f64>() / last.len().max(1) as f64;
    Ok(format!(
        "## MTRL experts\n\nSPiRL on each of the {} training tasks for {} episodes (`mtrl/experts/`): mean score over each expert's last 10 episodes {mean:.3}.\n\n",
        curve.runs.len(),
        stage.episodes
    ))
}

/// Loads the experts' policies and replay buffers from their checkpoints and distils them.
pub(super) fn run_distill(ctx: &Ctx<'_>) -> Result<String, PipelineError> {
    let stage = experts_stage(ctx)?;
    let mut skills = FrozenSkills::load(&ctx.skills, ctx.device)?;
    if skills.needs_maze() {
        // An image artefact sees the training tasks' maze.
        let tasks = crate::meta::training_tasks(&ctx.preset.meta).map_err(TargetError::from)?;
        let envs = crate::env::any::build_envs(&tasks[..1], 0, ctx.preset.meta.kitchen_scene)
            .map_err(TargetError::from)?;
        skills.set_maze_of(&envs[0])?;
    }
    let skills = Rc::new(skills);
    let experts_dir = ctx.mtrl_dir.join("experts");
    let seed = ctx.preset.seed;
    let mut names = Vec::new();
    let mut experts = Vec::new();
    for task in stage.tasks.indices().map_err(TargetError::from)? {
        let name = format!("spirl-task{task}-seed{seed}");
        let path = experts_dir
            .join(&name)
            .join("checkpoints/latest.safetensors");
        if !path.is_file() {
            return Err(PipelineError::MissingArtefact {
                stage: "mtrl-distill".into(),
                maker: "mtrl-experts".into(),
                path,
            });
        }
        let config = stage.config(Method::Spirl, task, seed)?;
        let (t, meta) = load_tensors(&path).map_err(TargetError::from)?;
        let corrupt = |source: StateError| {
            TargetError::Run(crate::resumable::ResumeError::Corrupt {
                path: path.clone(),
                source,
            })
        };
        let mut sac = PriorSac::new(skills.clone(), 0, config.prior_sac.clone(), ctx.device);
        sac.load_state(&t, &meta).map_err(corrupt)?;
        let mut replay =
            ReplayBuffer::new(config.buffer, skills.sizes.state_dim, skills.sizes.z_dim);
        replay.load_tensors(&t, "replay").map_err(corrupt)?;
        experts.push(Expert {
            policy: sac.policy,
            replay,
        });
        names.push(name);
    }
    let config = MtrlDistillConfig {
        settings: ctx.preset.mtrl.clone(),
        experts: names,
    };
    let r = distill(
        &ctx.mtrl_dir.join("distill"),
        skills,
        &experts,
        &config,
        seed,
        None,
    )
    .map_err(Box::new)?;
    let (first, last) = (r.rows.first(), r.rows.last());
    Ok(format!(
        "## MTRL distillation\n\n{} experts into one policy conditioned on the task's one-hot, {} steps (`mtrl/distill/`): KL(π_T ‖ π_0) {:.3} → {:.3}, KL(π_0 ‖ p) {:.3} → {:.3} (target {}), α {:.4} → {:.4}.\n\n![kl](mtrl/distill/kl.png)\n\n",
        experts.len(),
        ctx.preset.mtrl.steps,
        first.map_or(f64::NAN, |m| m.distill_kl),
        last.map_or(f64::NAN, |m| m.distill_kl),
        first.map_or(f64::NAN, |m| m.prior_kl),
        last.map_or(f64::NAN, |m| m.prior_kl),
        ctx.preset.mtrl.target_kl,
        first.map_or(f64::NAN, |m| m.alpha),
        last.map_or(f64::NAN, |m| m.alpha),
    ))
}
