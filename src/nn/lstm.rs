//! SPiRL's sequence encoder: an embedding layer, one LSTM cell unrolled over time, and a
//! per-step output layer.

use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use super::init::{torch_bound, torch_linear};

/// SPiRL's LSTM sequence encoder with PyTorch's initialisation; the skill model encodes (state,
/// action) sequences with it.
#[derive(Debug)]
pub struct LstmEncoder {
    embed: nn::Linear,
    w_ih: Tensor,
    w_hh: Tensor,
    b_ih: Tensor,
    b_hh: Tensor,
    output: nn::Linear,
    hidden: i64,
}

impl LstmEncoder {
    /// `input` → Linear(embed) → LSTMCell(embed → hidden) → Linear(hidden → output) per step;
    /// every weight and bias starts as PyTorch's `nn.Linear` / `nn.LSTMCell` would.
    pub fn new(path: &nn::Path, input: i64, embed: i64, hidden: i64, output: i64) -> Self {
        let bound = torch_bound(hidden);
        let u = nn::Init::Uniform {
            lo: -bound,
            up: bound,
        };
        let cell = path / "cell";
        let b_ih = cell.var("b_ih", &[4 * hidden], u);
        let b_hh = cell.var("b_hh", &[4 * hidden], u);
        // SPiRL sets the forget-gate slice of both biases to 1 (an effective +2), so the cell
        // starts out remembering. PyTorch's gate order is input, forget, cell, output.
        tch::no_grad(|| {
            for b in [&b_ih, &b_hh] {
                let _ = b.narrow(0, hidden, hidden).fill_(1.0);
            }
        });
        LstmEncoder {
            embed: torch_linear(path / "embed", input, embed),
            w_ih: cell.var("w_ih", &[4 * hidden, embed], u),
            w_hh: cell.var("w_hh", &[4 * hidden, hidden], u),
            b_ih,
            b_hh,
            output: torch_linear(path / "output", hidden, output),
            hidden,
        }
    }

    /// Per-step outputs for `x` of shape [batch, time, input]: [batch, time, output].
    pub fn forward(&self, x: &Tensor) -> Tensor {
        let hidden = self.hidden_states(x);
        Tensor::stack(
            &hidden
                .iter()
                .map(|h| self.output.forward(h))
                .collect::<Vec<_>>(),
            1,
        )
    }

    /// The output of the last step: [batch, output]. Only that step's output layer runs: the
    /// others would feed nothing (SPiRL computes and drops them; the result is the same).
    pub fn last(&self, x: &Tensor) -> Tensor {
        let hidden = self.hidden_states(x);
        self.output
            .forward(hidden.last().expect("a sequence of at least one step"))
    }

    /// The cell's hidden state after each step.
    fn hidden_states(&self, x: &Tensor) -> Vec<Tensor> {
        let (batch, time) = (x.size()[0], x.size()[1]);
        let e = self.embed.forward(x);
        let zeros = Tensor::zeros([batch, self.hidden], (e.kind(), e.device()));
        let (mut h, mut c) = (zeros.shallow_clone(), zeros);
        let mut hidden = Vec::with_capacity(time as usize);
        for t in 0..time {
            (h, c) = e.select(1, t).lstm_cell(
                &[&h, &c],
                &self.w_ih,
                &self.w_hh,
                Some(&self.b_ih),
                Some(&self.b_hh),
            );
            hidden.push(h.shallow_clone());
        }
        hidden
    }

    /// The forget-gate bias slices (for tests of the initialisation).
    pub fn forget_bias(&self) -> (Tensor, Tensor) {
        let h = self.hidden;
        (
            self.b_ih.narrow(0, h, h).to_kind(Kind::Double),
            self.b_hh.narrow(0, h, h).to_kind(Kind::Double),
        )
    }
}
