//! Phase 1 training loop: resumable, deterministic by seed (per-step batch and noise streams),
//! with metrics, loss plots and the frozen artefact as outputs.
//!
//! Run directory layout: `checkpoints/latest.safetensors` (weights, BatchNorm statistics and
//! RAdam state), `metrics.csv`, `plots/losses.{png,svg}`, `skills.safetensors` (the frozen
//! decoder + prior), `skill-config.json`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use tch::{Device, Tensor};

use super::frozen::{FrozenError, export_artefact};
use super::model::{SkillConfig, SkillModel};
use crate::data::{Dataset, WindowBatch, Windows};
use crate::nn::Adam;
use crate::nn::checkpoint::{CheckpointError, load_into_var_store, load_tensors, save_tensors};
use crate::nn::seeding::{seeded, standard_normal};
use crate::plot::{PlotError, Series, line_chart};
use crate::rng;

#[derive(Debug, thiserror::Error)]
pub enum SkillError {
    #[error("skill training: {0}")]
    Config(String),
    #[error("{path}: {source}")]
    Corrupt {
        path: PathBuf,
        #[source]
        source: crate::nn::checkpoint::StateError,
    },
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error(transparent)]
    Frozen(#[from] FrozenError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} was written by a run with another config or seed; use another run directory")]
    Mismatch { path: PathBuf },
    #[error("training diverged at step {step}: loss is {value}")]
    Diverged { step: usize, value: f64 },
}

/// One row of metrics.csv.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricRow {
    pub step: usize,
    pub split: &'static str,
    pub reconstruction: f64,
    pub kl: f64,
    pub prior_nll: f64,
    pub total: f64,
}

/// What the run produced.
#[derive(Debug, Clone)]
pub struct SkillTrainReport {
    pub metrics: Vec<MetricRow>,
    pub artefact: PathBuf,
    pub resumed_from: Option<usize>,
    pub seconds: f64,
}

impl SkillTrainReport {
    pub fn validation(&self) -> Vec<&MetricRow> {
        self.metrics
            .iter()
            .filter(|m| m.split == "validation")
            .collect()
    }
}

const LOG_EVERY: usize = 50;
const VALIDATION_WINDOWS: usize = 512;

