//! SPiRL's image encoder (`ConvEncoder` without skip connections, as its image skill prior and
//! closed-loop decoder use it): for a 2ⁿ × 2ⁿ image of `c_in` channels,
//!
//! - input: Conv(c_in → g, 4 × 4, stride 2, padding 1, bias) + LeakyReLU(0.2), no norm;
//! - n − 3 blocks: Conv(g·2ⁱ → g·2ⁱ⁺¹, 4 × 4, stride 2, padding 1, no bias) + BatchNorm2d +
//!   LeakyReLU(0.2), down to 4 × 4;
//! - head: Conv(g·2ⁿ⁻³ → out, 4 × 4, bias) to 1 × 1, flattened to `out` features.
//!
//! For SPiRL's 32 × 32 maze images and g = 8: 32 → 16 → 8 → 4 → 1 over 8, 16, 32 channels.
//! Every convolution starts as PyTorch's `nn.Conv2d` (SPiRL's Xavier rule skips convolutions).

use tch::Tensor;
use tch::nn::{self, Module, ModuleT};

use super::init::{batch_norm2d, torch_conv2d};
use super::mlp::leaky_relu_02;

/// The image encoder; input [N, c_in, 2ⁿ, 2ⁿ], output [N, out].
#[derive(Debug)]
pub struct SpirlConvEncoder {
    input: nn::Conv2D,
    blocks: Vec<(nn::Conv2D, nn::BatchNorm)>,
    head: nn::Conv2D,
    pixels: i64,
    channels: i64,
}

impl SpirlConvEncoder {
    /// The encoder of `pixels` × `pixels` images (a power of two, at least 8) with `channels`
    /// channels, `filters` maps in its first layer (SPiRL's `ngf`), `out` features.
    pub fn new(path: &nn::Path, pixels: usize, channels: i64, filters: i64, out: i64) -> Self {
        assert!(
            pixels >= 8 && pixels.is_power_of_two(),
            "image size {pixels} must be a power of two, at least 8"
        );
        let n = pixels.trailing_zeros() as i64;
        let blocks = (0..n - 3)
            .map(|i| {
                let (c_in, p) = (filters << i, path / format!("block{i}"));
                (
                    torch_conv2d(&p / "conv", c_in, 2 * c_in, 4, 2, 1, false),
                    batch_norm2d(&p / "norm", 2 * c_in),
                )
            })
            .collect();
        SpirlConvEncoder {
            input: torch_conv2d(path / "input", channels, filters, 4, 2, 1, true),
            blocks,
            head: torch_conv2d(path / "head", filters << (n - 3), out, 4, 1, 0, true),
            pixels: pixels as i64,
            channels,
        }
    }
}

impl ModuleT for SpirlConvEncoder {
    /// `train` selects BatchNorm's batch statistics (true) or its running averages (false).
    fn forward_t(&self, x: &Tensor, train: bool) -> Tensor {
        let size = x.size();
        assert!(
            size.len() == 4 && size[1..] == [self.channels, self.pixels, self.pixels],
            "the encoder takes [N, {}, {}, {}] images, got {size:?}",
            self.channels,
            self.pixels,
            self.pixels
        );
        let mut h = leaky_relu_02(&self.input.forward(x));
        for (conv, norm) in &self.blocks {
            h = leaky_relu_02(&norm.forward_t(&conv.forward(&h), train));
        }
        self.head.forward(&h).flatten(1, -1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    #[test]
    fn spirl_layout_for_32_pixel_maze_images() {
        let vs = nn::VarStore::new(Device::Cpu);
        let enc = SpirlConvEncoder::new(&(vs.root() / "e"), 32, 6, 8, 32);
        let mut shapes: Vec<(String, Vec<i64>)> = vs
            .variables()
            .into_iter()
            .filter(|(k, _)| !k.contains(".running_"))
            .map(|(k, v)| (k, v.size()))
            .collect();
        shapes.sort();
        let want: Vec<(String, Vec<i64>)> = [
            ("e.block0.conv.weight", vec![16, 8, 4, 4]),
            ("e.block0.norm.bias", vec![16]),
            ("e.block0.norm.weight", vec![16]),
            ("e.block1.conv.weight", vec![32, 16, 4, 4]),
            ("e.block1.norm.bias", vec![32]),
            ("e.block1.norm.weight", vec![32]),
            ("e.head.bias", vec![32]),
            ("e.head.weight", vec![32, 32, 4, 4]),
            ("e.input.bias", vec![8]),
            ("e.input.weight", vec![8, 6, 4, 4]),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        assert_eq!(shapes, want);
        let x = Tensor::randn([5, 6, 32, 32], (Kind::Float, Device::Cpu));
        assert_eq!(enc.forward_t(&x, true).size(), [5, 32]);
        assert_eq!(enc.forward_t(&x, false).size(), [5, 32]);
    }

    #[test]
    fn eight_pixels_is_input_and_head_only() {
        let vs = nn::VarStore::new(Device::Cpu);
        let enc = SpirlConvEncoder::new(&(vs.root() / "e"), 8, 3, 4, 7);
        assert!(enc.blocks.is_empty());
        let x = Tensor::zeros([2, 3, 8, 8], (Kind::Float, Device::Cpu));
        assert_eq!(enc.forward_t(&x, false).size(), [2, 7]);
    }

    #[test]
    #[should_panic(expected = "power of two")]
    fn refuses_other_sizes() {
        let vs = nn::VarStore::new(Device::Cpu);
        SpirlConvEncoder::new(&(vs.root() / "e"), 24, 3, 8, 32);
    }

    #[test]
    #[should_panic(expected = "takes [N, 6, 32, 32]")]
    fn refuses_images_of_another_shape() {
        let vs = nn::VarStore::new(Device::Cpu);
        let enc = SpirlConvEncoder::new(&(vs.root() / "e"), 32, 6, 8, 32);
        let _ = enc.forward_t(
            &Tensor::zeros([1, 3, 32, 32], (Kind::Float, Device::Cpu)),
            false,
        );
    }
}
