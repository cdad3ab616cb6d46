//! The behaviour-cloning policy of the paper's BC+PEARL and BC+MAML (stage `bc`): SPiRL's
//! prior network (`SpirlMlp`, Xavier-normal weights, BatchNorm, LeakyReLU 0.2) fit to the
//! offline dataset's actions, p(a | s) = N(μ(s), σ(s)), by the negative log-likelihood
//!
//!   L = mean over the batch of −log p(a | s), summed over action dimensions,
//!
//! with RAdam (lr 1e-3, batch 128, as phase 1). Resumable like phase 1 (the checkpoint holds
//! the weights, BatchNorm statistics, RAdam's moments and the rows); its artefact
//! `bc.safetensors` is a flat skill artefact (horizon 1, z = a, identity decoder, the policy as
//! the prior), so SiMPL's meta-training and target runs take it where they take skills.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use tch::nn::{ModuleT, VarStore};
use tch::{Device, Kind, Tensor};

use super::frozen::FrozenSkills;
use super::train::{SkillError, Split, dataset_identity};
use crate::config::InvalidField;
use crate::data::{Dataset, Windows};
use crate::nn::checkpoint::{load_into_var_store, nan_as_null};
use crate::nn::seeding::seeded;
use crate::nn::{Adam, DiagGaussian, SpirlMlp, one_torch_thread};
use crate::plot::{Series, line_chart};
use crate::resumable::{Resumable, RunConfig};
use crate::rng;

/// The BC policy's training settings (`[bc]` in a preset).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BcConfig {
    /// Gradient steps.
    pub steps: usize,
    /// (s, a) pairs per step.
    pub batch: usize,
    /// RAdam's learning rate.
    pub lr: f64,
    /// Width of the hidden layers.
    pub hidden: usize,
    /// Hidden layers after the input layer (SPiRL's prior: 7 in all, as phase 1's prior).
    pub layers: usize,
    /// Share of the episodes held out for validation.
    pub validation_fraction: f64,
    /// Validate every this many steps.
    pub validate_every: usize,
    /// Checkpoint every this many steps.
    pub checkpoint_every: usize,
}

impl Default for BcConfig {
    fn default() -> Self {
        BcConfig {
            steps: 20_000,
            batch: 128,
            lr: 1e-3,
            hidden: 128,
            layers: 7,
            validation_fraction: 0.05,
            validate_every: 1000,
            checkpoint_every: 2000,
        }
    }
}

impl BcConfig {
    /// Rejects values training cannot run with, naming the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        for (field, n) in [
            ("steps", self.steps),
            ("batch", self.batch),
            ("hidden", self.hidden),
            ("layers", self.layers),
            ("validate_every", self.validate_every),
            ("checkpoint_every", self.checkpoint_every),
        ] {
            if n == 0 {
                return Err(InvalidField::new(field, "must be at least 1"));
            }
        }
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return Err(InvalidField::new(
                "lr",
                format!("must be positive, got {}", self.lr),
            ));
        }
        if !(self.validation_fraction > 0.0 && self.validation_fraction < 1.0) {
            return Err(InvalidField::new(
                "validation_fraction",
                format!("must be in (0, 1), got {}", self.validation_fraction),
            ));
        }
        Ok(())
    }
}

impl RunConfig for BcConfig {
    const KIND: &'static str = "simpl-bc-training/1";

    /// Everything but `steps`: a finished run can be extended.
    fn fingerprint(&self) -> String {
        serde_json::to_string(&BcConfig {
            steps: 0,
            ..self.clone()
        })
        .expect("config serialises")
    }
}

/// One row of the BC run's `metrics.csv`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BcRow {
    /// Gradient steps taken.
    pub step: usize,
    /// Training batch (this step's) or the held-out validation pairs.
    pub split: Split,
    /// −log p(a | s), mean over pairs, summed over action dimensions.
    #[serde(with = "nan_as_null")]
    pub nll: f64,
    /// Mean squared error of the policy's mean action, per action dimension.
    #[serde(with = "nan_as_null")]
    pub mse: f64,
    /// The smallest σ of the policy over the pairs and action dimensions: BC+PEARL's residual
    /// policy cannot go below 0.001, so a BC σ under it keeps KL(π ‖ p) from reaching 0.
    #[serde(with = "nan_as_null")]
    pub min_std: f64,
}

/// What a BC training call produced.
#[derive(Debug, Clone)]
pub struct BcReport {
    /// Every row, including those before a resume.
    pub rows: Vec<BcRow>,
    /// `bc.safetensors`: the flat skill artefact.
    pub artefact: PathBuf,
    /// The step the call resumed at, if it resumed.
    pub resumed_from: Option<usize>,
    /// Wall-clock seconds of this call.
    pub seconds: f64,
}

/// The artefact's file name in a BC run directory.
pub const BC_ARTEFACT: &str = "bc.safetensors";

const VALIDATION_PAIRS: usize = 4096;

/// p(a | s) and the mean squared error of its mean, for states [B, S] and actions [B, A].
/// −log p(a | s), the mean action's squared error and the smallest σ, for states [B, S] and
/// actions [B, A].
fn losses(net: &SpirlMlp, s: &Tensor, a: &Tensor, train: bool) -> (Tensor, Tensor, f64) {
    let p = DiagGaussian::from_params(&net.forward_t(s, train));
    let nll = -p.log_prob(a).mean(Kind::Float);
    let mse = (&p.mean - a).square().mean(Kind::Float);
    let min_std = p.log_std.min().exp().double_value(&[]);
    (nll, mse, min_std)
}

