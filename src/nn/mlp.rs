//! Multi-layer perceptrons: SPiRL's layout (used by the skill decoder and prior) and a plain
//! ReLU MLP (used by SiMPL's policies and critics).

use tch::Tensor;
use tch::nn::{self, Module, ModuleT};

use super::init::{batch_norm1d, torch_linear, xavier_linear};

/// LeakyReLU with SPiRL's slope 0.2 (tch's `leaky_relu` has no slope argument). Under autograd
/// it is x times a constant per-element slope (1 or 0.2, exactly): `maximum(x, 0.2x)`'s
/// backward costs about 7× as much (docs/performance.md); the values and gradients are the same.
pub fn leaky_relu_02(x: &Tensor) -> Tensor {
    if x.requires_grad() {
        let slope = tch::no_grad(|| x.gt(0.0).to_kind(x.kind()) * 0.8 + 0.2);
        x * slope
    } else {
        x.maximum(&(x * 0.2))
    }
}

/// SPiRL's `Predictor`: Linear(in → h) + LeakyReLU(0.2), then (layers − 1) × [Linear(h → h,
/// no bias) + BatchNorm + LeakyReLU(0.2)], then Linear(h → out). `layers` counts hidden layers.
#[derive(Debug)]
pub struct SpirlMlp {
    input: nn::Linear,
    blocks: Vec<(nn::Linear, nn::BatchNorm)>,
    output: nn::Linear,
}

impl SpirlMlp {
    /// SPiRL's MLP with `layers` hidden layers of width `hidden`, Xavier-initialised as SPiRL does.
    pub fn new(path: &nn::Path, input: i64, hidden: i64, layers: usize, output: i64) -> Self {
        assert!(layers >= 1, "an MLP needs at least one hidden layer");
        SpirlMlp {
            input: xavier_linear(path / "input", input, hidden, true),
            blocks: (1..layers)
                .map(|i| {
                    let p = path / format!("block{i}");
                    (
                        xavier_linear(&p / "linear", hidden, hidden, false),
                        batch_norm1d(&p / "norm", hidden),
                    )
                })
                .collect(),
            output: xavier_linear(path / "output", hidden, output, true),
        }
    }
}

impl ModuleT for SpirlMlp {
    /// `train` selects BatchNorm's batch statistics (true) or its running averages (false).
    fn forward_t(&self, x: &Tensor, train: bool) -> Tensor {
        let mut h = leaky_relu_02(&self.input.forward(x));
        for (linear, norm) in &self.blocks {
            h = leaky_relu_02(&norm.forward_t(&linear.forward(&h), train));
        }
        self.output.forward(&h)
    }
}

/// Linear layers with ReLU between them, each initialised as PyTorch's `nn.Linear`
/// (SiMPL's `MLP`).
#[derive(Debug)]
pub struct ReluMlp {
    layers: Vec<nn::Linear>,
}

impl ReluMlp {
    /// `hidden` lists the widths of the hidden layers.
    pub fn new(path: &nn::Path, input: i64, hidden: &[i64], output: i64) -> Self {
        let mut dims = vec![input];
        dims.extend_from_slice(hidden);
        dims.push(output);
        ReluMlp {
            layers: dims
                .windows(2)
                .enumerate()
                .map(|(i, w)| torch_linear(path / format!("layer{i}"), w[0], w[1]))
                .collect(),
        }
    }
}

impl Module for ReluMlp {
    fn forward(&self, x: &Tensor) -> Tensor {
        let last = self.layers.len() - 1;
        self.layers
            .iter()
            .enumerate()
            .fold(x.shallow_clone(), |h, (i, l)| {
                let y = l.forward(&h);
                if i < last { y.relu() } else { y }
            })
    }
}

impl ReluMlp {
    /// Re-initialises every layer as rlkit (PEARL's reference, oyster) does: hidden weights
    /// U(±1/√size(0)), which for a `[out, in]` weight is 1/√fan_out (rlkit's `fanin_init`
    /// reads the first size), hidden biases 0.1, and the output layer's weight and bias
    /// U(±`last_bound`). Draws from libtorch's generator: call it under `seeding::seeded`.
    pub fn rlkit_init(&mut self, last_bound: f64) {
        let last = self.layers.len() - 1;
        tch::no_grad(|| {
            for (i, l) in self.layers.iter_mut().enumerate() {
                let b = if i < last {
                    1.0 / (l.ws.size()[0] as f64).sqrt()
                } else {
                    last_bound
                };
                let _ = l.ws.uniform_(-b, b);
                if let Some(bias) = l.bs.as_mut() {
                    if i < last {
                        let _ = bias.fill_(0.1);
                    } else {
                        let _ = bias.uniform_(-last_bound, last_bound);
                    }
                }
            }
        });
    }

    /// The layers' weights and biases, input first (for tests of the initialisation).
    pub fn layer_tensors(&self) -> Vec<(Tensor, Option<Tensor>)> {
        self.layers
            .iter()
            .map(|l| {
                (
                    l.ws.shallow_clone(),
                    l.bs.as_ref().map(Tensor::shallow_clone),
                )
            })
            .collect()
    }

    /// The forward pass with other weights in the layers' places: `params` lists each
    /// layer's weight and bias, input first, as [`ReluMlp::parameters`] gives them (MAML runs
    /// the network on adapted weights θ' that are functions of θ).
    pub fn forward_with(&self, x: &Tensor, params: &[Tensor]) -> Tensor {
        assert_eq!(
            params.len(),
            2 * self.layers.len(),
            "a weight and a bias per layer"
        );
        let last = self.layers.len() - 1;
        (0..self.layers.len()).fold(x.shallow_clone(), |h, i| {
            let y = h.linear(&params[2 * i], Some(&params[2 * i + 1]));
            if i < last { y.relu() } else { y }
        })
    }

    /// Each layer's weight and bias, input first (the layers' own tensors: gradients and
    /// in-place changes reach the network).
    pub fn parameters(&self) -> Vec<Tensor> {
        self.layers
            .iter()
            .flat_map(|l| {
                [
                    l.ws.shallow_clone(),
                    l.bs.as_ref()
                        .expect("ReluMlp layers have biases")
                        .shallow_clone(),
                ]
            })
            .collect()
    }

    /// Zeroes the output layer, so the network starts out as the constant 0 (a residual on
    /// top of something else then starts as exactly that something).
    pub fn zero_output(&mut self) {
        let last = self.layers.last_mut().expect("at least one layer");
        tch::no_grad(|| {
            let _ = last.ws.zero_();
            if let Some(b) = last.bs.as_mut() {
                let _ = b.zero_();
            }
        });
    }
}
