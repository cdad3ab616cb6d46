//! BC+MAML (the paper's meta-RL ablation): the behaviour-cloning policy π_BC of BC+PEARL,
//! meta-trained with MAML (Finn et al., 2017) as its RL experiments run it — REINFORCE for the
//! inner adaptation, TRPO for the outer step — instead of PEARL's machinery.
//!
//! The policy is SiMPL's residual parameterisation over π_BC without a task input,
//! π_θ(a | s) = N(μ_BC(s) + Δμ_θ(s), 0.001 + softplus(softplus⁻¹(σ_BC(s)) + Δρ_θ(s))), the
//! residual MLP (PyTorch's `nn.Linear` initialisation, output layer zeroed) starting π_θ at
//! π_BC. The BC constraint enters as reward shaping, r − β·KL(π(· | s) ‖ π_BC(· | s)) (MAML has
//! no critic to carry SiMPL's KL term). Each outer step, on `meta_batch` training tasks T_i:
//!
//! 1. `fast_batch` episodes of π_θ on T_i (D_i), and their advantages (`rl::reinforce`);
//! 2. θ'_i = θ − α ∇_θ L_{D_i}(θ), L = −mean log π_θ(a | s) A (REINFORCE);
//! 3. `fast_batch` episodes of π_θ'_i on T_i (D'_i), their advantages A', and π_old,i = π_θ'_i;
//! 4. a TRPO step (`rl::trpo`) on θ for the surrogate
//!    L(θ) = mean_i −mean_{D'_i} [π_θ'_i(θ)(a | s) / π_old,i(a | s) · A'] under the constraint
//!    mean_{D'} KL(π_old,i ‖ π_θ'_i(θ)) ≤ δ, with θ'_i(θ) differentiated through step 2 (MAML's
//!    second-order gradient; the KL's Hessian-vector products go through it too).
//!
//! The surrogate's mean is over tasks of per-task means, the KL's over every post-update state
//! (as MAML's `maml_npo` reduces them). On a target task the meta-trained policy takes the
//! same REINFORCE step after every `fast_batch` episodes ([`MamlLearner`]). Every stream is
//! keyed on (seed, purpose, outer step, round), so a run resumes exactly whatever the threads.

mod adapt;
mod config;
mod metrics;
mod train;

pub use adapt::{AdaptStats, MamlLearner, TaskBatch, adapted, set_parameters, task_batch};
pub use config::{AdaptationConfig, BcMamlConfig, BcMamlSettings};
pub use metrics::{BC_MAML_ARTEFACT, BcMamlReport, BcMamlRow};
pub use train::{bc_maml_meta_train, load_bc_maml_artefact, run_bc_maml_meta};

use std::path::PathBuf;

use crate::config::InvalidField;
use crate::env::EnvError;
use crate::nn::checkpoint::{CheckpointError, StateError};
use crate::plot::OutputError;
use crate::resumable::ResumeError;
use crate::skill::FrozenError;

/// Why BC+MAML's meta-training, or loading its artefact, failed.
#[derive(Debug, thiserror::Error)]
pub enum BcMamlError {
    /// A training task or environment could not be built, or a step failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The BC policy's artefact could not be read.
    #[error(transparent)]
    Bc(#[from] FrozenError),
    /// The BC policy's artefact could not be hashed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// The artefact could not be written or read.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// `metrics.csv` or the plots could not be written.
    #[error(transparent)]
    Outputs(#[from] OutputError),
    /// The settings failed validation.
    #[error("BC+MAML meta-training config: {0}")]
    Invalid(#[from] InvalidField),
    /// Fewer training tasks than `meta_batch`.
    #[error("BC+MAML meta-training: {tasks} training tasks, `meta_batch` is {meta_batch}")]
    Tasks {
        /// Training tasks.
        tasks: usize,
        /// The setting.
        meta_batch: usize,
    },
    /// The BC policy and the environments disagree on the state or action width.
    #[error("the BC policy acts on {bc:?} (state, action) widths, the training tasks have {env:?}")]
    Widths {
        /// The BC policy's.
        bc: (usize, usize),
        /// The environments'.
        env: (usize, usize),
    },
    /// The BC policy given is not the one the artefact was meta-trained over.
    #[error("{artefact} was meta-trained over another BC policy than {bc} (its sha256 differs)")]
    OtherBc {
        /// The BC+MAML artefact.
        artefact: PathBuf,
        /// The BC policy given.
        bc: PathBuf,
    },
    /// The rollout thread pool could not be built.
    #[error("cannot start the rollout threads: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
    /// An artefact's tensors or header do not fit the policy.
    #[error("{path}: {source}")]
    Corrupt {
        /// The artefact.
        path: PathBuf,
        /// What does not fit.
        #[source]
        source: StateError,
    },
    /// The run directory could not be opened, resumed or saved to.
    #[error(transparent)]
    Run(#[from] ResumeError),
}
