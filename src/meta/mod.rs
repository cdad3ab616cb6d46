//! SiMPL phases 2 and 3: skill-based meta-training (a task encoder q(e | c) and a
//! prior-regularised SAC over skills conditioned on the task embedding e) and target-task
//! adaptation (conditioning episodes, then fine-tuning with e frozen).

pub mod adapt;
pub mod agent;
pub mod config;
pub mod context;
pub mod metrics;
pub mod train;

pub use adapt::{fine_tune_agent, task_embedding, with_embedding};
pub use agent::SimplAgent;
pub use config::{CoefSpec, MetaConfig, SimplConfig};
pub use context::{TaskBuffers, context_tensor, element_dim};
pub use metrics::{MetaRow, MetaUpdateStats};
pub use train::{MetaError, MetaReport, load_meta_artefact, meta_train, run_meta, training_tasks};
