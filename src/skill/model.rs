//! SPiRL's closed-loop skill model (phase 1 of SiMPL): a skill encoder q(z | s, a) over
//! K-step windows, a skill decoder π(a | s, z) applied at every step, and a skill prior
//! p(z | s₀) that learns which skills are likely from a state.
//!
//! With an image input (`[skills.image]`, SPiRL's `ImageClSPiRLMdl`) the three networks see
//! observations through convolutional encoders instead of states: one encodes each step's
//! stacked views for both the skill encoder's LSTM and the decoder (SPiRL's `img_encoder`),
//! the prior has its own. Observations are then [.., C, H, W] images
//! ([`crate::skill::image`]), not [.., S] states. SPiRL reads 12 frames for 11 actions and
//! runs its LSTM over all 11 (action i with frames i, i + 1), the first action never
//! reconstructed; here step t's views are frames t − 1 and t, and the LSTM, like the decoder,
//! runs over the K reconstructed actions.

use serde::{Deserialize, Serialize};
use tch::nn::{self, ModuleT};
use tch::{Device, Kind, Tensor};

use super::image::ImageInput;
use crate::config::InvalidField;
use crate::nn::init::torch_linear;
use crate::nn::{DiagGaussian, LstmEncoder, SpirlConvEncoder, SpirlMlp};

/// Sizes and training settings; defaults are SPiRL's closed-loop kitchen / SkiLD maze
/// configuration (K = 10, z = 10, 128-wide networks, decoder 6 layers, prior 7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SkillConfig {
    /// Skill horizon K (low-level steps per skill).
    pub horizon: usize,
    /// Dimension of the skill latent z.
    pub z_dim: usize,
    /// Width of the skill encoder's per-step embedding of (s, a), the LSTM's input.
    pub lstm_embed: usize,
    /// Hidden size of the skill encoder's LSTM cell.
    pub lstm_hidden: usize,
    /// Width of the encoder's per-step output (SPiRL's nz_enc).
    pub encoder_out: usize,
    /// Width of the hidden layers of the skill decoder and the skill prior.
    pub hidden: usize,
    /// Hidden layers of the skill decoder.
    pub decoder_layers: usize,
    /// Hidden layers of the skill prior.
    pub prior_layers: usize,
    /// Weight β of KL(q ‖ N(0, I)): 1e-3 maze, 5e-4 kitchen.
    pub beta: f64,
    /// Learning rate of the RAdam optimiser.
    pub lr: f64,
    /// K-step windows per training batch.
    pub batch: usize,
    /// Gradient steps to train.
    pub steps: usize,
    /// The first this many steps clip the gradient norm (SPiRL: the first 100 only).
    pub early_clip_steps: usize,
    /// The gradient-norm bound of those early steps (SPiRL: 0.001).
    pub early_clip_norm: f64,
    /// Fraction of episodes held out for validation.
    pub validation_fraction: f64,
    /// Validate every this many steps.
    pub validate_every: usize,
    /// Checkpoint every this many steps.
    pub checkpoint_every: usize,
    /// libtorch intra-op threads (0 = libtorch's default).
    pub threads: usize,
    /// Image observations instead of states (the image maze); none for state inputs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub image: Option<ImageInput>,
}

/// The widest layer (and LSTM) a skill model may have.
pub const MAX_WIDTH: usize = 1 << 14;
/// The most hidden layers of the decoder or the prior.
pub const MAX_LAYERS: usize = 1 << 8;
/// The largest skill latent.
pub const MAX_Z_DIM: usize = 1 << 12;
/// The longest skill horizon.
pub const MAX_HORIZON: usize = 1 << 12;
/// The most weights a skill model may have (about 1 GB of f32): far above the paper's 0.5M.
pub const MAX_WEIGHTS: u64 = 1 << 28;

