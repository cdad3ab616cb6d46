//! MTRL, the paper's multi-task RL baseline after Distral: one SPiRL expert π_T(z | s) per
//! training task (stage `mtrl-experts`, SPiRL's target-task learner on the training tasks),
//! then one shared task-conditioned policy π_0(z | s, e_T) distilled from them (stage
//! `mtrl-distill`, this module), then target-task learning like SPiRL's starting from π_0
//! (stage `mtrl`: critics and α fresh, as the paper says, not meta-trained).
//!
//! The paper's objective for π_0 is E_T Σ_t E[r_T − α KL(π_0(z | s_t, e_T) ‖ p(z | s_t))], with
//! α tuned toward a target KL δ (0.1 maze, 0.2 kitchen). The experts carry the reward term (each
//! maximised r_T under SPiRL's objective), so distillation minimises, on each expert's replay
//! states,
//!
//!   L = E_T E_{s ~ D_T} [ KL(π_T(· | s) ‖ π_0(· | s, e_T)) ] + α · E [ KL(π_0(· | s, e_T) ‖ p(· | s)) ],
//!
//! α = softplus(·) tuned (both ways) so that the second KL approaches δ. e_T is the one-hot of
//! the task; π_0 is SiMPL's residual policy on the skill prior with e_T as its extra input, so
//! it starts at the prior. On a target task, whose identity no training task shares, π_0 is
//! conditioned on the mean of the one-hots (each 1/n): the shared policy averaged over the
//! training distribution.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use crate::config::InvalidField;
use crate::nn::checkpoint::{
    CheckpointError, StateError, load_prefixed, load_tensors, save_tensors,
};
use crate::nn::seeding::seeded;
use crate::nn::{Adam, one_torch_thread};
use crate::plot::{OutputError, Series, line_chart};
use crate::resumable::{Resumable, ResumeError, RunConfig};
use crate::rl::{AutoCoef, PriorResidualPolicy, ReplayBuffer};
use crate::rng;
use crate::skill::FrozenSkills;
use crate::table::write_csv;

/// MTRL's settings (`[mtrl]` in a preset).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MtrlSettings {
    /// SPiRL episodes of each training task's expert.
    pub expert_episodes: usize,
    /// Distillation gradient steps.
    pub steps: usize,
    /// Tasks per distillation step (drawn with replacement).
    pub tasks_per_step: usize,
    /// Expert states per task and step.
    pub batch: usize,
    /// Adam's learning rate of π_0.
    pub lr: f64,
    /// Hidden widths of π_0's residual MLP.
    pub hidden: Vec<i64>,
    /// δ, the KL(π_0 ‖ p) that α is tuned toward (paper: 0.1 maze, 0.2 kitchen).
    pub target_kl: f64,
    /// α at the start.
    pub alpha_init: f64,
    /// α's learning rate.
    pub alpha_lr: f64,
    /// Checkpoint (and log a row) every this many steps.
    pub checkpoint_every: usize,
}

impl Default for MtrlSettings {
    fn default() -> Self {
        MtrlSettings {
            expert_episodes: 200,
            steps: 10_000,
            tasks_per_step: 8,
            batch: 256,
            lr: 3e-4,
            hidden: vec![256; 3],
            target_kl: 0.1,
            alpha_init: 0.01,
            alpha_lr: 3e-4,
            checkpoint_every: 500,
        }
    }
}

impl MtrlSettings {
    /// Rejects values MTRL cannot run with, naming the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        for (field, n) in [
            ("expert_episodes", self.expert_episodes),
            ("steps", self.steps),
            ("tasks_per_step", self.tasks_per_step),
            ("batch", self.batch),
            ("checkpoint_every", self.checkpoint_every),
        ] {
            if n == 0 {
                return Err(InvalidField::new(field, "must be at least 1"));
            }
        }
        for (field, v) in [
            ("lr", self.lr),
            ("target_kl", self.target_kl),
            ("alpha_init", self.alpha_init),
            ("alpha_lr", self.alpha_lr),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(InvalidField::new(
                    field,
                    format!("must be positive, got {v}"),
                ));
            }
        }
        if self.hidden.is_empty() || self.hidden.iter().any(|&h| h < 1) {
            return Err(InvalidField::new("hidden", "must list positive widths"));
        }
        Ok(())
    }
}

/// A distillation run's config: the settings and the experts it distils (their run names).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MtrlDistillConfig {
    /// The settings.
    pub settings: MtrlSettings,
    /// The experts' run directories' names, task by task.
    pub experts: Vec<String>,
}

impl RunConfig for MtrlDistillConfig {
    const KIND: &'static str = "mtrl-distillation/1";

    /// Everything but the step count: a finished distillation can be extended.
    fn fingerprint(&self) -> String {
        let mut c = self.clone();
        c.settings.steps = 0;
        serde_json::to_string(&c).expect("config serialises")
    }
}

