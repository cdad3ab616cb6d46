//! The policies RL optimises: SiMPL's residual policy over skills on top of the frozen skill
//! prior, and SAC's tanh-Gaussian policy over raw actions.

use std::rc::Rc;

use tch::nn::{self, Module};
use tch::{Device, Tensor};

use crate::nn::seeding::standard_normal;
use crate::nn::{DiagGaussian, ReluMlp, TanhGaussian};
use crate::rng::Rng;
use crate::skill::FrozenSkills;

/// π(z | s, e) = N(μ_p + Δμ, 0.001 + softplus(softplus⁻¹(σ_p) + Δρ)), with (μ_p, σ_p) from
/// the frozen prior p(z | s) and (Δμ, Δρ) from an MLP on [s, e] (SiMPL's
/// `PriorResidualNormalMLPPolicy`; with no e it is SPiRL's policy as run inside SiMPL).
/// The MLP's output layer starts at zero, so π starts exactly at the prior.
pub struct PriorResidualPolicy {
    /// The residual MLP's weights (the frozen prior is not in it).
    pub vs: nn::VarStore,
    mlp: ReluMlp,
    prior: Rc<FrozenSkills>,
    state_dim: i64,
    input: i64,
    hidden: Vec<i64>,
    /// Width of the skill z.
    pub z_dim: i64,
}

impl PriorResidualPolicy {
    /// `extra` is the width appended to the state (the task embedding e; 0 for SPiRL).
    pub fn new(prior: Rc<FrozenSkills>, extra: usize, hidden: &[i64], device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let (s, z) = (prior.sizes.state_dim as i64, prior.sizes.z_dim as i64);
        let mut mlp = ReluMlp::new(&(vs.root() / "residual"), s + extra as i64, hidden, 2 * z);
        mlp.zero_output();
        PriorResidualPolicy {
            vs,
            mlp,
            prior,
            state_dim: s,
            input: s + extra as i64,
            hidden: hidden.to_vec(),
            z_dim: z,
        }
    }

    /// The width appended to the state (the task embedding; 0 for SPiRL).
    pub fn extra(&self) -> usize {
        (self.input - self.state_dim) as usize
    }

    /// The residual MLP's hidden widths.
    pub fn hidden(&self) -> &[i64] {
        &self.hidden
    }

    /// The prior p(z | s) for inputs [B, S + E] (only the state part is seen).
    pub fn prior(&self, x: &Tensor) -> DiagGaussian {
        self.prior.prior(&x.narrow(1, 0, self.state_dim))
    }

    /// π(z | x) for inputs [B, S + E].
    pub fn dist(&self, x: &Tensor) -> DiagGaussian {
        self.dist_and_prior(x).0
    }

    /// π(· | x) and the prior p(· | s) it sits on, from one evaluation of the prior network
    /// (an update needs both for its KL; the prior is the deepest network of the update).
    pub fn dist_and_prior(&self, x: &Tensor) -> (DiagGaussian, DiagGaussian) {
        let p = self.prior(x);
        let out = self.mlp.forward(x);
        (Self::on_prior(&p, &out), p)
    }

    /// π(· | x) and the prior with the residual MLP's weights replaced by `params` (as
    /// [`PriorResidualPolicy::parameters`] lists them): MAML's adapted policies.
    pub fn dist_and_prior_with(
        &self,
        x: &Tensor,
        params: &[Tensor],
    ) -> (DiagGaussian, DiagGaussian) {
        let p = self.prior(x);
        (self.dist_on_prior(x, &p, params), p)
    }

    /// π(· | x) on an already computed prior p(· | s), with the residual weights `params`.
    pub fn dist_on_prior(
        &self,
        x: &Tensor,
        prior: &DiagGaussian,
        params: &[Tensor],
    ) -> DiagGaussian {
        Self::on_prior(prior, &self.mlp.forward_with(x, params))
    }

    /// The residual MLP's weights and biases, input layer first.
    pub fn parameters(&self) -> Vec<Tensor> {
        self.mlp.parameters()
    }

    fn on_prior(p: &DiagGaussian, out: &Tensor) -> DiagGaussian {
        let parts = out.chunk(2, -1);
        let mean = &p.mean + &parts[0];
        let std = (p.std().expm1().log() + &parts[1]).softplus() + 0.001;
        DiagGaussian::new(mean, &std)
    }

    /// z = μ + σ·eps, without gradients (for rollouts).
    pub fn act(&self, x: &Tensor, eps: &Tensor) -> Tensor {
        tch::no_grad(|| self.dist(x).sample_with(eps))
    }
}

/// SAC's policy: tanh(N(μ(s), σ(s))) with log σ clamped to [−10, 2].
pub struct TanhGaussianPolicy {
    /// The policy network's weights.
    pub vs: nn::VarStore,
    mlp: ReluMlp,
    /// Width of the raw action.
    pub action_dim: i64,
}

impl TanhGaussianPolicy {
    /// A policy with a ReLU MLP of `hidden` widths from state to (μ, log σ).
    pub fn new(state_dim: usize, action_dim: usize, hidden: &[i64], device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let mlp = ReluMlp::new(
            &(vs.root() / "policy"),
            state_dim as i64,
            hidden,
            2 * action_dim as i64,
        );
        TanhGaussianPolicy {
            vs,
            mlp,
            action_dim: action_dim as i64,
        }
    }

    /// Initialised as rlkit's `TanhGaussianPolicy`: hidden layers by rlkit's rule, the mean
    /// and log σ heads U(±1e-3) (see [`ReluMlp::rlkit_init`]).
    pub fn rlkit_init(&mut self) {
        self.mlp.rlkit_init(1e-3);
    }

    /// The network's layers, input first (for tests of the initialisation).
    pub fn layer_tensors(&self) -> Vec<(Tensor, Option<Tensor>)> {
        self.mlp.layer_tensors()
    }

    /// π(· | s) for states [B, S].
    pub fn dist(&self, s: &Tensor) -> TanhGaussian {
        TanhGaussian {
            base: DiagGaussian::from_params(&self.mlp.forward(s)),
        }
    }

    /// tanh(μ + σ·eps), without gradients.
    pub fn act(&self, s: &Tensor, eps: &Tensor) -> Tensor {
        tch::no_grad(|| self.dist(s).base.sample_with(eps).tanh())
    }

    /// One action for one observation, the noise drawn from `noise`: state and noise go to the
    /// policy's device, the action comes back to the host.
    pub fn act_one(&self, obs: &[f64], noise: &mut Rng) -> Vec<f64> {
        let device = self.vs.device();
        let s = Tensor::from_slice(&obs.iter().map(|&v| v as f32).collect::<Vec<_>>())
            .reshape([1, -1])
            .to_device(device);
        let eps = standard_normal(&[1, self.action_dim], noise, device);
        let action = self.act(&s, &eps).to_device(Device::Cpu).flatten(0, -1);
        Vec::<f32>::try_from(action)
            .expect("f32 actions")
            .into_iter()
            .map(f64::from)
            .collect()
    }
}
