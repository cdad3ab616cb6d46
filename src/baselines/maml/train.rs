//! BC+MAML's meta-training loop (`simpl bc-maml-meta-train`, stage `bc-maml-meta`): the outer
//! steps of the module's doc, checkpointed, and the artefact.

use std::collections::BTreeMap;
use std::path::Path;
use std::rc::Rc;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rand::seq::index::sample as sample_indices;
use tch::{Device, Kind, Tensor};

use super::adapt::{act_with, adapted, dist_on, set_parameters, stored_theta, task_batch};
use super::config::BcMamlConfig;
use super::metrics::{BC_MAML_ARTEFACT, BcMamlReport, BcMamlRow, write_outputs};
use super::{BcMamlError, MamlLearner};
use crate::env::{Env, EnvError};
use crate::nn::checkpoint::{StateError, load_tensors, save_tensors};
use crate::nn::one_torch_thread;
use crate::nn::seeding::seeded;
use crate::resumable::Resumable;
use crate::rl::PriorResidualPolicy;
use crate::rl::trpo::trpo_step;
use crate::rng;
use crate::rollout::{HlEpisode, flat_episodes};
use crate::skill::FrozenSkills;

/// Runs (or resumes) BC+MAML's meta-training of `config` in `dir`, over the BC policy `bc`.
pub fn run_bc_maml_meta(
    dir: &Path,
    training: &super::super::pearl_meta::TrainingTasks,
    settings: &super::BcMamlSettings,
    bc: &Path,
    seed: u64,
    device: Device,
    stop_after: Option<usize>,
) -> Result<BcMamlReport, BcMamlError> {
    settings.validate()?;
    let (bc_sha256, _) = crate::files::sha256(bc).map_err(|source| BcMamlError::Io {
        path: bc.to_path_buf(),
        source,
    })?;
    let config = BcMamlConfig {
        training: training.clone(),
        settings: settings.clone(),
        bc_sha256,
    };
    let policy_prior = Rc::new(FrozenSkills::load(bc, device)?);
    let mut envs = training.envs()?;
    bc_maml_meta_train(
        dir,
        &mut envs,
        policy_prior,
        &config,
        seed,
        device,
        stop_after,
    )
}

