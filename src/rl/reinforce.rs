//! REINFORCE (Williams, 1992) as MAML's inner step runs it (rllab's vanilla policy gradient,
//! which the original MAML-RL builds on):
//!
//! - returns to go R_t = Σ_{k ≥ t} γ^{k−t} r_k, per episode;
//! - a linear feature baseline b(s_t, t) = wᵀφ(s_t, t), φ = [clip(s, ±10), clip(s, ±10)², t/100,
//!   (t/100)², (t/100)³, 1], fitted by ridge regression (λ = 1e-5, ×10 while the solve is not
//!   finite) to the returns of the batch it scores;
//! - advantages A_t = R_t − b(s_t, t), centred and scaled to unit variance over the batch;
//! - the surrogate loss L(θ) = −mean_t log π_θ(a_t | s_t) · A_t, whose gradient is the
//!   policy-gradient estimate ∇J ≈ mean_t ∇ log π_θ(a_t | s_t) A_t.
//!
//! rllab fits its baseline on the batch after predicting on it (so a batch is scored by the
//! previous batch's fit); here the baseline is fitted on the batch itself, as later MAML
//! implementations do, so an inner step depends on its own episodes only.

#![warn(missing_docs)]

use nalgebra::{DMatrix, DVector};
use tch::Tensor;

/// One episode's states and (possibly shaped) rewards, in time order.
#[derive(Debug, Clone, Default)]
pub struct Path {
    /// Observations s_t.
    pub states: Vec<Vec<f32>>,
    /// Rewards r_t.
    pub rewards: Vec<f32>,
}

/// R_t = Σ_{k ≥ t} γ^{k−t} r_k.
pub fn returns_to_go(rewards: &[f32], gamma: f64) -> Vec<f32> {
    let mut out = vec![0.0f32; rewards.len()];
    let mut acc = 0.0f64;
    for t in (0..rewards.len()).rev() {
        acc = f64::from(rewards[t]) + gamma * acc;
        out[t] = acc as f32;
    }
    out
}

fn features(s: &[f32], t: usize) -> Vec<f64> {
    let clipped: Vec<f64> = s.iter().map(|&v| f64::from(v).clamp(-10.0, 10.0)).collect();
    let al = t as f64 / 100.0;
    clipped
        .iter()
        .copied()
        .chain(clipped.iter().map(|v| v * v))
        .chain([al, al * al, al * al * al, 1.0])
        .collect()
}

/// The linear feature baseline, fitted to the returns of `paths`; its predictions, episode
/// by episode.
pub fn linear_baseline(paths: &[Path], returns: &[Vec<f32>]) -> Vec<Vec<f32>> {
    let rows: Vec<Vec<f64>> = paths
        .iter()
        .flat_map(|p| p.states.iter().enumerate().map(|(t, s)| features(s, t)))
        .collect();
    let n = rows.len();
    if n == 0 {
        return paths.iter().map(|_| Vec::new()).collect();
    }
    let d = rows[0].len();
    let x = DMatrix::from_fn(n, d, |i, j| rows[i][j]);
    let y = DVector::from_iterator(n, returns.iter().flatten().map(|&r| f64::from(r)));
    let xtx = x.transpose() * &x;
    let xty = x.transpose() * &y;
    let mut reg = 1e-5;
    let mut w = DVector::zeros(d);
    for _ in 0..5 {
        let a = &xtx + DMatrix::identity(d, d) * reg;
        if let Some(sol) = a.lu().solve(&xty)
            && sol.iter().all(|v| v.is_finite())
        {
            w = sol;
            break;
        }
        reg *= 10.0;
    }
    let mut i = 0;
    paths
        .iter()
        .map(|p| {
            p.states
                .iter()
                .map(|_| {
                    let v = x.row(i).dot(&w.transpose()) as f32;
                    i += 1;
                    v
                })
                .collect()
        })
        .collect()
}

/// Advantages over every step of `paths`, flattened in path order: returns to go minus the
/// batch's linear baseline, centred and scaled to unit variance (rllab's `center_adv`).
pub fn advantages(paths: &[Path], gamma: f64) -> Vec<f32> {
    let returns: Vec<Vec<f32>> = paths
        .iter()
        .map(|p| returns_to_go(&p.rewards, gamma))
        .collect();
    let baseline = linear_baseline(paths, &returns);
    let raw: Vec<f64> = returns
        .iter()
        .zip(&baseline)
        .flat_map(|(r, b)| r.iter().zip(b).map(|(&r, &b)| f64::from(r - b)))
        .collect();
    center(&raw)
}