fn pairs(batch: &crate::data::WindowBatch, s: usize, a: usize, device: Device) -> (Tensor, Tensor) {
    let b = batch.batch as i64;
    (
        Tensor::from_slice(&batch.obs)
            .reshape([b, s as i64])
            .to_device(device),
        Tensor::from_slice(&batch.actions)
            .reshape([b, a as i64])
            .to_device(device),
    )
}

/// Trains (or resumes) the BC policy on `dataset` in `dir`; `stop_after` ends the call after
/// that many steps in total.
pub fn train_bc(
    dir: &Path,
    dataset: &Dataset,
    config: &BcConfig,
    seed: u64,
    device: Device,
    stop_after: Option<usize>,
) -> Result<BcReport, SkillError> {
    let start = std::time::Instant::now();
    config.validate()?;
    one_torch_thread();
    let layout = dataset.manifest.layout;
    let (s_dim, a_dim) = (layout.obs_dim, layout.action_dim);
    let (train_eps, val_eps) = dataset.split(config.validation_fraction, seed);
    let (train, val) = (Windows::new(train_eps, 1), Windows::new(val_eps, 1));
    if train.is_empty() || val.is_empty() {
        return Err(SkillError::Config(format!(
            "dataset {} has too few episodes for a train/validation split",
            dataset.dir.display()
        )));
    }
    let val_batch = val.sample(
        VALIDATION_PAIRS.min(val.len()),
        &mut rng::stream(seed, "bc-validation", 0),
    );
    let (val_s, val_a) = pairs(&val_batch, s_dim, a_dim, device);
    let run = Resumable::open(dir, config, seed)?;
    let (vs, net) = seeded(seed, || {
        let vs = VarStore::new(device);
        let net = SpirlMlp::new(
            &(vs.root() / "prior"),
            s_dim as i64,
            config.hidden as i64,
            config.layers,
            2 * a_dim as i64,
        );
        (vs, net)
    });
    let mut opt = Adam::radam(&vs, config.lr);
    let identity = dataset_identity(dataset);
    let (mut rows, mut step, mut resumed_from) = (Vec::new(), 0, None);
    if let Some(restored) = run.restore::<BcConfig, BcRow>()? {
        let ckpt = run.checkpoint_path();
        if let Some(stored) = restored.meta.get("dataset")
            && *stored != identity
        {
            return Err(SkillError::OtherDataset {
                path: ckpt,
                stored: stored.clone(),
                given: identity,
            });
        }
        let (optim, weights): (BTreeMap<String, Tensor>, BTreeMap<String, Tensor>) = restored
            .tensors
            .into_iter()
            .partition(|(k, _)| k.starts_with("optim/"));
        load_into_var_store(&vs, &weights, &ckpt)?;
        opt.load_state(&optim)
            .map_err(|source| run.corrupt(source))?;
        step = opt.steps() as usize;
        resumed_from = Some(step);
        rows = restored.rows.unwrap_or_default();
    }
    let save = |rows: &[BcRow], opt: &Adam| -> Result<(), SkillError> {
        let mut t: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
        t.extend(opt.state());
        t.sort_by(|a, b| a.0.cmp(&b.0));
        let meta = BTreeMap::from([("dataset".to_string(), identity.clone())]);
        run.save(&t, meta, rows)?;
        Ok(())
    };
    let target = stop_after.map_or(config.steps, |s| s.min(config.steps));
    let bar = ProgressBar::new(config.steps as u64).with_style(
        ProgressStyle::with_template("bc {bar:30} {pos}/{len} steps {per_sec} eta {eta} {msg}")
            .expect("static template"),
    );
    bar.set_position(step as u64);
    while step < target {
        let batch = train.sample(
            config.batch,
            &mut rng::stream(seed, "bc-batch", step as u64),
        );
        let (s, a) = pairs(&batch, s_dim, a_dim, device);
        let (nll, mse, min_std) = losses(&net, &s, &a, true);
        opt.backward_step(&nll, None);
        step += 1;
        let nll = nll.double_value(&[]);
        if !nll.is_finite() {
            return Err(SkillError::Diverged { step, value: nll });
        }
        if step % config.validate_every == 0 || step == config.steps {
            rows.push(BcRow {
                step,
                split: Split::Train,
                nll,
                mse: mse.double_value(&[]),
                min_std,
            });
            let (v_nll, v_mse, v_min_std) = tch::no_grad(|| losses(&net, &val_s, &val_a, false));
            rows.push(BcRow {
                step,
                split: Split::Validation,
                nll: v_nll.double_value(&[]),
                mse: v_mse.double_value(&[]),
                min_std: v_min_std,
            });
            bar.set_message(format!("validation nll {:.3}", v_nll.double_value(&[])));
        }
        if step % config.checkpoint_every == 0 || step == target {
            save(&rows, &opt)?;
            run.write_metrics(&rows)?;
        }
        bar.set_position(step as u64);
    }
    bar.finish_and_clear();
    run.write_metrics(&rows)?;
    let series = |split: Split, name: &str| Series {
        name: name.to_string(),
        points: rows
            .iter()
            .filter(|r| r.split == split)
            .map(|r| (r.step as f64, r.nll))
            .collect(),
    };
    line_chart(
        &dir.join("nll"),
        "BC policy: −log p(a | s)",
        "step",
        "NLL",
        &[
            series(Split::Train, "train batch"),
            series(Split::Validation, "validation"),
        ],
    )
    .map_err(SkillError::Plot)?;
    let artefact = dir.join(BC_ARTEFACT);
    FrozenSkills::export_flat(&vs, s_dim, a_dim, config.hidden, config.layers, &artefact)?;
    Ok(BcReport {
        rows,
        artefact,
        resumed_from,
        seconds: start.elapsed().as_secs_f64(),
    })
}
