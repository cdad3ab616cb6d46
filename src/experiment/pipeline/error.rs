//! Why a stage of `simpl run` failed.

use std::path::PathBuf;

/// Why a stage of `simpl run` failed.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The expert stage's environment failed.
    #[error("expert stage: {0}")]
    Expert(#[from] crate::experiment::expert::ExpertError),
    /// The run directory or its files cannot be written.
    #[error(transparent)]
    RunDir(#[from] crate::experiment::run_dir::RunDirError),
    /// The maze dataset's settings or generator failed.
    #[error("data stage: {0}")]
    MazeData(#[from] crate::data::maze::MazeDataError),
    /// The kitchen dataset's settings or generator failed.
    #[error("data stage: {0}")]
    KitchenData(#[from] crate::data::kitchen::KitchenDataError),
    /// The ant dataset's settings failed.
    #[error("data stage: {0}")]
    AntData(#[from] crate::data::ant::AntDataError),
    /// The ant dataset's controller could not be loaded.
    #[error("data stage: {0}")]
    AntController(#[from] crate::experiment::ant_controller::ControllerError),
    /// The data stage's worker pool could not be started.
    #[error("data stage: cannot start {threads} worker threads (`data_threads`)")]
    Threads {
        /// The preset's `data_threads`.
        threads: usize,
        /// Why rayon refused.
        #[source]
        source: rayon::ThreadPoolBuildError,
    },
    /// Writing the dataset's shards failed.
    #[error(transparent)]
    Generate(#[from] crate::data::GenerateError),
    /// The dataset cannot be read back for phase 1.
    #[error(transparent)]
    Dataset(#[from] crate::data::DataError),
    /// The preset does not fit what a stage found (a dataset of another environment).
    #[error(transparent)]
    Preset(#[from] crate::experiment::preset::PresetError),
    /// Phase 1 (skill training) failed.
    #[error(transparent)]
    Skills(#[from] crate::skill::SkillError),
    /// The skills artefact cannot be loaded.
    #[error(transparent)]
    Frozen(#[from] crate::skill::FrozenError),
    /// The skill evaluation stage failed.
    #[error(transparent)]
    SkillEval(#[from] crate::experiment::skills::SkillEvalError),
    /// A target-task run (SiMPL, SPiRL or SAC) failed.
    #[error(transparent)]
    Target(#[from] crate::experiment::target::TargetError),
    /// The target curves' table or figure cannot be written.
    #[error(transparent)]
    Curves(#[from] crate::plot::OutputError),
    /// Phase 2 (meta-training) failed.
    #[error("meta-training stage: {0}")]
    Meta(#[from] crate::meta::MetaError),
    /// PEARL's meta-training failed.
    #[error("pearl-meta stage: {0}")]
    PearlMeta(#[from] Box<crate::baselines::PearlMetaError>),
    /// MTRL's distillation failed.
    #[error("mtrl-distill stage: {0}")]
    Mtrl(#[from] Box<crate::baselines::MtrlError>),
    /// BC+MAML's meta-training failed.
    #[error("bc-maml-meta stage: {0}")]
    BcMaml(#[from] Box<crate::baselines::BcMamlError>),
    /// The kitchen task list the report labels its tables with cannot be read.
    #[error("report: {0}")]
    TaskList(#[from] crate::env::kitchen::TaskFileError),
    /// A stage's `timing.json` cannot be read or written.
    #[error("stage timing: {0}")]
    Timing(#[from] crate::experiment::timing::TimingError),
    /// A stage running on its own thread panicked.
    #[error("{what} panicked: {message}")]
    Panicked {
        /// Which stage.
        what: &'static str,
        /// The panic's message.
        message: String,
    },
    /// Meta-training and SPiRL, running side by side, both failed.
    #[error("meta-training failed: {meta}; SPiRL beside it failed too: {spirl}")]
    Both {
        /// Meta-training's error.
        meta: Box<PipelineError>,
        /// SPiRL's error.
        spirl: Box<PipelineError>,
    },
    /// SPiRL, running beside meta-training, failed (meta-training finished).
    #[error("SPiRL beside meta-training: {0}")]
    Beside(Box<PipelineError>),
    /// The stages have `simpl` but not `meta`, and the run has no meta artefact to start from.
    #[error(
        "stages: \"simpl\" without \"meta\" starts from the run's {path}, which is not there: add \"meta\" before \"simpl\", or put a meta-trained artefact there"
    )]
    MissingMeta {
        /// Where the artefact should be.
        path: PathBuf,
    },
    /// A baseline's stage runs without the stage that makes its artefact, and the run does not
    /// have that artefact.
    #[error(
        "stages: \"{stage}\" without \"{maker}\" starts from the run's {path}, which is not there: add \"{maker}\" before it"
    )]
    MissingArtefact {
        /// The stage that needs the artefact.
        stage: String,
        /// The stage that makes it.
        maker: String,
        /// Where the artefact should be.
        path: PathBuf,
    },
    /// A finished stage's record cannot be read back.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The report cannot be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
}
