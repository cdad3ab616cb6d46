//! SiMPL's task encoder network: a Set Transformer (Lee et al. 2019) over a context of
//! high-level transitions, permutation invariant and defined for any set size.
//!
//! ISAB(in → 128, 32 inducing points, 4 heads) → ISAB(128 → 128) → PMA(1 seed) →
//! Linear(128, 128) → ReLU → Linear(128, 2E); attention logits scaled by √128 (the full
//! width, as SiMPL does, not the per-head width); no LayerNorm. The output is
//! q(e | c) = N(loc, 0.001 + softplus(softplus⁻¹(1) + pre)).

use tch::Tensor;
use tch::nn::{self, Module};

use super::gaussian::DiagGaussian;
use super::init::{torch_linear as linear, xavier_uniform_bound};

/// Multihead attention block: O = Q' + softmax(Q'K'ᵀ/√d) V' per head, then O + ReLU(W_o O).
#[derive(Debug)]
struct Mab {
    q: nn::Linear,
    k: nn::Linear,
    v: nn::Linear,
    o: nn::Linear,
    heads: i64,
    dim: i64,
}

impl Mab {
    fn new(path: &nn::Path, dim_q: i64, dim_k: i64, dim: i64, heads: i64) -> Self {
        assert_eq!(dim % heads, 0, "width must split evenly into heads");
        Mab {
            q: linear(path / "q", dim_q, dim),
            k: linear(path / "k", dim_k, dim),
            v: linear(path / "v", dim_k, dim),
            o: linear(path / "o", dim, dim),
            heads,
            dim,
        }
    }

    /// q [B, Nq, dq], k [B, Nk, dk] → [B, Nq, dim].
    fn forward(&self, q: &Tensor, k: &Tensor) -> Tensor {
        let (qp, kp, vp) = (self.q.forward(q), self.k.forward(k), self.v.forward(k));
        // Heads split the feature dimension; they are stacked on the batch dimension.
        let split = |t: &Tensor| Tensor::cat(&t.chunk(self.heads, -1), 0);
        let (qh, kh, vh) = (split(&qp), split(&kp), split(&vp));
        let logits = qh.matmul(&kh.transpose(1, 2)) / (self.dim as f64).sqrt();
        let attn = logits.softmax(-1, logits.kind());
        let oh = &qh + attn.matmul(&vh);
        let o = Tensor::cat(&oh.chunk(self.heads, 0), -1);
        &o + self.o.forward(&o).relu()
    }
}

/// Induced set attention block: MAB(X, MAB(I, X)) with learned inducing points I, so the
/// cost is linear in the set size.
#[derive(Debug)]
struct Isab {
    inducing: Tensor,
    to_inducing: Mab,
    from_inducing: Mab,
}

impl Isab {
    fn new(path: &nn::Path, dim_in: i64, dim: i64, heads: i64, points: i64) -> Self {
        let bound = xavier_uniform_bound(&[1, points, dim]);
        Isab {
            inducing: path.var(
                "inducing",
                &[1, points, dim],
                nn::Init::Uniform {
                    lo: -bound,
                    up: bound,
                },
            ),
            to_inducing: Mab::new(&(path / "mab0"), dim, dim_in, dim, heads),
            from_inducing: Mab::new(&(path / "mab1"), dim_in, dim, dim, heads),
        }
    }

    fn forward(&self, x: &Tensor) -> Tensor {
        let b = x.size()[0];
        let i = self.inducing.expand([b, -1, -1], false);
        let h = self.to_inducing.forward(&i, x);
        self.from_inducing.forward(x, &h)
    }
}

/// The task encoder q(e | c).
#[derive(Debug)]
pub struct SetTransformer {
    isab1: Isab,
    isab2: Isab,
    seed: Tensor,
    pool: Mab,
    head1: nn::Linear,
    head2: nn::Linear,
    /// Negative slope of the head's activation: 0 is SiMPL's ReLU.
    head_slope: f64,
    /// Width E of the task embedding e.
    pub latent: i64,
}

/// softplus⁻¹(1): the pre-activation at which the encoder's σ starts near 1.
const INV_SOFTPLUS_ONE: f64 = 0.541_324_854_612_918_1;

