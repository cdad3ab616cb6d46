//! Layer constructors with the reference implementations' initialisations, the only place the
//! crate builds a `Linear` or a `BatchNorm`.
//!
//! tch's defaults are not PyTorch's: its `nn::linear` draws weights from Kaiming-uniform
//! U(±√(6/fan_in)) (√6× PyTorch's bound) and its `batch_norm1d` starts the scale at U(0, 1)
//! instead of 1. Every layer of the pipeline therefore comes from here:
//!
//! | layer | init | used by |
//! |---|---|---|
//! | [`torch_linear`] | weight and bias U(±1/√fan_in) (PyTorch's `nn.Linear`) | SiMPL's MLPs (policies, critics), the Set Transformer, the LSTM's embedding and output, the skill encoder head |
//! | [`xavier_linear`] | weight N(0, 2/(fan_in + fan_out)), bias 0 (SPiRL's `init_weights_xavier`) | SPiRL's `Predictor` (skill decoder, skill prior) |
//! | [`batch_norm1d`] | scale 1, shift 0, running mean 0, running variance 1 (PyTorch's `BatchNorm1d`) | SPiRL's `Predictor` blocks |
//! | `ReluMlp::rlkit_init` (`mlp.rs`) | hidden weights U(±1/√fan_out), hidden biases 0.1, output weight and bias U(±3e-3) (policy heads U(±1e-3)): rlkit's `fanin_init` | PEARL's encoder, policy and critics |
//! | LSTM cell (`lstm.rs`) | U(±1/√hidden) for every weight and bias (PyTorch's `LSTMCell`) | skill encoder |
//! | [`torch_conv2d`] | weight and bias U(±1/√(c_in·k²)) (PyTorch's `nn.Conv2d`, which SPiRL's Xavier rule leaves alone) | SPiRL's image encoder (`conv.rs`) |
//! | [`batch_norm2d`] | scale 1, shift 0, running mean 0, running variance 1 (PyTorch's `BatchNorm2d`) | SPiRL's image encoder blocks |

use tch::nn;

/// PyTorch's bound 1/√fan_in for `nn.Linear` weights and biases and `nn.LSTMCell` (fan_in =
/// hidden size there).
pub fn torch_bound(fan_in: i64) -> f64 {
    1.0 / (fan_in as f64).sqrt()
}

/// A linear layer as PyTorch's `nn.Linear(input, output)` starts: weight and bias
/// U(±1/√input).
pub fn torch_linear<'a>(
    path: impl std::borrow::Borrow<nn::Path<'a>>,
    input: i64,
    output: i64,
) -> nn::Linear {
    let b = torch_bound(input);
    let init = nn::Init::Uniform { lo: -b, up: b };
    nn::linear(
        path,
        input,
        output,
        nn::LinearConfig {
            ws_init: init,
            bs_init: Some(init),
            bias: true,
        },
    )
}

/// A linear layer as SPiRL initialises its `Predictor` layers: Xavier-normal weights
/// (std √(2/(fan_in + fan_out))) and zero biases.
pub fn xavier_linear<'a>(
    path: impl std::borrow::Borrow<nn::Path<'a>>,
    input: i64,
    output: i64,
    bias: bool,
) -> nn::Linear {
    let stdev = (2.0 / (input + output) as f64).sqrt();
    nn::linear(
        path,
        input,
        output,
        nn::LinearConfig {
            ws_init: nn::Init::Randn { mean: 0.0, stdev },
            bs_init: bias.then_some(nn::Init::Const(0.0)),
            bias,
        },
    )
}

