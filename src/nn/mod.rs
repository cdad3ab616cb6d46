//! Neural networks on libtorch (through `tch`).
//!
//! The engine is chosen here once: the device at run time (CUDA when present, else CPU) and
//! the intra-op thread count from the config, so every network of the pipeline agrees.

mod device;

pub use device::{Backend, DevicePreference, select_device};