fn to_tensors(
    batch: &WindowBatch,
    state_dim: usize,
    action_dim: usize,
    device: Device,
) -> (Tensor, Tensor) {
    let (b, k) = (batch.batch as i64, batch.k as i64);
    let obs = Tensor::from_slice(&batch.obs)
        .reshape([b, k, state_dim as i64])
        .to_device(device);
    let actions = Tensor::from_slice(&batch.actions)
        .reshape([b, k, action_dim as i64])
        .to_device(device);
    (obs, actions)
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> SkillError + '_ {
    move |source| SkillError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Trains (or resumes) the skill model on `dataset` in `dir`.
pub fn train_skills(
    dir: &Path,
    dataset: &Dataset,
    config: &SkillConfig,
    seed: u64,
    device: Device,
    stop_after: Option<usize>,
) -> Result<SkillTrainReport, SkillError> {
    let start = std::time::Instant::now();
    if config.horizon == 0 || config.batch == 0 || config.z_dim == 0 {
        return Err(SkillError::Config(
            "horizon, batch and z_dim must be positive".into(),
        ));
    }
    if config.threads > 0 {
        tch::set_num_threads(config.threads as i32);
    }
    let layout = dataset.manifest.layout;
    let (train_eps, val_eps) = dataset.split(config.validation_fraction, seed);
    let train = Windows::new(train_eps, config.horizon);
    let val = Windows::new(val_eps, config.horizon);
    if train.is_empty() || val.is_empty() {
        return Err(SkillError::Config(format!(
            "dataset {} has too few episodes of length ≥ {} for a train/validation split ({} / {} windows)",
            dataset.dir.display(),
            config.horizon,
            train.len(),
            val.len()
        )));
    }
    let val_batch = val.sample(
        VALIDATION_WINDOWS.min(val.len()),
        &mut rng::stream(seed, "skill-validation", 0),
    );
    let (val_obs, val_actions) = to_tensors(&val_batch, layout.obs_dim, layout.action_dim, device);

    for sub in ["checkpoints", "plots"] {
        std::fs::create_dir_all(dir.join(sub)).map_err(io(dir))?;
    }
    let config_json = serde_json::to_string_pretty(config).expect("config serialises");
    let config_path = dir.join("skill-config.json");
    std::fs::write(&config_path, &config_json).map_err(io(&config_path))?;

    let model = seeded(seed, || {
        SkillModel::new(config.clone(), layout.obs_dim, layout.action_dim, device)
    });
    let mut opt = Adam::radam(&model.vs, config.lr);
    let ckpt = dir.join("checkpoints").join("latest.safetensors");
    let metrics_path = dir.join("metrics.csv");
    let mut metrics = Vec::new();
    let mut step = 0;
    let mut resumed_from = None;
    let mut window = [0.0f64; 4];
    let mut window_n = 0usize;
    if ckpt.exists() {
        let (tensors, meta) = load_tensors(&ckpt)?;
        if meta.get("config").map(String::as_str) != Some(config_json.as_str())
            || meta.get("seed") != Some(&seed.to_string())
        {
            return Err(SkillError::Mismatch { path: ckpt });
        }
        let (optim, weights): (BTreeMap<String, Tensor>, BTreeMap<String, Tensor>) = tensors
            .into_iter()
            .partition(|(k, _)| k.starts_with("optim/"));
        load_into_var_store(&model.vs, &weights, &ckpt)?;
        opt.load_state(&optim)
            .map_err(|source| SkillError::Corrupt {
                path: ckpt.clone(),
                source,
            })?;
        step = opt.steps() as usize;
        resumed_from = Some(step);
        metrics = read_metrics(&metrics_path, step);
        if let Some(w) = meta
            .get("log_window")
            .and_then(|w| serde_json::from_str::<LogWindow>(w).ok())
        {
            (window, window_n) = w;
        }
    }

    let target = stop_after.map_or(config.steps, |s| s.min(config.steps));
    let bar = ProgressBar::new(config.steps as u64).with_style(
        ProgressStyle::with_template("skills {bar:30} {pos}/{len} steps {per_sec} eta {eta} {msg}")
            .expect("static template"),
    );
    bar.set_position(step as u64);
    while step < target {
        let batch = train.sample(
            config.batch,
            &mut rng::stream(seed, "skill-batch", step as u64),
        );
        let (obs, actions) = to_tensors(&batch, layout.obs_dim, layout.action_dim, device);
        // Noise of the reparameterised sample: a stream per step, so a resumed run draws the
        // same noise as an uninterrupted one.
        let mut noise_rng = rng::stream(seed, "skill-noise", step as u64);
        let eps = standard_normal(
            &[config.batch as i64, config.z_dim as i64],
            &mut noise_rng,
            device,
        );
        let losses = model.losses(&obs, &actions, true, Some(&eps));
        opt.zero_grad();
        losses.total.backward();
        if step < config.early_clip_steps {
            opt.clip_grad_norm(config.early_clip_norm);
        }
        opt.step();
        step += 1;
        let values = [
            &losses.reconstruction,
            &losses.kl,
            &losses.prior_nll,
            &losses.total,
        ]
        .map(|t| t.double_value(&[]));
        if !values[3].is_finite() {
            return Err(SkillError::Diverged {
                step,
                value: values[3],
            });
        }
        for (acc, v) in window.iter_mut().zip(values) {
            *acc += v;
        }
        window_n += 1;
        if step % LOG_EVERY == 0 || step == config.steps {
            let n = window_n as f64;
            metrics.push(MetricRow {
                step,
                split: "train",
                reconstruction: window[0] / n,
                kl: window[1] / n,
                prior_nll: window[2] / n,
                total: window[3] / n,
            });
            bar.set_message(format!("rec {:.4}", window[0] / n));
            window = [0.0; 4];
            window_n = 0;
        }
        if step % config.validate_every == 0 || step == config.steps {
            let v = tch::no_grad(|| model.losses(&val_obs, &val_actions, false, None));
            metrics.push(MetricRow {
                step,
                split: "validation",
                reconstruction: v.reconstruction.double_value(&[]),
                kl: v.kl.double_value(&[]),
                prior_nll: v.prior_nll.double_value(&[]),
                total: v.total.double_value(&[]),
            });
        }
        if step % config.checkpoint_every == 0 || step == target {
            save_checkpoint(
                &model,
                &opt,
                &ckpt,
                &config_json,
                seed,
                step,
                (window, window_n),
            )?;
            write_metrics(&metrics_path, &metrics)?;
        }
        bar.set_position(step as u64);
    }
    bar.finish_and_clear();
    write_metrics(&metrics_path, &metrics)?;
    plot_losses(&dir.join("plots").join("losses"), &metrics)?;
    let artefact = dir.join("skills.safetensors");
    export_artefact(&model, &artefact)?;
    Ok(SkillTrainReport {
        metrics,
        artefact,
        resumed_from,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Running sums of the train losses since the last logged row, and their count.
type LogWindow = ([f64; 4], usize);

fn save_checkpoint(
    model: &SkillModel,
    opt: &Adam,
    path: &Path,
    config: &str,
    seed: u64,
    step: usize,
    window: LogWindow,
) -> Result<(), SkillError> {
    let mut tensors: Vec<(String, Tensor)> = model.vs.variables().into_iter().collect();
    tensors.extend(opt.state());
    tensors.sort_by(|a, b| a.0.cmp(&b.0));
    let meta = BTreeMap::from([
        ("kind".to_string(), "simpl-skill-checkpoint/1".to_string()),
        ("config".to_string(), config.to_string()),
        ("seed".to_string(), seed.to_string()),
        ("step".to_string(), step.to_string()),
        // The partial log window, so a resumed run averages the same steps into its next row.
        (
            "log_window".to_string(),
            serde_json::to_string(&window).expect("window serialises"),
        ),
    ]);
    save_tensors(path, &tensors, &meta)?;
    Ok(())
}

fn write_metrics(path: &Path, rows: &[MetricRow]) -> Result<(), SkillError> {
    let mut csv = String::from("step,split,reconstruction,kl,prior_nll,total\n");
    for r in rows {
        // Full precision (shortest round-trip form): a resumed run reads these rows back.
        writeln!(
            csv,
            "{},{},{},{},{},{}",
            r.step, r.split, r.reconstruction, r.kl, r.prior_nll, r.total
        )
        .expect("String write");
    }
    std::fs::write(path, csv).map_err(io(path))
}

/// Rows of an earlier run up to `step` (later rows belong to work the checkpoint lost).
fn read_metrics(path: &Path, step: usize) -> Vec<MetricRow> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Vec::new();
    };
    text.lines()
        .skip(1)
        .filter_map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            let num = |i: usize| f.get(i)?.parse::<f64>().ok();
            let s: usize = f.first()?.parse().ok()?;
            let split = match *f.get(1)? {
                "train" => "train",
                "validation" => "validation",
                _ => return None,
            };
            (s <= step).then_some(MetricRow {
                step: s,
                split,
                reconstruction: num(2)?,
                kl: num(3)?,
                prior_nll: num(4)?,
                total: num(5)?,
            })
        })
        .collect()
}

fn plot_losses(stem: &Path, rows: &[MetricRow]) -> Result<(), SkillError> {
    let series = |split: &'static str, name: &str, f: fn(&MetricRow) -> f64| Series {
        name: name.into(),
        points: rows
            .iter()
            .filter(|r| r.split == split)
            .map(|r| (r.step as f64, f(r)))
            .collect(),
    };
    let all = [
        series("train", "train reconstruction", |r| r.reconstruction),
        series("validation", "validation reconstruction", |r| {
            r.reconstruction
        }),
        series("train", "train prior NLL / 10", |r| r.prior_nll / 10.0),
        series("validation", "validation prior NLL / 10", |r| {
            r.prior_nll / 10.0
        }),
    ];
    line_chart(stem, "Skill model losses", "gradient step", "loss", &all)?;
    Ok(())
}