/// PyTorch's `xavier_uniform_` bound √(6/(fan_in + fan_out)) for a tensor of `shape`, with
/// its fan rule: fan_in = size(1) · receptive field, fan_out = size(0) · receptive field, the
/// receptive field being the product of the sizes after the second (for the Set Transformer's
/// inducing points [1, 32, 128]: fan_in 4096, fan_out 128).
pub fn xavier_uniform_bound(shape: &[i64]) -> f64 {
    assert!(shape.len() >= 2, "Xavier's fans need at least 2 dimensions");
    let receptive: i64 = shape[2..].iter().product();
    let (fan_in, fan_out) = (shape[1] * receptive, shape[0] * receptive);
    (6.0 / (fan_in + fan_out) as f64).sqrt()
}

/// BatchNorm over `width` features as PyTorch's `nn.BatchNorm1d` starts: scale 1, shift 0
/// (momentum 0.1 and ε 1e-5 are the same in tch).
pub fn batch_norm1d<'a>(path: impl std::borrow::Borrow<nn::Path<'a>>, width: i64) -> nn::BatchNorm {
    nn::batch_norm1d(
        path,
        width,
        nn::BatchNormConfig {
            ws_init: nn::Init::Const(1.0),
            bs_init: nn::Init::Const(0.0),
            ..Default::default()
        },
    )
}

/// A 2-D convolution as PyTorch's `nn.Conv2d(c_in, c_out, k, stride, padding, bias)` starts:
/// weight (and bias) U(±1/√(c_in·k²)). tch's default would draw the weight from U(±√(6/fan_in))
/// and start the bias at 0.
pub fn torch_conv2d<'a>(
    path: impl std::borrow::Borrow<nn::Path<'a>>,
    c_in: i64,
    c_out: i64,
    kernel: i64,
    stride: i64,
    padding: i64,
    bias: bool,
) -> nn::Conv2D {
    let b = torch_bound(c_in * kernel * kernel);
    let init = nn::Init::Uniform { lo: -b, up: b };
    nn::conv2d(
        path,
        c_in,
        c_out,
        kernel,
        nn::ConvConfig {
            stride,
            padding,
            bias,
            ws_init: init,
            bs_init: init,
            ..Default::default()
        },
    )
}

