//! Randomness for networks without libtorch's global generator.
//!
//! libtorch has one process-wide RNG, so two trainings in parallel threads would interleave
//! their draws. Weight initialisation therefore runs under a lock with the seed set, and every
//! sampling noise during training is drawn from the caller's own ChaCha stream.

use std::sync::Mutex;

use rand_distr::{Distribution, StandardNormal};
use tch::{Device, Tensor};

use crate::rng::Rng;

static TORCH_RNG: Mutex<()> = Mutex::new(());

/// Runs `build` (typically network construction) with libtorch's generator seeded, holding a
/// process-wide lock so no other thread draws from it meanwhile.
pub fn seeded<T>(seed: u64, build: impl FnOnce() -> T) -> T {
    let _guard = TORCH_RNG.lock().unwrap_or_else(|e| e.into_inner());
    tch::manual_seed(seed as i64);
    build()
}

/// A tensor of standard-normal draws from `rng`.
pub fn standard_normal(shape: &[i64], rng: &mut Rng, device: Device) -> Tensor {
    let n: i64 = shape.iter().product();
    let values: Vec<f32> = (0..n).map(|_| StandardNormal.sample(rng)).collect();
    Tensor::from_slice(&values).reshape(shape).to_device(device)
}
