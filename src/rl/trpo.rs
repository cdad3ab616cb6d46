//! Trust-region policy optimisation's step (Schulman et al., 2015), as rllab's conjugate-gradient
//! optimiser takes it for MAML's outer loop:
//!
//! minimise L(θ) subject to KL(θ) ≤ δ, with g = ∇L(θ₀) and H the Hessian of the KL at θ₀
//! (the Fisher matrix; KL(θ₀) = 0 and ∇KL(θ₀) = 0):
//!
//! - s ≈ H⁻¹g by `cg_iters` steps of conjugate gradient on (H + `damping`·I), each product Hv
//!   exact by double back-propagation (Pearlmutter's trick: Hv = ∇(∇KL · v));
//! - the full step Δ = √(2δ / (sᵀHs)) · s, the largest step along s whose quadratic KL model
//!   reaches δ;
//! - a backtracking line search θ = θ₀ − βᵏΔ, β = `backtrack_ratio`, k = 0 … `max_backtracks`
//!   − 1: the first θ with L(θ) < L(θ₀) and KL(θ) ≤ δ is taken; if none is, θ stays θ₀.
//!
//! rllab's defaults: 10 CG iterations, damping 1e-5, β = 0.8, 15 backtracks; MAML's δ = 0.01.
//! Where this departs from the optimiser MAML's `maml_trpo` builds: its Hessian-vector products
//! are finite differences of ∇KL (rllab's `FiniteDifferenceHvp`), here they are exact; a
//! non-finite full step is not replaced by a step of 1 (every trial then fails and θ stays);
//! and CG tests its residual before each iteration, not after it (which differs only when g ≈ 0).

#![warn(missing_docs)]

use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

use crate::config::InvalidField;

/// The step's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrpoConfig {
    /// δ, the bound on the mean KL between the old and the new policy (MAML: 0.01).
    pub max_kl: f64,
    /// Conjugate-gradient iterations.
    pub cg_iters: usize,
    /// Added to H's diagonal in conjugate gradient.
    pub damping: f64,
    /// β, the line search's shrink factor.
    pub backtrack_ratio: f64,
    /// Step sizes the line search tries.
    pub max_backtracks: usize,
}

impl Default for TrpoConfig {
    fn default() -> Self {
        TrpoConfig {
            max_kl: 0.01,
            cg_iters: 10,
            damping: 1e-5,
            backtrack_ratio: 0.8,
            max_backtracks: 15,
        }
    }
}

impl TrpoConfig {
    /// Rejects settings the step cannot run with, naming the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        if !(self.max_kl.is_finite() && self.max_kl > 0.0) {
            return Err(InvalidField::new("max_kl", "must be positive"));
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return Err(InvalidField::new("damping", "must be 0 or more"));
        }
        if !(self.backtrack_ratio > 0.0 && self.backtrack_ratio < 1.0) {
            return Err(InvalidField::new("backtrack_ratio", "must lie in (0, 1)"));
        }
        for (field, n) in [
            ("cg_iters", self.cg_iters),
            ("max_backtracks", self.max_backtracks),
        ] {
            if n == 0 {
                return Err(InvalidField::new(field, "must be at least 1"));
            }
        }
        Ok(())
    }
}

/// What one step did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TrpoStats {
    /// L(θ₀).
    pub loss_before: f64,
    /// L at the accepted θ (L(θ₀) when no step was accepted).
    pub loss_after: f64,
    /// KL(θ₀ ‖ θ) at the accepted θ.
    pub kl: f64,
    /// The line search's k at the accepted θ (`max_backtracks` when none was accepted).
    pub backtracks: usize,
    /// Whether θ moved.
    pub accepted: bool,
}

fn flat(ts: &[Tensor]) -> Tensor {
    Tensor::cat(&ts.iter().map(|t| t.flatten(0, -1)).collect::<Vec<_>>(), 0)
}

fn dot(a: &Tensor, b: &Tensor) -> f64 {
    (a * b).sum(Kind::Double).double_value(&[])
}

/// Solves A x = b for a symmetric positive-definite A given as its product `av`, by
/// `iters` steps of conjugate gradient from x = 0 (stopping early once rᵀr < 1e-10).
pub fn conjugate_gradient(
    av: &mut dyn FnMut(&Tensor) -> Tensor,
    b: &Tensor,
    iters: usize,
) -> Tensor {
    let mut x = b.zeros_like();
    let mut r = b.copy();
    let mut p = b.copy();
    let mut rr = dot(&r, &r);
    for _ in 0..iters {
        if rr < 1e-10 {
            break;
        }
        let ap = av(&p);
        let alpha = rr / dot(&p, &ap);
        x += &p * alpha;
        r -= &ap * alpha;
        let rr_new = dot(&r, &r);
        p = &r + &p * (rr_new / rr);
        rr = rr_new;
    }
    x
}