/// (x − mean) / (std + 1e-8), as rllab centres advantages.
pub fn center(raw: &[f64]) -> Vec<f32> {
    let n = raw.len().max(1) as f64;
    let mean = raw.iter().sum::<f64>() / n;
    let std = (raw.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
    raw.iter()
        .map(|v| ((v - mean) / (std + 1e-8)) as f32)
        .collect()
}

/// L(θ) = −mean(log π_θ(a | s) · A): its gradient is the REINFORCE estimate of −∇J.
pub fn reinforce_loss(log_prob: &Tensor, advantages: &Tensor) -> Tensor {
    -(log_prob * advantages).mean(log_prob.kind())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::gaussian::DiagGaussian;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn returns_to_go_discount_the_future() {
        let r = returns_to_go(&[1.0, 0.0, 2.0], 0.5);
        assert_eq!(r, vec![1.5, 1.0, 2.0]);
    }

    #[test]
    fn the_baseline_fits_returns_that_are_linear_in_its_features() {
        // R = 3 + 2·s₀ − s₁² is in the span of φ, so the fit is exact.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let paths: Vec<Path> = (0..4)
            .map(|_| Path {
                states: (0..20)
                    .map(|_| {
                        let a: f64 = StandardNormal.sample(&mut rng);
                        let b: f64 = StandardNormal.sample(&mut rng);
                        vec![a as f32, b as f32]
                    })
                    .collect(),
                rewards: vec![0.0; 20],
            })
            .collect();
        let returns: Vec<Vec<f32>> = paths
            .iter()
            .map(|p| {
                p.states
                    .iter()
                    .map(|s| 3.0 + 2.0 * s[0] - s[1] * s[1])
                    .collect()
            })
            .collect();
        let fit = linear_baseline(&paths, &returns);
        for (f, r) in fit.iter().flatten().zip(returns.iter().flatten()) {
            assert!((f - r).abs() < 1e-3, "{f} vs {r}");
        }
        let a = center(&[1.0, 2.0, 3.0]);
        assert!((a.iter().sum::<f32>()).abs() < 1e-6);
        assert!((a[2] - 1.2247449).abs() < 1e-5);
    }

    /// J(μ) = E_{a ~ N(μ, σ²)}[−(a − c)²] on a one-step bandit: the REINFORCE estimate of dJ/dμ
    /// (the gradient of −L with raw rewards as advantages) matches a central finite difference
    /// of J, each J estimated with the same noise (common random numbers).
    #[test]
    fn reinforce_matches_a_finite_difference_on_a_bandit() {
        let (c, sigma, mu0) = (0.7f64, 0.5f64, -0.3f64);
        let n = 200_000;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let eps: Vec<f32> = (0..n)
            .map(|_| StandardNormal.sample(&mut rng))
            .map(|v: f64| v as f32)
            .collect();
        let eps = Tensor::from_slice(&eps).reshape([n as i64, 1]);
        let reward = |a: &Tensor| -(a - c).square().squeeze_dim(-1);
        let j = |mu: f64| {
            reward(&(&eps * sigma + mu))
                .mean(tch::Kind::Float)
                .double_value(&[])
        };
        let h = 1e-2;
        let finite_difference = (j(mu0 + h) - j(mu0 - h)) / (2.0 * h);

        let mu = Tensor::from_slice(&[mu0 as f32]).set_requires_grad(true);
        let pi = DiagGaussian::new(
            mu.reshape([1, 1]).expand([n as i64, 1], false),
            &Tensor::full([n as i64, 1], sigma, (tch::Kind::Float, tch::Device::Cpu)),
        );
        let actions = tch::no_grad(|| pi.sample_with(&eps));
        let adv = tch::no_grad(|| reward(&actions));
        let loss = reinforce_loss(&pi.log_prob(&actions), &adv);
        let grad = -Tensor::run_backward(&[loss], &[&mu], false, false)[0].double_value(&[0]);
        let exact = -2.0 * (mu0 - c);
        assert!(
            (finite_difference - exact).abs() < 1e-3,
            "{finite_difference}"
        );
        // The score-function estimate's standard error here is about 0.01.
        assert!(
            (grad - finite_difference).abs() < 0.05,
            "REINFORCE {grad} vs finite difference {finite_difference}"
        );
    }
}
