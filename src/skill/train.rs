//! Phase 1 training loop: resumable, deterministic by seed (per-step batch and noise streams),
//! with metrics, loss plots and the frozen artefact as outputs.
//!
//! Run directory layout ([`crate::resumable`]): `config.toml`, `checkpoints/latest.safetensors`
//! (weights, BatchNorm statistics, RAdam state and the rows so far), `metrics.csv`,
//! `plots/losses.{png,svg}`, and `skills.safetensors` (the frozen decoder + prior). A run
//! resumes under a config that differs only in `steps`, so a finished run can be extended.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use super::batches::{Observations, to_tensors};
use super::frozen::{FrozenError, export_artefact};
use super::model::{SkillConfig, SkillModel};
use crate::data::{Dataset, Windows};
use crate::nn::Adam;
use crate::nn::checkpoint::{CheckpointError, StateError, load_into_var_store, nan_as_null};
use crate::nn::seeding::{seeded, standard_normal};
use crate::plot::{PlotError, Series, line_chart};
use crate::resumable::{Resumable, ResumeError, RunConfig, SKILLS_KIND};
use crate::rng;

/// Why phase 1 (skill training) failed.
#[derive(Debug, thiserror::Error)]
pub enum SkillError {
    /// The dataset has too few episodes of length ≥ K for a train/validation split.
    #[error("skill training: {0}")]
    Config(String),
    /// The run directory's checkpoint was trained on another dataset.
    #[error(
        "{path} was trained on another dataset ({stored}); this run's is {given}: use another run directory"
    )]
    OtherDataset {
        /// The checkpoint.
        path: PathBuf,
        /// The dataset the checkpoint was trained on.
        stored: String,
        /// The dataset given now.
        given: String,
    },
    /// A config value is out of range (named by its field).
    #[error("skill training config: field {0}")]
    Invalid(#[from] crate::config::InvalidField),
    /// The run directory could not be opened, resumed or saved to.
    #[error(transparent)]
    Run(#[from] ResumeError),
    /// The checkpoint's weights could not be loaded into the model.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// Exporting the frozen artefact (decoder + skill prior) failed.
    #[error(transparent)]
    Frozen(#[from] FrozenError),
    /// Drawing the loss plots failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A directory of the run could not be created.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The path that could not be written.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// An episode's maze, which image inputs are drawn in, could not be found.
    #[error("skill training: {0}")]
    Layout(#[from] super::image::EpisodeLayoutError),
    /// The point maze the images' time step is read from does not compile.
    #[error("skill training: the point maze does not compile: {0}")]
    Model(#[from] crate::mujoco::MujocoError),
    /// The total loss became NaN or infinite.
    #[error("training diverged at step {step}: loss is {value}")]
    Diverged {
        /// Gradient steps taken, counting the one whose loss diverged.
        step: usize,
        /// The non-finite total loss.
        value: f64,
    },
}

/// Which batches a row's losses are measured on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Training batches, averaged over the steps since the last row.
    #[default]
    Train,
    /// The held-out validation windows, at one step.
    Validation,
}

/// One row of metrics.csv.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MetricRow {
    /// Gradient steps taken when the row was logged.
    pub step: usize,
    /// Whether the losses are from training batches or the validation windows.
    pub split: Split,
    /// Action reconstruction loss: unit-variance Gaussian NLL, mean per action dimension.
    #[serde(with = "nan_as_null")]
    pub reconstruction: f64,
    /// KL(q(z | s, a) ‖ N(0, I)), mean over batch and latent dims, before the β weight.
    #[serde(with = "nan_as_null")]
    pub kl: f64,
    /// The skill prior's NLL of the detached posterior sample (summed over latent dims).
    #[serde(with = "nan_as_null")]
    pub prior_nll: f64,
    /// The optimised loss: reconstruction + β · kl + prior_nll.
    #[serde(with = "nan_as_null")]
    pub total: f64,
}

/// What the run produced.
#[derive(Debug, Clone)]
pub struct SkillTrainReport {
    /// All rows of the run (train and validation, including those before a resume).
    pub metrics: Vec<MetricRow>,
    /// Path of the frozen artefact, `skills.safetensors` in the run directory.
    pub artefact: PathBuf,
    /// The step of the checkpoint this call resumed from, if any.
    pub resumed_from: Option<usize>,
    /// Wall-clock seconds of this call (earlier sessions of a resumed run not included).
    pub seconds: f64,
}

impl SkillTrainReport {
    /// The validation rows, in step order.
    pub fn validation(&self) -> Vec<&MetricRow> {
        self.metrics
            .iter()
            .filter(|m| m.split == Split::Validation)
            .collect()
    }
}

const LOG_EVERY: usize = 50;
const VALIDATION_WINDOWS: usize = 512;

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
    config.validate()?;
    if config.threads > 0 {
        tch::set_num_threads(config.threads as i32);
    }
    let layout = dataset.manifest.layout;
    let (train_eps, val_eps) = dataset.split(config.validation_fraction, seed);
    let (train_obs, val_obs_kind) = (
        Observations::of(config, dataset, &train_eps)?,
        Observations::of(config, dataset, &val_eps)?,
    );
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
    let (val_obs, val_actions) = to_tensors(
        &val_batch,
        &val_obs_kind,
        layout.obs_dim,
        layout.action_dim,
        device,
    );

    let run = Resumable::open(dir, config, seed)?;
    crate::files::create_dir_all(&dir.join("plots")).map_err(io(dir))?;

    let model = seeded(seed, || {
        SkillModel::new(config.clone(), layout.obs_dim, layout.action_dim, device)
    });
    let mut opt = Adam::radam(&model.vs, config.lr);
    let mut metrics = Vec::new();
    let mut step = 0;
    let mut resumed_from = None;
    let mut window = [0.0f64; 4];
    let mut window_n = 0usize;
    let data_identity = dataset_identity(dataset);
    if let Some(restored) = run.restore::<SkillConfig, MetricRow>()? {
        let ckpt = run.checkpoint_path();
        check_dataset(&restored.meta, &data_identity, &ckpt)?;
        let (optim, weights): (BTreeMap<String, Tensor>, BTreeMap<String, Tensor>) = restored
            .tensors
            .into_iter()
            .partition(|(k, _)| k.starts_with("optim/"));
        load_into_var_store(&model.vs, &weights, &ckpt)?;
        opt.load_state(&optim)
            .map_err(|source| run.corrupt(source))?;
        step = opt.steps() as usize;
        resumed_from = Some(step);
        metrics = match restored.rows {
            Some(rows) => rows,
            None => legacy_metrics(&dir.join("metrics.csv"), step),
        };
        // Checkpoints from before the log window was kept start the next row afresh.
        if restored.meta.contains_key("log_window") {
            (window, window_n) = StateError::json::<LogWindow>(&restored.meta, "log_window")
                .map_err(|source| run.corrupt(source))?;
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
        let (obs, actions) = to_tensors(
            &batch,
            &train_obs,
            layout.obs_dim,
            layout.action_dim,
            device,
        );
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
                split: Split::Train,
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
                split: Split::Validation,
                reconstruction: v.reconstruction.double_value(&[]),
                kl: v.kl.double_value(&[]),
                prior_nll: v.prior_nll.double_value(&[]),
                total: v.total.double_value(&[]),
            });
        }
        if step % config.checkpoint_every == 0 || step == target {
            save_checkpoint(
                &run,
                &model,
                &opt,
                &metrics,
                (window, window_n),
                &data_identity,
            )?;
            run.write_metrics(&metrics)?;
        }
        bar.set_position(step as u64);
    }
    bar.finish_and_clear();
    run.write_metrics(&metrics)?;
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