/// Writes the flat vector `v` into `params`, in place (outside autograd).
fn set_flat(params: &[Tensor], v: &Tensor) {
    tch::no_grad(|| {
        let mut at = 0;
        for p in params {
            let n = p.numel() as i64;
            let mut p = p.shallow_clone();
            p.copy_(&v.narrow(0, at, n).view_as(&p));
            at += n;
        }
    });
}

/// One TRPO step on `params` (leaf tensors with gradients), which `objective` reads: it
/// returns (L(θ), KL(π_θ₀ ‖ π_θ)), π_θ₀ fixed when the step starts (KL 0 at θ₀), from one
/// evaluation, so that work both share (MAML's inner steps) is done once per trial.
pub fn trpo_step(
    params: &[Tensor],
    objective: &mut dyn FnMut() -> (Tensor, Tensor),
    c: &TrpoConfig,
) -> TrpoStats {
    let (l0, kl0) = objective();
    let loss_before = l0.double_value(&[]);
    // Both graphs are kept: the Hessian-vector products below go back through them.
    let kl_grads = flat(&Tensor::run_backward(&[kl0], params, true, true));
    let g = flat(&Tensor::run_backward(&[&l0], params, true, false));
    let mut fvp = |v: &Tensor| {
        let gv = (&kl_grads * v).sum(Kind::Float);
        flat(&Tensor::run_backward(&[gv], params, true, false)) + v * c.damping
    };
    let s = conjugate_gradient(&mut fvp, &g, c.cg_iters);
    let shs = dot(&s, &fvp(&s));
    let full = &s * (2.0 * c.max_kl / (shs + 1e-8)).sqrt();
    let theta0 = tch::no_grad(|| flat(params).copy());
    for k in 0..c.max_backtracks {
        let ratio = c.backtrack_ratio.powi(k as i32);
        set_flat(params, &(&theta0 - &full * ratio));
        // Not under `no_grad`: a loss may itself differentiate (MAML's inner step).
        let (l, d) = objective();
        let (l, d) = (l.double_value(&[]), d.double_value(&[]));
        if l.is_finite() && d.is_finite() && l < loss_before && d <= c.max_kl {
            return TrpoStats {
                loss_before,
                loss_after: l,
                kl: d,
                backtracks: k,
                accepted: true,
            };
        }
    }
    set_flat(params, &theta0);
    TrpoStats {
        loss_before,
        loss_after: loss_before,
        kl: 0.0,
        backtracks: c.max_backtracks,
        accepted: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::gaussian::DiagGaussian;
    use tch::Device;

    #[test]
    fn conjugate_gradient_solves_a_positive_definite_system() {
        let a =
            Tensor::from_slice(&[4.0f64, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 2.0]).reshape([3, 3]);
        let b = Tensor::from_slice(&[1.0f64, 2.0, 3.0]);
        let x = conjugate_gradient(&mut |v| a.mv(v), &b, 3);
        let residual = (a.mv(&x) - &b).abs().max().double_value(&[]);
        assert!(residual < 1e-9, "residual {residual}");
    }

    /// A Gaussian policy over one action with state-independent mean θ_μ and log σ θ_σ, and
    /// the surrogate −E[ratio · A] with A = a on samples of the old policy (it pays to move
    /// the mean up): the step keeps KL ≤ δ, moves to the trust region's edge (the surrogate is
    /// linear, so the full step is taken) and lowers the surrogate.
    #[test]
    fn the_step_respects_its_kl_bound_and_improves_the_surrogate() {
        tch::manual_seed(3);
        let n = 4096;
        let mu = Tensor::zeros([1], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        let log_std = Tensor::zeros([1], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        let params = [mu.shallow_clone(), log_std.shallow_clone()];
        let dist = |mu: &Tensor, ls: &Tensor| DiagGaussian {
            mean: mu.reshape([1, 1]).expand([n, 1], false),
            log_std: ls.reshape([1, 1]).expand([n, 1], false),
        };
        let old = tch::no_grad(|| dist(&mu.copy(), &log_std.copy()));
        let actions = tch::no_grad(|| old.rsample());
        let old_logp = old.log_prob(&actions);
        let adv = actions.squeeze_dim(-1);
        let c = TrpoConfig::default();
        let loss = || {
            let ratio = (dist(&mu, &log_std).log_prob(&actions) - &old_logp).exp();
            -(ratio * &adv).mean(Kind::Float)
        };
        let kl = || old.kl(&dist(&mu, &log_std)).mean(Kind::Float);
        let stats = trpo_step(&params, &mut || (loss(), kl()), &c);
        assert!(stats.accepted);
        assert!(stats.loss_after < stats.loss_before - 0.05, "{stats:?}");
        let kl_now = tch::no_grad(|| kl().double_value(&[]));
        assert!(kl_now <= c.max_kl + 1e-9, "KL {kl_now}");
        assert!(
            kl_now > 0.5 * c.max_kl,
            "KL {kl_now}: the step stopped short"
        );
        assert!(mu.double_value(&[0]) > 0.05);

        // A bound ten times tighter: a smaller step, still inside it.
        let before = mu.double_value(&[0]);
        let tight = TrpoConfig { max_kl: 0.001, ..c };
        let old2 = tch::no_grad(|| dist(&mu.copy(), &log_std.copy()));
        let kl2 = || old2.kl(&dist(&mu, &log_std)).mean(Kind::Float);
        let s2 = trpo_step(&params, &mut || (loss(), kl2()), &tight);
        let moved = mu.double_value(&[0]) - before;
        assert!(
            s2.kl <= tight.max_kl + 1e-9 && moved > 0.0 && moved < before,
            "{s2:?}"
        );
    }

    #[test]
    fn a_step_whose_every_trial_fails_leaves_theta_where_it_was() {
        // L = θ + 10⁴θ² and a very flat KL: the full step is ≈ 41 long and every trial of the
        // line search (down to 0.8¹⁴ of it) raises L, so θ must be restored.
        let theta = Tensor::from_slice(&[0.0f64]).set_requires_grad(true);
        let params = [theta.shallow_clone()];
        let loss = || (&theta + &theta * &theta * 1e4).sum(Kind::Double);
        let kl = || (&theta * &theta * 1e-6).sum(Kind::Double);
        let stats = trpo_step(&params, &mut || (loss(), kl()), &TrpoConfig::default());
        assert!(!stats.accepted && stats.backtracks == 15, "{stats:?}");
        assert_eq!(theta.double_value(&[0]), 0.0);
        assert_eq!(stats.loss_after, stats.loss_before);
    }

    /// The Hessian-vector product the step uses matches a finite difference of ∇KL.
    #[test]
    fn the_kl_hessian_vector_product_matches_finite_differences() {
        let theta = Tensor::from_slice(&[0.3f64, -0.2]).set_requires_grad(true);
        let kl_at = |t: &Tensor| {
            let x = t.get(0);
            let y = t.get(1);
            (&x * &x * &y * &y + (&x * 2.0).exp() + &y * &y * &y).sum(Kind::Double)
        };
        let v = Tensor::from_slice(&[0.7f64, 1.1]);
        let grads = flat(&Tensor::run_backward(
            &[kl_at(&theta)],
            &[&theta],
            true,
            true,
        ));
        let hv = flat(&Tensor::run_backward(
            &[(&grads * &v).sum(Kind::Double)],
            &[&theta],
            true,
            false,
        ));
        let grad_at = |t: &Tensor| {
            let t = t.detach().set_requires_grad(true);
            flat(&Tensor::run_backward(&[kl_at(&t)], &[&t], false, false))
        };
        let h = 1e-6;
        let fd = (grad_at(&(&theta.detach() + &v * h)) - grad_at(&(&theta.detach() - &v * h)))
            / (2.0 * h);
        let err = (hv - fd).abs().max().double_value(&[]);
        assert!(err < 1e-6, "Hv differs from the finite difference by {err}");
    }

    #[test]
    fn a_step_that_cannot_improve_is_not_taken() {
        // L(θ) = θ² at θ = 0: no descent direction, so θ stays.
        let theta = Tensor::zeros([1], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        let params = [theta.shallow_clone()];
        let loss = || (&theta * &theta).sum(Kind::Float) + 1e-3 * theta.sum(Kind::Float).abs();
        let kl = || (&theta * &theta).sum(Kind::Float);
        let stats = trpo_step(&params, &mut || (loss(), kl()), &TrpoConfig::default());
        assert!(!stats.accepted);
        assert_eq!(theta.double_value(&[0]), 0.0);
    }
}
