//! Neural networks on libtorch (through `tch`).
//!
//! The engine is chosen here once: the device at run time (CUDA when present, else CPU) and
//! the intra-op thread count from the config, so every network of the pipeline agrees.
#![warn(missing_docs)]

pub mod checkpoint;
pub mod conv;
mod device;
pub mod gaussian;
pub mod host_mlp;
pub mod init;
pub mod lstm;
pub mod mlp;
pub mod optim;
pub mod seeding;
pub mod set_transformer;

pub use conv::SpirlConvEncoder;
pub use device::{Backend, DevicePreference, one_torch_thread, select_device};
pub use gaussian::{DiagGaussian, TanhGaussian};
pub use host_mlp::HostMlp;
pub use lstm::LstmEncoder;
pub use mlp::{ReluMlp, SpirlMlp};
pub use optim::Adam;
pub use set_transformer::SetTransformer;
