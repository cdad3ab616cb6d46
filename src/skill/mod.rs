//! Phase 1 of SiMPL: skill extraction from the offline data (SPiRL's closed-loop skill model).

mod batches;
pub mod bc;
pub mod eval;
mod frozen;
pub mod image;
mod model;
mod train;

pub use bc::{BC_ARTEFACT, BcConfig, BcReport, BcRow, train_bc};
pub use frozen::{ARTEFACT_KIND, FrozenError, FrozenSkills, SkillSizes, export_artefact};
pub use image::ImageInput;
pub use model::{Losses, SkillConfig, SkillModel};
pub use train::{
    MetricRow, SkillError, SkillTrainReport, Split, TrainedModel, load_trained_model, train_skills,
};