impl SkillConfig {
    /// Checks sizes, learning rate and schedule; an error names the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        for (field, v) in [
            ("horizon", self.horizon),
            ("z_dim", self.z_dim),
            ("lstm_embed", self.lstm_embed),
            ("lstm_hidden", self.lstm_hidden),
            ("encoder_out", self.encoder_out),
            ("hidden", self.hidden),
            ("decoder_layers", self.decoder_layers),
            ("prior_layers", self.prior_layers),
            ("batch", self.batch),
            ("steps", self.steps),
            ("validate_every", self.validate_every),
            ("checkpoint_every", self.checkpoint_every),
        ] {
            if v == 0 {
                return Err(InvalidField::new(field, "must be at least 1"));
            }
        }
        // Sizes past these make networks no machine holds (an allocation failure, not an error).
        for (field, v, most) in [
            ("z_dim", self.z_dim, MAX_Z_DIM),
            ("lstm_embed", self.lstm_embed, MAX_WIDTH),
            ("lstm_hidden", self.lstm_hidden, MAX_WIDTH),
            ("encoder_out", self.encoder_out, MAX_WIDTH),
            ("hidden", self.hidden, MAX_WIDTH),
            ("decoder_layers", self.decoder_layers, MAX_LAYERS),
            ("prior_layers", self.prior_layers, MAX_LAYERS),
            ("horizon", self.horizon, MAX_HORIZON),
        ] {
            if v > most {
                return Err(InvalidField::new(
                    field,
                    format!("must be at most {most}, got {v}"),
                ));
            }
        }
        if self.batch > 1 << 16 {
            return Err(InvalidField::new(
                "batch",
                format!("must be at most {}, got {}", 1 << 16, self.batch),
            ));
        }
        // Each bound above holds alone; together they still allow ~2^36 weights.
        let weights = (self.decoder_layers + self.prior_layers) as u64
            * (self.hidden as u64).pow(2)
            + 4 * (self.lstm_hidden as u64) * (self.lstm_embed + self.lstm_hidden) as u64;
        if weights > MAX_WEIGHTS {
            return Err(InvalidField::new(
                "hidden",
                format!(
                    "the decoder, prior and LSTM would hold about {weights} weights (hidden {}, decoder_layers {}, prior_layers {}, lstm_hidden {}), over the {MAX_WEIGHTS} this harness builds",
                    self.hidden, self.decoder_layers, self.prior_layers, self.lstm_hidden
                ),
            ));
        }
        if !(self.early_clip_norm.is_finite() && self.early_clip_norm > 0.0) {
            return Err(InvalidField::new(
                "early_clip_norm",
                format!("must be positive, got {}", self.early_clip_norm),
            ));
        }
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return Err(InvalidField::new(
                "beta",
                format!("must be finite and non-negative, got {}", self.beta),
            ));
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(InvalidField::new(
                "lr",
                format!("must be positive, got {}", self.lr),
            ));
        }
        if let Some(image) = &self.image {
            image.validate()?;
        }
        if !(0.0..1.0).contains(&self.validation_fraction) {
            return Err(InvalidField::new(
                "validation_fraction",
                format!("must be in [0, 1), got {}", self.validation_fraction),
            ));
        }
        Ok(())
    }
}

impl Default for SkillConfig {
    fn default() -> Self {
        SkillConfig {
            horizon: 10,
            z_dim: 10,
            lstm_embed: 128,
            lstm_hidden: 128,
            encoder_out: 128,
            hidden: 128,
            decoder_layers: 6,
            prior_layers: 7,
            beta: 1e-3,
            lr: 1e-3,
            batch: 128,
            steps: 20_000,
            early_clip_steps: 100,
            early_clip_norm: 0.001,
            validation_fraction: 0.05,
            validate_every: 500,
            checkpoint_every: 1000,
            threads: 0,
            image: None,
        }
    }
}

/// The three networks, in one variable store.
pub struct SkillModel {
    /// The variables of all three networks (weights and BatchNorm statistics).
    pub vs: nn::VarStore,
    /// The sizes and settings the model was built with.
    pub config: SkillConfig,
    /// State (observation) dimension S.
    pub state_dim: i64,
    /// Action dimension A.
    pub action_dim: i64,
    encoder: LstmEncoder,
    encoder_head: nn::Linear,
    /// The skill decoder π(a | s, z): [s, z] → the action's mean.
    pub decoder: SpirlMlp,
    /// The skill prior p(z | s): s → the mean and log σ of z.
    pub prior: SpirlMlp,
    image: Option<ImageEncoders>,
}

/// The convolutional encoders of an image input.
struct ImageEncoders {
    /// Each step's views, for the skill encoder and the decoder (under `decoder.image`, so the
    /// frozen artefact keeps it).
    steps: SpirlConvEncoder,
    /// The first step's views, for the prior (under `prior.image`).
    prior: SpirlConvEncoder,
}

/// The loss terms of one batch (scalars).
#[derive(Debug)]
pub struct Losses {
    /// Unit-variance Gaussian NLL of the actions, mean over batch × time × action.
    pub reconstruction: Tensor,
    /// KL(q(z | s, a) ‖ N(0, I)), mean over batch and latent dims, before the β weight.
    pub kl: Tensor,
    /// The skill prior's NLL of the detached posterior sample.
    pub prior_nll: Tensor,
    /// reconstruction + β · kl + prior_nll: the loss that is backpropagated.
    pub total: Tensor,
}

const HALF_LOG_2PI: f64 = 0.918_938_533_204_672_7;