/// One training task's expert: its SPiRL policy and the states it visited.
pub struct Expert {
    /// π_T(z | s).
    pub policy: PriorResidualPolicy,
    /// Its replay buffer (high-level transitions; only the states are used).
    pub replay: ReplayBuffer,
}

/// Why distillation, or loading its artefact, failed.
#[derive(Debug, thiserror::Error)]
pub enum MtrlError {
    /// The settings failed validation.
    #[error("MTRL config: {0}")]
    Invalid(#[from] InvalidField),
    /// No experts, or an expert without data.
    #[error("MTRL distillation: {0}")]
    Experts(String),
    /// The artefact could not be written or read.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// An expert's checkpoint or the artefact does not fit.
    #[error("{path}: {source}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What does not fit.
        #[source]
        source: StateError,
    },
    /// The run directory could not be opened, resumed or saved to.
    #[error(transparent)]
    Run(#[from] ResumeError),
    /// `metrics.csv` or the plot could not be written.
    #[error(transparent)]
    Outputs(#[from] OutputError),
}

/// One logged distillation step.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MtrlRow {
    /// Steps taken.
    pub step: usize,
    /// E KL(π_T ‖ π_0) over the step's expert states.
    pub distill_kl: f64,
    /// E KL(π_0 ‖ p) over the same states.
    pub prior_kl: f64,
    /// α during the step.
    pub alpha: f64,
}

/// What a distillation call produced.
#[derive(Debug, Clone)]
pub struct MtrlReport {
    /// Every logged row, including those before a resume.
    pub rows: Vec<MtrlRow>,
    /// `mtrl.safetensors`.
    pub artefact: PathBuf,
    /// Wall-clock seconds of this call.
    pub seconds: f64,
}

/// Running sums of (distillation KL, prior KL) since the last row, and their count.
type LogWindow = ([f64; 2], usize);

/// The artefact's name in a distillation directory.
pub const MTRL_ARTEFACT: &str = "mtrl.safetensors";

/// The one-hot rows [B, n] of task `t`.
fn one_hot(t: usize, n: usize, rows: i64, device: Device) -> Tensor {
    let mut v = vec![0.0f32; n];
    v[t] = 1.0;
    Tensor::from_slice(&v)
        .to_device(device)
        .unsqueeze(0)
        .expand([rows, n as i64], false)
}

/// π_0's conditioning vector on a task outside the training set: the mean of the one-hots.
pub fn mean_task_vector(tasks: usize) -> Vec<f32> {
    vec![1.0 / tasks as f32; tasks]
}

/// Distils `experts` (task t's at index t) into π_0 in `dir`, resuming from its checkpoint;
/// `stop_after` ends the call after that many steps in total.
pub fn distill(
    dir: &Path,
    skills: Rc<FrozenSkills>,
    experts: &[Expert],
    config: &MtrlDistillConfig,
    seed: u64,
    stop_after: Option<usize>,
) -> Result<MtrlReport, MtrlError> {
    let c = &config.settings;
    c.validate()?;
    let n = experts.len();
    if n == 0 || n != config.experts.len() || experts.iter().any(|e| e.replay.is_empty()) {
        return Err(MtrlError::Experts(format!(
            "{n} experts for {} names; every expert needs a non-empty replay buffer",
            config.experts.len()
        )));
    }
    let started = std::time::Instant::now();
    one_torch_thread();
    let device = skills.device();
    let run = Resumable::open(dir, config, seed)?;
    let policy = seeded(seed, || {
        PriorResidualPolicy::new(skills.clone(), n, &c.hidden, device)
    });
    let mut opt = Adam::plain(&policy.vs, c.lr);
    let mut alpha = AutoCoef::new(c.alpha_init, c.target_kl, c.alpha_lr, false);
    let mut rows: Vec<MtrlRow> = Vec::new();
    let mut step = 0;
    let mut window: LogWindow = ([0.0; 2], 0);
    if let Some(restored) = run.restore::<MtrlDistillConfig, MtrlRow>()? {
        let bad = |source: StateError| run.corrupt(source);
        load_prefixed(&policy.vs, &restored.tensors, "policy").map_err(bad)?;
        opt.load_state_with_prefix(&restored.tensors, "opt")
            .map_err(bad)?;
        alpha = StateError::json(&restored.meta, "alpha").map_err(bad)?;
        step = StateError::json(&restored.meta, "step").map_err(bad)?;
        window = StateError::json(&restored.meta, "log_window").map_err(bad)?;
        rows = restored.rows.unwrap_or_default();
    }
    let save = |rows: &[MtrlRow], opt: &Adam, alpha: &AutoCoef, step: usize, window: LogWindow| {
        let mut t: Vec<(String, Tensor)> = policy
            .vs
            .variables()
            .into_iter()
            .map(|(k, v)| (format!("policy/{k}"), v))
            .collect();
        t.extend(opt.state_with_prefix("opt"));
        let meta = BTreeMap::from([
            (
                "alpha".to_string(),
                serde_json::to_string(alpha).expect("α"),
            ),
            ("step".to_string(), step.to_string()),
            // The steps since the last row, so a resumed run averages the same steps into it.
            (
                "log_window".to_string(),
                serde_json::to_string(&window).expect("window"),
            ),
        ]);
        run.save(&t, meta, rows)
    };
    let end = stop_after.map_or(c.steps, |s| s.min(c.steps));
    let bar = ProgressBar::new(c.steps as u64).with_style(
        ProgressStyle::with_template("mtrl-distill {bar:30} {pos}/{len} steps eta {eta} {msg}")
            .expect("static template"),
    );
    bar.set_position(step as u64);
    while step < end {
        let mut r = rng::stream(seed, "mtrl-distill", step as u64);
        let (mut distill_terms, mut prior_terms) = (Vec::new(), Vec::new());
        for _ in 0..c.tasks_per_step {
            let t = rand::Rng::random_range(&mut r, 0..n);
            let b = experts[t].replay.sample(c.batch, &mut r, device);
            let teacher = tch::no_grad(|| experts[t].policy.dist(&b.s));
            let x = Tensor::cat(&[&b.s, &one_hot(t, n, c.batch as i64, device)], -1);
            let (student, prior) = policy.dist_and_prior(&x);
            distill_terms.push(teacher.kl(&student).mean(Kind::Float));
            prior_terms.push(student.kl(&prior).mean(Kind::Float));
        }
        let distill_kl = Tensor::stack(&distill_terms, 0).mean(Kind::Float);
        let prior_kl = Tensor::stack(&prior_terms, 0).mean(Kind::Float);
        let a = alpha.value();
        opt.backward_step(&(&distill_kl + &prior_kl * a), None);
        let (d, p) = (distill_kl.double_value(&[]), prior_kl.double_value(&[]));
        alpha.update(p);
        step += 1;
        window.0[0] += d;
        window.0[1] += p;
        window.1 += 1;
        let row_due = step % c.checkpoint_every == 0 || step == c.steps;
        if row_due {
            let n = window.1 as f64;
            rows.push(MtrlRow {
                step,
                distill_kl: window.0[0] / n,
                prior_kl: window.0[1] / n,
                alpha: a,
            });
            window = ([0.0; 2], 0);
            bar.set_message(format!("KL(π_T ‖ π_0) {d:.3}"));
        }
        if row_due || step == end {
            save(&rows, &opt, &alpha, step, window)?;
            write_csv(&dir.join("metrics.csv"), &rows).map_err(OutputError::from)?;
        }
        bar.set_position(step as u64);
    }
    bar.finish_and_clear();
    let series = |name: &str, f: fn(&MtrlRow) -> f64| Series::of(name, &rows, |r| r.step as f64, f);
    line_chart(
        &dir.join("kl"),
        "MTRL distillation",
        "step",
        "KL",
        &[
            series("KL(π_T ‖ π_0)", |r| r.distill_kl),
            series("KL(π_0 ‖ p)", |r| r.prior_kl),
        ],
    )
    .map_err(OutputError::from)?;
    let artefact = dir.join(MTRL_ARTEFACT);
    if step >= c.steps {
        let t: Vec<(String, Tensor)> = policy.vs.variables().into_iter().collect();
        let meta = BTreeMap::from([
            ("tasks".to_string(), n.to_string()),
            (
                "hidden".to_string(),
                serde_json::to_string(&c.hidden).expect("widths"),
            ),
        ]);
        save_tensors(&artefact, &t, &meta)?;
    }
    Ok(MtrlReport {
        rows,
        artefact,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// The distilled π_0 of an artefact, on `skills`' prior.
pub fn load_mtrl_artefact(
    path: &Path,
    skills: Rc<FrozenSkills>,
    device: Device,
) -> Result<PriorResidualPolicy, MtrlError> {
    let (t, meta): (BTreeMap<String, Tensor>, BTreeMap<String, String>) = load_tensors(path)?;
    let corrupt = |source: StateError| MtrlError::Corrupt {
        path: path.to_path_buf(),
        source,
    };
    let tasks: usize = StateError::json(&meta, "tasks").map_err(corrupt)?;
    let hidden: Vec<i64> = StateError::json(&meta, "hidden").map_err(corrupt)?;
    let policy = seeded(0, || {
        PriorResidualPolicy::new(skills, tasks, &hidden, device)
    });
    let named: BTreeMap<String, Tensor> = t
        .into_iter()
        .map(|(k, v)| (format!("policy/{k}"), v))
        .collect();
    load_prefixed(&policy.vs, &named, "policy").map_err(corrupt)?;
    Ok(policy)
}
