//! Device and thread selection for libtorch.

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

/// Puts libtorch on one thread for the rest of the process; every RL loop calls it. Their
/// batches are small, two threads stall whenever anything else holds a core, and one fixed
/// count keeps results independent of the machine (measurements: docs/performance.md).
pub fn one_torch_thread() {
    tch::set_num_threads(1);
}

/// Which device the user asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum DevicePreference {
    /// CUDA if libtorch sees a GPU, else CPU.
    #[default]
    Auto,
    /// The CPU, even if a GPU is present.
    Cpu,
    /// CUDA device 0; an error if libtorch sees none.
    Cuda,
}

/// Why the requested device cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum DeviceError {
    /// `cuda` was requested and libtorch sees no CUDA device.
    #[error("device `cuda` was requested but libtorch sees no CUDA device")]
    NoCuda,
}

/// Resolves the preference and sets libtorch's intra-op thread count (`threads` = 0 keeps
/// libtorch's default).
pub fn select_device(pref: DevicePreference, threads: usize) -> Result<Device, DeviceError> {
    if threads > 0 {
        tch::set_num_threads(threads as i32);
    }
    match pref {
        DevicePreference::Cpu => Ok(Device::Cpu),
        DevicePreference::Auto => Ok(Device::cuda_if_available()),
        DevicePreference::Cuda if tch::Cuda::is_available() => Ok(Device::Cuda(0)),
        DevicePreference::Cuda => Err(DeviceError::NoCuda),
    }
}

/// What the linked libtorch provides, checked by running a small computation on it.
#[derive(Debug, Clone, Serialize)]
pub struct Backend {
    /// The device tensors run on, as tch prints it (`Cpu`, `Cuda(0)`).
    pub device: String,
    /// CUDA devices libtorch sees.
    pub cuda_devices: i64,
    /// libtorch's intra-op thread count.
    pub threads: i64,
    /// Σ (A·2I)² for A = [[1, 2, 3], [4, 5, 6], [7, 8, 9]], computed by libtorch: 4 × 285 = 1140.
    pub check_value: f64,
}

impl Backend {
    /// Runs the check computation on `device` and records what libtorch reports.
    pub fn probe(device: Device) -> Self {
        let a = Tensor::from_slice(&[1f32, 2., 3., 4., 5., 6., 7., 8., 9.])
            .reshape([3, 3])
            .to_device(device);
        let b = Tensor::eye(3, (Kind::Float, device)) * 2.0;
        let check_value = a
            .matmul(&b)
            .pow_tensor_scalar(2)
            .sum(Kind::Float)
            .double_value(&[]);
        Backend {
            device: format!("{device:?}"),
            cuda_devices: tch::Cuda::device_count(),
            threads: tch::get_num_threads() as i64,
            check_value,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn libtorch_links_and_computes() {
        let device = select_device(DevicePreference::Cpu, 1).unwrap();
        let backend = Backend::probe(device);
        // Σ (2A)² = 4 × (1 + 4 + ... + 81) = 1140.
        assert!((backend.check_value - 1140.0).abs() < 1e-9, "{backend:?}");
        assert_eq!(backend.threads, 1);
    }
}
