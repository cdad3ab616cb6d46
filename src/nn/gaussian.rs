//! Diagonal Gaussians over the last dimension, and the tanh-squashed variant of SAC.

use tch::Tensor;

/// SPiRL clamps log σ to this range wherever a network outputs one.
pub const LOG_STD_MIN: f64 = -10.0;
/// Upper end of that range.
pub const LOG_STD_MAX: f64 = 2.0;
const HALF_LOG_2PI: f64 = 0.918_938_533_204_672_7;

/// A Gaussian with independent dimensions, parameterised by its mean and log σ.
#[derive(Debug)]
pub struct DiagGaussian {
    /// The mean, [.., d].
    pub mean: Tensor,
    /// log σ, [.., d].
    pub log_std: Tensor,
}

impl DiagGaussian {
    /// From a network output [.., 2d]: the first half is the mean, the second log σ (clamped).
    pub fn from_params(params: &Tensor) -> Self {
        let chunks = params.chunk(2, -1);
        DiagGaussian {
            mean: chunks[0].shallow_clone(),
            log_std: chunks[1].clamp(LOG_STD_MIN, LOG_STD_MAX),
        }
    }

    /// From a mean and a standard deviation (not clamped: SiMPL's residual parameterisation
    /// sets σ directly).
    pub fn new(mean: Tensor, std: &Tensor) -> Self {
        DiagGaussian {
            mean,
            log_std: std.log(),
        }
    }

    /// N(0, I) of the same shape as `like`.
    pub fn standard(like: &Tensor) -> Self {
        DiagGaussian {
            mean: like.zeros_like(),
            log_std: like.zeros_like(),
        }
    }

    /// σ, from `log_std`.
    pub fn std(&self) -> Tensor {
        self.log_std.exp()
    }

    /// A reparameterised sample (differentiable in the mean and σ) with libtorch's noise.
    pub fn rsample(&self) -> Tensor {
        self.sample_with(&self.mean.randn_like())
    }

    /// A reparameterised sample from given standard-normal noise `eps` (same shape).
    pub fn sample_with(&self, eps: &Tensor) -> Tensor {
        &self.mean + self.std() * eps
    }

    /// Log density, summed over the last dimension.
    pub fn log_prob(&self, x: &Tensor) -> Tensor {
        let z = (x - &self.mean) / self.std();
        (z.square() * -0.5 - &self.log_std - HALF_LOG_2PI).sum_dim_intlist(-1, false, x.kind())
    }

    /// Entropy, summed over the last dimension.
    pub fn entropy(&self) -> Tensor {
        (&self.log_std + 0.5 + HALF_LOG_2PI).sum_dim_intlist(-1, false, self.mean.kind())
    }

    /// KL(self ‖ other) per dimension (not summed).
    pub fn kl_per_dim(&self, other: &DiagGaussian) -> Tensor {
        let var_ratio = (&self.log_std - &other.log_std).multiply_scalar(2.0).exp();
        let mean_term = ((&self.mean - &other.mean) / other.std()).square();
        (var_ratio + mean_term - 1.0) * 0.5 - (&self.log_std - &other.log_std)
    }

    /// KL(self ‖ other), summed over the last dimension.
    pub fn kl(&self, other: &DiagGaussian) -> Tensor {
        let k = self.kl_per_dim(other);
        k.sum_dim_intlist(-1, false, k.kind())
    }
}

/// A Gaussian squashed by tanh (SAC's policy): samples lie in (−1, 1).
#[derive(Debug)]
pub struct TanhGaussian {
    /// The Gaussian of the pre-squash variable u.
    pub base: DiagGaussian,
}

impl TanhGaussian {
    /// A reparameterised sample: (pre-squash u, action tanh(u)).
    pub fn rsample(&self) -> (Tensor, Tensor) {
        let u = self.base.rsample();
        let a = u.tanh();
        (u, a)
    }

    /// Log density of tanh(u), with the change-of-variables correction
    /// log |d tanh/du| = 2 (log 2 − u − softplus(−2u)), which is stable for large |u|.
    pub fn log_prob(&self, u: &Tensor) -> Tensor {
        let correction = ((-u * 2.0).softplus() + u - std::f64::consts::LN_2) * 2.0;
        self.base.log_prob(u) + correction.sum_dim_intlist(-1, false, u.kind())
    }

    /// The deterministic action tanh(mean).
    pub fn mode(&self) -> Tensor {
        self.base.mean.tanh()
    }
}
