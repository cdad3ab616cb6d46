//! The paper's comparison methods beyond SAC and SPiRL (which live in `rl` and run through the
//! target-task runner): PEARL's context encoder and agent, and its meta-training; BC+PEARL's
//! settings (SiMPL's machinery over the behaviour-cloning policy); MTRL's distillation of
//! per-task SPiRL experts into one task-conditioned policy; BC+MAML's MAML over the BC policy.

pub mod bc_pearl;
pub mod maml;
pub mod mtrl;
pub mod pearl;
pub mod pearl_meta;

pub use bc_pearl::BcPearlSettings;
pub use maml::{
    AdaptationConfig, BC_MAML_ARTEFACT, BcMamlConfig, BcMamlError, BcMamlReport, BcMamlRow,
    BcMamlSettings, MamlLearner, bc_maml_meta_train, load_bc_maml_artefact, run_bc_maml_meta,
};
pub use mtrl::{
    Expert, MTRL_ARTEFACT, MtrlDistillConfig, MtrlError, MtrlReport, MtrlRow, MtrlSettings,
    distill, load_mtrl_artefact, mean_task_vector,
};
pub use pearl::{ContextEncoder, PearlAgent, PearlConfig, PearlStats, product_of_gaussians};
pub use pearl_meta::{
    PEARL_ARTEFACT, PearlMetaConfig, PearlMetaError, PearlMetaReport, PearlMetaRow,
    PearlMetaSettings, TrainingTasks, load_pearl_artefact, pearl_meta_train, run_pearl_meta,
};