impl RunConfig for SkillConfig {
    const KIND: &'static str = SKILLS_KIND;

    /// Everything but `steps`: a finished run can be extended.
    fn fingerprint(&self) -> String {
        serde_json::to_string(&SkillConfig {
            steps: 0,
            ..self.clone()
        })
        .expect("config serialises")
    }
}

/// What identifies a dataset for resumption: its env, generator, config and counts (not its
/// folder, which may move).
pub(super) fn dataset_identity(dataset: &Dataset) -> String {
    let m = &dataset.manifest;
    // FNV-1a: a short, stable digest of the generator's config.
    let digest = m
        .config
        .to_string()
        .bytes()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
        });
    format!(
        "{} {}, {} episodes, {} transitions, config {digest:016x}",
        m.env,
        m.generator,
        m.episodes(),
        m.transitions()
    )
}

/// Running sums of the train losses since the last logged row, and their count.
type LogWindow = ([f64; 4], usize);

fn save_checkpoint(
    run: &Resumable,
    model: &SkillModel,
    opt: &Adam,
    rows: &[MetricRow],
    window: LogWindow,
    dataset: &str,
) -> Result<(), SkillError> {
    let mut tensors: Vec<(String, Tensor)> = model.vs.variables().into_iter().collect();
    tensors.extend(opt.state());
    tensors.sort_by(|a, b| a.0.cmp(&b.0));
    // The partial log window, so a resumed run averages the same steps into its next row.
    let meta = BTreeMap::from([
        (
            "log_window".to_string(),
            serde_json::to_string(&window).expect("window serialises"),
        ),
        ("dataset".to_string(), dataset.to_string()),
    ]);
    run.save(&tensors, meta, rows)?;
    Ok(())
}