/// BatchNorm over `channels` feature maps as PyTorch's `nn.BatchNorm2d` starts: scale 1,
/// shift 0.
pub fn batch_norm2d<'a>(
    path: impl std::borrow::Borrow<nn::Path<'a>>,
    channels: i64,
) -> nn::BatchNorm {
    nn::batch_norm2d(
        path,
        channels,
        nn::BatchNormConfig {
            ws_init: nn::Init::Const(1.0),
            bs_init: nn::Init::Const(0.0),
            ..Default::default()
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind, Tensor};

    fn max_abs(t: &Tensor) -> f64 {
        t.abs().max().double_value(&[])
    }

    /// A uniform draw of many values fills its interval: its largest magnitude is within 2%
    /// of the bound and never above it.
    fn assert_uniform_bound(t: &Tensor, bound: f64, what: &str) {
        let m = max_abs(t);
        assert!(
            m <= bound * (1.0 + 1e-6),
            "{what}: max |w| {m} above {bound}"
        );
        assert!(m > 0.98 * bound, "{what}: max |w| {m} far below {bound}");
        // U(±b) has standard deviation b/√3: the mean of n draws is within 5 standard errors.
        let mean = t.to_kind(Kind::Double).mean(Kind::Double).double_value(&[]);
        let se = bound / (3.0 * t.numel() as f64).sqrt();
        assert!(
            mean.abs() < 5.0 * se,
            "{what}: mean {mean}, standard error {se}"
        );
    }

    #[test]
    fn torch_linear_matches_pytorch_nn_linear() {
        let vs = nn::VarStore::new(Device::Cpu);
        let lin = crate::nn::seeding::seeded(1, || torch_linear(vs.root() / "l", 256, 512));
        let b = 1.0 / 16.0;
        assert_uniform_bound(&lin.ws, b, "weight");
        assert_uniform_bound(lin.bs.as_ref().unwrap(), b, "bias");
        // tch's own default would exceed the PyTorch bound by √6.
        let tch_default = nn::linear(vs.root() / "d", 256, 512, Default::default());
        assert!(max_abs(&tch_default.ws) > 2.0 * b);
    }

    #[test]
    fn xavier_linear_matches_spirl() {
        let vs = nn::VarStore::new(Device::Cpu);
        let lin = xavier_linear(vs.root() / "l", 128, 128, true);
        let std = lin.ws.std(true).double_value(&[]);
        let want = (2.0f64 / 256.0).sqrt();
        assert!((std / want - 1.0).abs() < 0.03, "std {std} vs {want}");
        assert_eq!(max_abs(lin.bs.as_ref().unwrap()), 0.0);
        assert!(xavier_linear(vs.root() / "nb", 4, 4, false).bs.is_none());
    }

    #[test]
    fn xavier_uniform_fans_follow_pytorch() {
        // torch.nn.init._calculate_fan_in_and_fan_out on (1, 32, 128) and (1, 1, 128).
        assert!((xavier_uniform_bound(&[1, 32, 128]) - (6.0f64 / 4224.0).sqrt()).abs() < 1e-12);
        assert!((xavier_uniform_bound(&[1, 1, 128]) - (6.0f64 / 256.0).sqrt()).abs() < 1e-12);
        assert!((xavier_uniform_bound(&[64, 32]) - (6.0f64 / 96.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn torch_conv2d_matches_pytorch_nn_conv2d() {
        let vs = nn::VarStore::new(Device::Cpu);
        // fan_in 16 · 4 · 4 = 256: bound 1/16 for weight and bias.
        let conv =
            crate::nn::seeding::seeded(2, || torch_conv2d(vs.root() / "c", 16, 512, 4, 2, 1, true));
        assert_eq!(conv.ws.size(), [512, 16, 4, 4]);
        assert_uniform_bound(&conv.ws, 1.0 / 16.0, "weight");
        assert_uniform_bound(conv.bs.as_ref().unwrap(), 1.0 / 16.0, "bias");
        // Stride 2 and padding 1 halve an 8 × 8 map, as SPiRL's ConvBlockEnc does.
        let out = tch::nn::Module::forward(
            &conv,
            &Tensor::zeros([1, 16, 8, 8], (Kind::Float, Device::Cpu)),
        );
        assert_eq!(out.size(), [1, 512, 4, 4]);
        assert!(
            torch_conv2d(vs.root() / "nb", 3, 4, 3, 1, 1, false)
                .bs
                .is_none()
        );
        let tch_default = nn::conv2d(vs.root() / "d", 16, 512, 4, Default::default());
        assert!(max_abs(&tch_default.ws) > 2.0 / 16.0);
    }

    #[test]
    fn batch_norm2d_starts_as_the_identity_scale() {
        let vs = nn::VarStore::new(Device::Cpu);
        let bn = batch_norm2d(vs.root() / "bn", 8);
        assert_eq!(bn.ws.as_ref().unwrap().min().double_value(&[]), 1.0);
        assert_eq!(bn.ws.as_ref().unwrap().max().double_value(&[]), 1.0);
        assert_eq!(max_abs(bn.bs.as_ref().unwrap()), 0.0);
        assert_eq!(bn.running_var.min().double_value(&[]), 1.0);
    }

    #[test]
    fn batch_norm_starts_as_the_identity_scale() {
        let vs = nn::VarStore::new(Device::Cpu);
        let bn = batch_norm1d(vs.root() / "bn", 128);
        let w = bn.ws.as_ref().unwrap();
        assert_eq!(w.min().double_value(&[]), 1.0);
        assert_eq!(w.max().double_value(&[]), 1.0);
        assert_eq!(max_abs(bn.bs.as_ref().unwrap()), 0.0);
        assert_eq!(max_abs(&bn.running_mean), 0.0);
        assert_eq!(bn.running_var.min().double_value(&[]), 1.0);
    }
}