impl SkillModel {
    /// Freshly initialised skill encoder, decoder and skill prior for these sizes, on `device`.
    pub fn new(config: SkillConfig, state_dim: usize, action_dim: usize, device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let root = vs.root();
        let (a, z) = (action_dim as i64, config.z_dim as i64);
        let h = config.hidden as i64;
        let image = config.image.map(|i| {
            let (c, f, g) = (i.channels(), i.features as i64, i.filters as i64);
            ImageEncoders {
                steps: SpirlConvEncoder::new(&(&root / "decoder" / "image"), i.pixels, c, g, f),
                prior: SpirlConvEncoder::new(&(&root / "prior" / "image"), i.pixels, c, g, f),
            }
        });
        // What the networks see of a step: the state, or its images' features.
        let s = config.image.map_or(state_dim as i64, |i| i.features as i64);
        let encoder = LstmEncoder::new(
            &(&root / "encoder"),
            a + s,
            config.lstm_embed as i64,
            config.lstm_hidden as i64,
            config.encoder_out as i64,
        );
        let encoder_head =
            torch_linear(&root / "encoder" / "head", config.encoder_out as i64, 2 * z);
        let decoder = SpirlMlp::new(&(&root / "decoder"), s + z, h, config.decoder_layers, a);
        let prior = SpirlMlp::new(&(&root / "prior"), s, h, config.prior_layers, 2 * z);
        SkillModel {
            vs,
            config,
            state_dim: state_dim as i64,
            action_dim: a,
            encoder,
            encoder_head,
            decoder,
            prior,
            image,
        }
    }

    /// What the skill encoder and the decoder see of obs [B, K, ..]: the states themselves,
    /// or the features of each step's images [B, K, F].
    pub fn step_features(&self, obs: &Tensor, train: bool) -> Tensor {
        match &self.image {
            None => obs.shallow_clone(),
            Some(i) => {
                let (b, k) = (obs.size()[0], obs.size()[1]);
                i.steps
                    .forward_t(&obs.flatten(0, 1), train)
                    .reshape([b, k, -1])
            }
        }
    }

    /// q(z | s_{0:K−1}, a_{0:K−1}) from obs [B, K, ..] and actions [B, K, A].
    pub fn posterior(&self, obs: &Tensor, actions: &Tensor, train: bool) -> DiagGaussian {
        self.posterior_on(&self.step_features(obs, train), actions)
    }

    fn posterior_on(&self, features: &Tensor, actions: &Tensor) -> DiagGaussian {
        let x = Tensor::cat(&[actions, features], -1);
        let last = self.encoder.last(&x);
        DiagGaussian::from_params(&tch::nn::Module::forward(&self.encoder_head, &last))
    }

    /// p(z | s) for observations [N, ..] (states [N, S] or images [N, C, H, W]).
    pub fn prior_dist(&self, obs: &Tensor, train: bool) -> DiagGaussian {
        let x = match &self.image {
            None => obs.shallow_clone(),
            Some(i) => i.prior.forward_t(obs, train),
        };
        DiagGaussian::from_params(&self.prior.forward_t(&x, train))
    }

    /// Decoded actions for obs [B, K, ..] and one skill per window z [B, Z]: [B, K, A].
    pub fn decode(&self, obs: &Tensor, z: &Tensor, train: bool) -> Tensor {
        self.decode_on(&self.step_features(obs, train), z, train)
    }

    fn decode_on(&self, features: &Tensor, z: &Tensor, train: bool) -> Tensor {
        let (b, k) = (features.size()[0], features.size()[1]);
        let zz = z.unsqueeze(1).expand([b, k, z.size()[1]], false);
        let x = Tensor::cat(&[features, &zz], -1).reshape([b * k, -1]);
        self.decoder
            .forward_t(&x, train)
            .reshape([b, k, self.action_dim])
    }

    /// SPiRL's loss: unit-variance Gaussian NLL of the actions (mean over batch × time ×
    /// action), β · KL(q ‖ N(0, I)) averaged over batch and latent dims, and the prior's NLL of
    /// a detached posterior sample (summed over latent dims, mean over batch). `noise` is the
    /// standard-normal draw of the reparameterised sample [B, Z]; without it the posterior
    /// mean stands in for the sample (deterministic validation).
    pub fn losses(
        &self,
        obs: &Tensor,
        actions: &Tensor,
        train: bool,
        noise: Option<&Tensor>,
    ) -> Losses {
        // One pass of the step encoder serves the skill encoder and the decoder, as in SPiRL.
        let features = self.step_features(obs, train);
        let q = self.posterior_on(&features, actions);
        let z = match noise {
            Some(eps) => q.sample_with(eps),
            None => q.mean.shallow_clone(),
        };
        let recon = self.decode_on(&features, &z, train);
        let reconstruction = ((actions - recon).square() * 0.5 + HALF_LOG_2PI).mean(Kind::Float);
        let kl = q
            .kl_per_dim(&DiagGaussian::standard(&q.mean))
            .mean(Kind::Float);
        let p = self.prior_dist(&obs.select(1, 0), train);
        let prior_nll = -p.log_prob(&z.detach()).mean(Kind::Float);
        let total = &reconstruction + &kl * self.config.beta + &prior_nll;
        Losses {
            reconstruction,
            kl,
            prior_nll,
            total,
        }
    }
}