/// An error unless the checkpoint at `path` (its header `meta`) was trained on the dataset
/// `given`; checkpoints from before the dataset was recorded are taken on trust.
fn check_dataset(
    meta: &BTreeMap<String, String>,
    given: &str,
    path: &Path,
) -> Result<(), SkillError> {
    match meta.get("dataset") {
        Some(stored) if stored != given => Err(SkillError::OtherDataset {
            path: path.to_path_buf(),
            stored: stored.clone(),
            given: given.to_string(),
        }),
        _ => Ok(()),
    }
}

/// A phase-1 run's whole model as its checkpoint holds it, and the step it was saved at.
pub struct TrainedModel {
    /// The skill model, encoder included.
    pub model: SkillModel,
    /// Gradient steps the checkpoint had taken.
    pub step: usize,
}

/// The whole skill model (encoder included, which the frozen artefact leaves out) as a phase-1
/// run directory's checkpoint holds it, for probes that need q(z | s, a); sizes from its
/// `config.toml`, observation and action widths from `dataset`, which must be the one it was
/// trained on (checkpoints from before datasets were recorded are taken on trust).
pub fn load_trained_model(
    dir: &Path,
    dataset: &Dataset,
    device: Device,
) -> Result<TrainedModel, SkillError> {
    let (config, _seed) = crate::resumable::read_run_config::<SkillConfig>(dir)?;
    let path = dir.join("checkpoints").join("latest.safetensors");
    let (tensors, meta) = crate::nn::checkpoint::load_tensors(&path)?;
    check_dataset(&meta, &dataset_identity(dataset), &path)?;
    let (optim, weights): (BTreeMap<String, Tensor>, BTreeMap<String, Tensor>) = tensors
        .into_iter()
        .partition(|(k, _)| k.starts_with("optim/"));
    let layout = &dataset.manifest.layout;
    let model = SkillModel::new(config, layout.obs_dim, layout.action_dim, device);
    load_into_var_store(&model.vs, &weights, &path)?;
    let step = StateError::get(&optim, "optim/step")
        .map_err(|source| ResumeError::Corrupt {
            path: path.clone(),
            source,
        })?
        .double_value(&[0]) as usize;
    Ok(TrainedModel { model, step })
}

/// The rows of a checkpoint written before rows were kept in checkpoints: re-read from its
/// `metrics.csv` up to `step` (later rows belong to work the checkpoint lost).
fn legacy_metrics(path: &Path, step: usize) -> Vec<MetricRow> {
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
                "train" => Split::Train,
                "validation" => Split::Validation,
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
    let series = |split: Split, name: &str, f: fn(&MetricRow) -> f64| Series {
        name: name.into(),
        points: rows
            .iter()
            .filter(|r| r.split == split)
            .map(|r| (r.step as f64, f(r)))
            .collect(),
    };
    let all = [
        series(Split::Train, "train reconstruction", |r| r.reconstruction),
        series(Split::Validation, "validation reconstruction", |r| {
            r.reconstruction
        }),
        series(Split::Train, "train prior NLL / 10", |r| r.prior_nll / 10.0),
        series(Split::Validation, "validation prior NLL / 10", |r| {
            r.prior_nll / 10.0
        }),
    ];
    line_chart(stem, "Skill model losses", "gradient step", "loss", &all)?;
    Ok(())
}