/// One episode in each of `envs` in lockstep, environment i acting with weights `params[i]`
/// (one shared set when `params` has one entry).
fn rollout<E: Env>(
    envs: &mut [&mut E],
    policy: &PriorResidualPolicy,
    params: &[Vec<Tensor>],
    seeds: &[u64],
    noise: &mut rng::Rng,
    pool: &rayon::ThreadPool,
) -> Result<Vec<HlEpisode>, EnvError> {
    let device = policy.vs.device();
    let mut act = |s: &Tensor, idx: &[usize]| {
        let s = s.to_device(device);
        if params.len() == 1 {
            return act_with(policy, &params[0], &s, noise);
        }
        let rows: Vec<Tensor> = idx
            .iter()
            .enumerate()
            .map(|(row, &i)| act_with(policy, &params[i], &s.narrow(0, row as i64, 1), noise))
            .collect();
        Tensor::cat(&rows, 0)
    };
    flat_episodes(envs, seeds, &mut act, pool)
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

fn seeds(seed: u64, purpose: &str, index: u64, n: usize) -> Vec<u64> {
    let mut r = rng::stream(seed, purpose, index);
    (0..n).map(|_| rand::RngCore::next_u64(&mut r)).collect()
}

/// `fast_batch` rounds of lockstep episodes on the chosen tasks; episodes grouped by task.
#[allow(clippy::too_many_arguments)]
fn episodes<E: Env>(
    envs: &mut [E],
    chosen: &[usize],
    policy: &PriorResidualPolicy,
    params: &[Vec<Tensor>],
    rounds: usize,
    seed: u64,
    phase: &str,
    step: u64,
    pool: &rayon::ThreadPool,
) -> Result<Vec<Vec<HlEpisode>>, EnvError> {
    let mut picked: Vec<&mut E> = envs
        .iter_mut()
        .enumerate()
        .filter(|(t, _)| chosen.binary_search(t).is_ok())
        .map(|(_, e)| e)
        .collect();
    let mut out: Vec<Vec<HlEpisode>> = vec![Vec::new(); chosen.len()];
    for round in 0..rounds as u64 {
        let index = step * 1024 + round;
        let eps = rollout(
            &mut picked,
            policy,
            params,
            &seeds(seed, &format!("bc-maml-{phase}-reset"), index, chosen.len()),
            &mut rng::stream(seed, &format!("bc-maml-{phase}-noise"), index),
            pool,
        )?;
        for (slot, ep) in out.iter_mut().zip(eps) {
            slot.push(ep);
        }
    }
    Ok(out)
}

/// Meta-trains BC+MAML on `envs` (one per training task) in `dir`, resuming from its
/// checkpoint; `stop_after` ends the call after that many outer steps in total.
pub fn bc_maml_meta_train<E: Env>(
    dir: &Path,
    envs: &mut [E],
    bc: Rc<FrozenSkills>,
    config: &BcMamlConfig,
    seed: u64,
    device: Device,
    stop_after: Option<usize>,
) -> Result<BcMamlReport, BcMamlError> {
    let c = &config.settings;
    c.validate()?;
    let a = &c.adaptation;
    let tasks = envs.len();
    if tasks < c.meta_batch {
        return Err(BcMamlError::Tasks {
            tasks,
            meta_batch: c.meta_batch,
        });
    }
    let widths = (
        envs[0].observation_space().dim(),
        envs[0].action_space().dim(),
    );
    if (bc.sizes.state_dim, bc.sizes.z_dim) != widths {
        return Err(BcMamlError::Widths {
            bc: (bc.sizes.state_dim, bc.sizes.z_dim),
            env: widths,
        });
    }
    let started = Instant::now();
    one_torch_thread();
    let run_dir = Resumable::open(dir, config, seed)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(c.threads)
        .build()?;
    let policy = seeded(seed, || PriorResidualPolicy::new(bc, 0, &c.hidden, device));
    let theta = policy.parameters();
    let mut rows: Vec<BcMamlRow> = Vec::new();
    let mut resumed_from = None;
    if let Some(restored) = run_dir.restore::<BcMamlConfig, BcMamlRow>()? {
        let bad = |source: StateError| run_dir.corrupt(source);
        let stored = stored_theta(&restored.tensors, theta.len()).map_err(bad)?;
        set_parameters(&policy, &stored).map_err(bad)?;
        rows = restored
            .rows
            .ok_or_else(|| bad(StateError::Missing("rows".into())))?;
        resumed_from = Some(rows.len());
    }
    let weights = |theta: &[Tensor]| -> Vec<(String, Tensor)> {
        theta
            .iter()
            .enumerate()
            .map(|(i, p)| (format!("theta{i}"), p.detach().copy()))
            .collect()
    };

    let end = stop_after.map_or(c.iterations, |s| s.min(c.iterations));
    let bar = ProgressBar::new(c.iterations as u64).with_style(
        ProgressStyle::with_template("bc-maml-meta {bar:30} {pos}/{len} steps {msg} eta {eta}")
            .expect("static template"),
    );
    bar.set_position(rows.len() as u64);
    let elapsed_before = rows.last().map_or(0.0, |r| r.seconds);
    let mut env_steps = rows.last().map_or(0, |r| r.env_steps);
    for step in rows.len()..end {
        let i = step as u64;
        let rollout_started = Instant::now();
        let mut chosen = sample_indices(
            &mut rng::stream(seed, "bc-maml-tasks", i),
            tasks,
            c.meta_batch,
        )
        .into_vec();
        chosen.sort_unstable();
        let shared = [theta.iter().map(|p| p.detach()).collect::<Vec<_>>()];
        let pre = episodes(
            envs,
            &chosen,
            &policy,
            &shared,
            a.fast_batch,
            seed,
            "pre",
            i,
            &pool,
        )?;
        let mut update_seconds = 0.0;
        let clock = Instant::now();
        let pre_batches: Vec<_> = pre
            .iter()
            .map(|eps| task_batch(&policy, &theta, &eps.iter().collect::<Vec<_>>(), a))
            .collect();
        let fast: Vec<Vec<Tensor>> = pre_batches
            .iter()
            .map(|b| adapted(&policy, &theta, b, a.fast_lr, false))
            .collect();
        update_seconds += clock.elapsed().as_secs_f64();
        let post = episodes(
            envs,
            &chosen,
            &policy,
            &fast,
            a.fast_batch,
            seed,
            "post",
            i,
            &pool,
        )?;
        let rollout_seconds = rollout_started.elapsed().as_secs_f64() - update_seconds;
        let clock = Instant::now();
        let post_batches: Vec<_> = post
            .iter()
            .zip(&fast)
            .map(|(eps, f)| task_batch(&policy, f, &eps.iter().collect::<Vec<_>>(), a))
            .collect();
        let old: Vec<_> = post_batches
            .iter()
            .zip(&fast)
            .map(|(b, f)| {
                tch::no_grad(|| {
                    let d = dist_on(&policy, f, b);
                    let logp = d.log_prob(&b.actions);
                    (d, logp)
                })
            })
            .collect();
        let adaptation_kl = tch::no_grad(|| {
            mean(post_batches.iter().zip(&old).map(|(b, (d, _))| {
                dist_on(&policy, &theta, b)
                    .kl(d)
                    .mean(Kind::Float)
                    .double_value(&[])
            }))
        });
        // Per task: θ'_i(θ) once, then its surrogate and its KL to the policy that acted.
        let mut objective = || {
            let (mut surrogates, mut kls) = (Vec::new(), Vec::new());
            for ((pre_b, post_b), (old_d, old_logp)) in
                pre_batches.iter().zip(&post_batches).zip(&old)
            {
                let fast = adapted(&policy, &theta, pre_b, a.fast_lr, true);
                let pi = dist_on(&policy, &fast, post_b);
                let ratio = (pi.log_prob(&post_b.actions) - old_logp).exp();
                surrogates.push(-(ratio * &post_b.advantages).mean(Kind::Float));
                kls.push(old_d.kl(&pi));
            }
            (
                Tensor::stack(&surrogates, 0).mean(Kind::Float),
                Tensor::cat(&kls, 0).mean(Kind::Float),
            )
        };
        let trpo = trpo_step(&theta, &mut objective, &c.trpo);
        update_seconds += clock.elapsed().as_secs_f64();
        let all = |eps: &[Vec<HlEpisode>], f: &dyn Fn(&HlEpisode) -> f64| {
            mean(eps.iter().flatten().map(f))
        };
        let success = |e: &HlEpisode| f64::from(u8::from(e.success));
        env_steps += pre
            .iter()
            .chain(&post)
            .flatten()
            .map(|e| e.steps)
            .sum::<usize>();
        rows.push(BcMamlRow {
            iteration: step,
            pre_success: all(&pre, &success),
            post_success: all(&post, &success),
            pre_return: all(&pre, &|e| e.ret),
            post_return: all(&post, &|e| e.ret),
            kl_to_bc: mean(pre_batches.iter().map(|b| b.kl_to_bc)),
            adaptation_kl,
            trpo,
            env_steps,
            rollout_seconds,
            update_seconds,
            seconds: elapsed_before + started.elapsed().as_secs_f64(),
        });
        let r = rows.last().expect("pushed");
        bar.set_message(format!(
            "success {:.2} → {:.2}",
            r.pre_success, r.post_success
        ));
        bar.inc(1);
        let done = step + 1;
        if done % c.checkpoint_every == 0 || done == end {
            run_dir.save(&weights(&theta), BTreeMap::new(), &rows)?;
            write_outputs(dir, &rows)?;
        }
    }
    bar.finish_and_clear();
    write_outputs(dir, &rows)?;
    let artefact = dir.join(BC_MAML_ARTEFACT);
    if rows.len() >= c.iterations {
        let mut meta = BTreeMap::new();
        meta.insert(
            "config".into(),
            serde_json::to_string(config).expect("config serialises"),
        );
        save_tensors(&artefact, &weights(&theta), &meta)?;
    }
    Ok(BcMamlReport {
        rows,
        artefact,
        resumed_from,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// The learner a finished BC+MAML meta-training wrote, over the BC policy `bc` (read from
/// `bc_path`, which must be the artefact it was meta-trained over), for target-task runs.
pub fn load_bc_maml_artefact(
    path: &Path,
    bc: Rc<FrozenSkills>,
    bc_path: &Path,
    device: Device,
) -> Result<MamlLearner, BcMamlError> {
    let (t, meta): (BTreeMap<String, Tensor>, BTreeMap<String, String>) = load_tensors(path)?;
    let corrupt = |source: StateError| BcMamlError::Corrupt {
        path: path.to_path_buf(),
        source,
    };
    let config: BcMamlConfig = StateError::json(&meta, "config").map_err(corrupt)?;
    let (bc_sha256, _) = crate::files::sha256(bc_path).map_err(|source| BcMamlError::Io {
        path: bc_path.to_path_buf(),
        source,
    })?;
    if bc_sha256 != config.bc_sha256 {
        return Err(BcMamlError::OtherBc {
            artefact: path.to_path_buf(),
            bc: bc_path.to_path_buf(),
        });
    }
    let s = &config.settings;
    let n = 2 * (s.hidden.len() + 1);
    let theta = stored_theta(&t, n).map_err(corrupt)?;
    MamlLearner::new(bc, &s.hidden, &theta, s.adaptation.clone(), device).map_err(corrupt)
}