impl SetTransformer {
    /// SiMPL's sizes: `input` = element width, `latent` = E; hidden 128, 4 heads, 32 points.
    pub fn new(path: &nn::Path, input: i64, latent: i64) -> Self {
        Self::with_sizes(path, input, latent, 128, 4, 32)
    }

    /// A set transformer of explicit sizes: `hidden` width, `heads` attention heads, `points`
    /// inducing points per ISAB.
    pub fn with_sizes(
        path: &nn::Path,
        input: i64,
        latent: i64,
        hidden: i64,
        heads: i64,
        points: i64,
    ) -> Self {
        let bound = xavier_uniform_bound(&[1, 1, hidden]);
        SetTransformer {
            isab1: Isab::new(&(path / "isab1"), input, hidden, heads, points),
            isab2: Isab::new(&(path / "isab2"), hidden, hidden, heads, points),
            seed: path.var(
                "pma_seed",
                &[1, 1, hidden],
                nn::Init::Uniform {
                    lo: -bound,
                    up: bound,
                },
            ),
            pool: Mab::new(&(path / "pma"), hidden, hidden, hidden, heads),
            head1: linear(path / "head1", hidden, hidden),
            head2: linear(path / "head2", hidden, 2 * latent),
            head_slope: 0.0,
            latent,
        }
    }

    /// A leaky head: a ReLU head whose units all turn negative answers every context alike
    /// and passes no gradient back, for good; a small negative slope keeps it trainable.
    pub fn with_head_slope(mut self, slope: f64) -> Self {
        self.head_slope = slope;
        self
    }

    /// q(e | c) for a batch of sets [B, N, input] (all of one size N ≥ 1): a Gaussian [B, E].
    pub fn encode(&self, sets: &Tensor) -> DiagGaussian {
        let h = self.isab2.forward(&self.isab1.forward(sets));
        let b = sets.size()[0];
        let pooled = self
            .pool
            .forward(&self.seed.expand([b, -1, -1], false), &h)
            .squeeze_dim(1);
        let pre = self.head1.forward(&pooled);
        let hidden = if self.head_slope == 0.0 {
            pre.relu()
        } else {
            pre.maximum(&(&pre * self.head_slope))
        };
        let out = self.head2.forward(&hidden);
        let parts = out.chunk(2, -1);
        let std = (&parts[1] + INV_SOFTPLUS_ONE).softplus() + 0.001;
        DiagGaussian::new(parts[0].shallow_clone(), &std)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    /// With the encoder KL coefficients starting near 1e-5, nothing pulls q(e | c) back
    /// early in meta-training: it has to start near N(0, I) on maze-sized inputs.
    #[test]
    fn an_untrained_encoder_starts_near_the_prior() {
        tch::manual_seed(0);
        let vs = nn::VarStore::new(Device::Cpu);
        let st = SetTransformer::new(&vs.root(), 20, 5);
        let x = Tensor::rand([8, 1024, 20], (Kind::Float, Device::Cpu)) * 20.0;
        let q = st.encode(&x);
        let kl = Vec::<f32>::try_from(q.kl(&DiagGaussian::standard(&q.mean))).unwrap();
        assert!(kl.iter().all(|&k| k < 10.0), "initial KL {kl:?}");
    }

    /// A head whose units are all negative (dead): with SiMPL's ReLU no gradient reaches the
    /// layers below; with a leaky head it does.
    #[test]
    fn a_dead_relu_head_blocks_the_gradient_and_a_leaky_one_does_not() {
        for (slope, flows) in [(0.0, false), (0.1, true)] {
            tch::manual_seed(0);
            let vs = nn::VarStore::new(Device::Cpu);
            let st = SetTransformer::with_sizes(&vs.root(), 20, 5, 32, 4, 8).with_head_slope(slope);
            tch::no_grad(|| {
                let _ = st.head1.bs.as_ref().unwrap().shallow_clone().fill_(-1e3);
            });
            let x = Tensor::rand([2, 16, 20], (Kind::Float, Device::Cpu));
            let q = st.encode(&x);
            (q.mean.sum(Kind::Float) + q.log_std.sum(Kind::Float)).backward();
            let g = st.isab1.to_inducing.k.ws.grad();
            let reached = g.defined() && g.abs().sum(Kind::Float).double_value(&[]) > 0.0;
            assert_eq!(reached, flows, "slope {slope}");
        }
    }
}
