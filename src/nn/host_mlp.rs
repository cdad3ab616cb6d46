//! A ReLU MLP copied to plain host memory for inference: thread-safe (`Sync`, unlike a
//! libtorch tensor), so rayon workers can share one policy when they generate data, and free of
//! libtorch's per-call overhead at batch size one.

use tch::{Device, Kind, Tensor};

/// Layers as row-major `[out × in]` weights and biases, ReLU between them.
#[derive(Debug, Clone, PartialEq)]
pub struct HostMlp {
    layers: Vec<HostLayer>,
}

#[derive(Debug, Clone, PartialEq)]
struct HostLayer {
    inputs: usize,
    weight: Vec<f32>,
    bias: Vec<f32>,
}

impl HostMlp {
    /// Copies the layers of a network (as `ReluMlp::layer_tensors` lists them, input first).
    pub fn from_layers(layers: &[(Tensor, Option<Tensor>)]) -> Self {
        let host = |t: &Tensor| -> Vec<f32> {
            Vec::<f32>::try_from(
                t.to_device(Device::Cpu)
                    .to_kind(Kind::Float)
                    .contiguous()
                    .flatten(0, -1),
            )
            .expect("f32 weights")
        };
        HostMlp {
            layers: layers
                .iter()
                .map(|(w, b)| {
                    let size = w.size();
                    let (outputs, inputs) = (size[0] as usize, size[1] as usize);
                    HostLayer {
                        inputs,
                        weight: host(w),
                        bias: b.as_ref().map_or_else(|| vec![0.0; outputs], host),
                    }
                })
                .collect(),
        }
    }

    /// SHA-256 of every weight and bias (f32 little-endian, layer by layer), first 8 bytes in
    /// hex: the network's identity, for the records of what it produced.
    pub fn digest(&self) -> String {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        for l in &self.layers {
            for v in l.weight.iter().chain(&l.bias) {
                h.update(v.to_le_bytes());
            }
        }
        h.finalize()[..8]
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    /// Input width.
    pub fn inputs(&self) -> usize {
        self.layers.first().map_or(0, |l| l.inputs)
    }

    /// The network's output for one input (f32 arithmetic, as the network's).
    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        assert_eq!(x.len(), self.inputs(), "input width");
        let last = self.layers.len() - 1;
        let mut h = x.to_vec();
        for (i, l) in self.layers.iter().enumerate() {
            h = l
                .bias
                .iter()
                .zip(l.weight.chunks_exact(l.inputs))
                .map(|(b, row)| {
                    let y = b + row.iter().zip(&h).map(|(w, v)| w * v).sum::<f32>();
                    if i < last { y.max(0.0) } else { y }
                })
                .collect();
        }
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::ReluMlp;
    use tch::nn::{self, Module};

    #[test]
    fn matches_the_network_it_was_copied_from() {
        let vs = nn::VarStore::new(Device::Cpu);
        let mlp = crate::nn::seeding::seeded(1, || ReluMlp::new(&vs.root(), 5, &[7, 6], 3));
        let host = HostMlp::from_layers(&mlp.layer_tensors());
        assert_eq!(host.inputs(), 5);
        assert_eq!(host.digest().len(), 16);
        let other =
            crate::nn::seeding::seeded(2, || ReluMlp::new(&(vs.root() / "b"), 5, &[7, 6], 3));
        assert_ne!(
            HostMlp::from_layers(&other.layer_tensors()).digest(),
            host.digest()
        );
        for k in 0..10 {
            let x: Vec<f32> = (0..5)
                .map(|i| ((k * 5 + i) as f32 * 0.61).sin() * 2.0)
                .collect();
            let want = Vec::<f32>::try_from(
                mlp.forward(&Tensor::from_slice(&x).reshape([1, 5]))
                    .flatten(0, -1),
            )
            .unwrap();
            let got = host.forward(&x);
            for (a, b) in got.iter().zip(&want) {
                assert!((a - b).abs() < 1e-5, "{got:?} vs {want:?}");
            }
        }
    }
}
