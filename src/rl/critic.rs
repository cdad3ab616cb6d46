//! Twin Q-functions with Polyak-averaged targets (clipped double-Q).

#![warn(missing_docs)]

use tch::nn::{self, Module};
use tch::{Device, Tensor};

use crate::nn::ReluMlp;
use crate::nn::checkpoint::{StateError, load_prefixed};

/// Q_1 and Q_2 over [state, action] with their Polyak-averaged targets Q̄_1, Q̄_2.
pub struct TwinCritic {
    /// The online critics' weights (the optimiser's variables).
    pub vs: nn::VarStore,
    target_vs: nn::VarStore,
    q: [ReluMlp; 2],
    target: [ReluMlp; 2],
}

impl TwinCritic {
    /// Two MLPs on [s, a] with the given hidden widths, and target copies.
    pub fn new(input: i64, hidden: &[i64], device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let mut target_vs = nn::VarStore::new(device);
        let build = |vs: &nn::VarStore| {
            [
                ReluMlp::new(&(vs.root() / "q1"), input, hidden, 1),
                ReluMlp::new(&(vs.root() / "q2"), input, hidden, 1),
            ]
        };
        let q = build(&vs);
        let target = build(&target_vs);
        target_vs.copy(&vs).expect("same architecture");
        target_vs.freeze();
        TwinCritic {
            vs,
            target_vs,
            q,
            target,
        }
    }

    /// Q₁ and Q₂ of x = [s, a]: each [B, 1].
    pub fn both(&self, x: &Tensor) -> (Tensor, Tensor) {
        (self.q[0].forward(x), self.q[1].forward(x))
    }

    /// min(Q₁, Q₂).
    pub fn min(&self, x: &Tensor) -> Tensor {
        let (a, b) = self.both(x);
        a.minimum(&b)
    }

    /// min(Q₁, Q₂) for a policy loss: the graph reaches the input (the policy's skills or
    /// actions) but not the critics' weights, whose gradients the policy step would only
    /// discard (a third of the critics' backward pass saved, same policy gradient).
    pub fn min_for_policy(&mut self, x: &Tensor) -> Tensor {
        self.vs.freeze();
        let q = self.min(x);
        self.vs.unfreeze();
        q
    }

    /// min of the target networks (no gradient).
    pub fn target_min(&self, x: &Tensor) -> Tensor {
        tch::no_grad(|| {
            self.target[0]
                .forward(x)
                .minimum(&self.target[1].forward(x))
        })
    }

    /// Starts from another critic's online weights (SiMPL's fine-tuning copies the
    /// meta-trained Q-functions); the targets restart equal to them.
    pub fn copy_from(&mut self, other: &TwinCritic) -> Result<(), tch::TchError> {
        self.vs.copy(&other.vs)?;
        self.target_vs.copy(&self.vs)
    }

    /// Both Q-functions initialised as rlkit's (output layer U(±3e-3), see
    /// [`ReluMlp::rlkit_init`]); the targets restart equal to them.
    pub fn rlkit_init(&mut self) {
        for q in &mut self.q {
            q.rlkit_init(3e-3);
        }
        self.target_vs.copy(&self.vs).expect("same architecture");
    }

    /// The online Q-functions' layers, input first (for tests of the initialisation).
    pub fn layer_tensors(&self) -> [Vec<(Tensor, Option<Tensor>)>; 2] {
        [self.q[0].layer_tensors(), self.q[1].layer_tensors()]
    }

    /// Starts from another critic's online and target weights (PEARL-ft continues PEARL's
    /// critics, targets included).
    pub fn copy_with_targets_from(&mut self, other: &TwinCritic) -> Result<(), tch::TchError> {
        self.vs.copy(&other.vs)?;
        self.target_vs.copy(&other.target_vs)
    }

    /// target ← τ·online + (1 − τ)·target.
    pub fn polyak(&mut self, tau: f64) {
        let online = self.vs.variables();
        tch::no_grad(|| {
            for (name, mut t) in self.target_vs.variables() {
                let o = &online[&name];
                t.copy_(&(&t * (1.0 - tau) + o * tau));
            }
        });
    }

    /// Online and target weights as named tensors, for checkpoints.
    pub fn state(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut out: Vec<(String, Tensor)> = self
            .vs
            .variables()
            .into_iter()
            .map(|(k, v)| (format!("{prefix}/online/{k}"), v))
            .collect();
        out.extend(
            self.target_vs
                .variables()
                .into_iter()
                .map(|(k, v)| (format!("{prefix}/target/{k}"), v)),
        );
        out
    }

    /// Restores the online and target weights written by `state` under `prefix`.
    pub fn load_state(
        &mut self,
        tensors: &std::collections::BTreeMap<String, Tensor>,
        prefix: &str,
    ) -> Result<(), StateError> {
        for (vs, part) in [(&self.vs, "online"), (&self.target_vs, "target")] {
            load_prefixed(vs, tensors, &format!("{prefix}/{part}"))?;
        }
        Ok(())
    }
}
