//! Task contexts: sets of high-level transitions [s, z, r, done, s'] drawn from a task's
//! encoder buffer, the input of the task encoder.

use tch::{Device, Tensor};

use crate::rl::{Batch, ReplayBuffer, Transition};
use crate::rng::Rng;

/// The width of one context element for states of `state_dim` and skills of `z_dim`.
pub fn element_dim(state_dim: usize, z_dim: usize) -> usize {
    2 * state_dim + z_dim + 2
}

/// A batch's rows as context elements [B, 2S + Z + 2].
pub fn context_tensor(b: &Batch) -> Tensor {
    Tensor::cat(&[&b.s, &b.a, &b.r, &b.done, &b.s2], -1)
}

/// Every transition given, as one set [1, N, 2S + Z + 2] (phase 3 pools all conditioning
/// episodes into one context).
pub fn transitions_set(ts: &[&Transition], device: Device) -> Tensor {
    let rows: Vec<f32> = ts
        .iter()
        .flat_map(|t| {
            t.s.iter()
                .chain(&t.a)
                .copied()
                .chain([t.r, f32::from(u8::from(t.done))])
                .chain(t.s2.iter().copied())
                .collect::<Vec<_>>()
        })
        .collect();
    let width = rows.len() / ts.len().max(1);
    Tensor::from_slice(&rows)
        .reshape([1, ts.len() as i64, width as i64])
        .to_device(device)
}

/// For each set in `sets` [B, N, 2S + Z + 2], whether any of its elements has a nonzero
/// reward: a context without a single rewarding transition cannot tell a sparse-reward task
/// from any other.
pub fn holds_reward(sets: &Tensor, state_dim: usize, z_dim: usize) -> Vec<bool> {
    let rewards = sets.narrow(2, (state_dim + z_dim) as i64, 1);
    let any = rewards
        .abs()
        .sum_dim_intlist(&[1i64, 2][..], false, tch::Kind::Float)
        .gt(0.0)
        .to_device(Device::Cpu);
    Vec::<bool>::try_from(any).expect("bool mask")
}

/// The share of sets in `sets` whose elements all have reward 0 (the reference's
/// `n_empty_batch` over a batch's contexts).
pub fn reward_free_share(sets: &Tensor, state_dim: usize, z_dim: usize) -> f64 {
    let held = holds_reward(sets, state_dim, z_dim);
    let b = held.len().max(1) as f64;
    held.iter().filter(|&&h| !h).count() as f64 / b
}

/// One training task's two buffers: the encoder buffer (episodes collected with e ~ p(e)
/// only, so contexts never depend on the current posterior) and the RL buffer (every
/// episode of the task).
#[derive(Debug, Clone)]
pub struct TaskBuffers {
    /// The encoder buffer: the e ~ p(e) episodes that contexts are drawn from.
    pub enc: ReplayBuffer,
    /// The RL buffer: every episode of the task, the rows of the critic and policy updates.
    pub rl: ReplayBuffer,
}

impl TaskBuffers {
    /// Empty buffers holding up to `enc` and `rl` high-level transitions of `state_dim`-wide
    /// states and `z_dim`-wide skills.
    pub fn new(enc: usize, rl: usize, state_dim: usize, z_dim: usize) -> Self {
        TaskBuffers {
            enc: ReplayBuffer::new(enc, state_dim, z_dim),
            rl: ReplayBuffer::new(rl, state_dim, z_dim),
        }
    }

    /// A context of `n` transitions sampled uniformly with replacement from the encoder
    /// buffer: [n, 2S + Z + 2].
    pub fn context(&self, n: usize, rng: &mut Rng, device: Device) -> Tensor {
        context_tensor(&self.enc.sample(n, rng, device))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elements_are_s_z_r_done_s2() {
        let t = Transition {
            s: vec![1.0, 2.0],
            a: vec![3.0],
            r: 4.0,
            done: true,
            s2: vec![5.0, 6.0],
        };
        let set = transitions_set(&[&t, &t], Device::Cpu);
        assert_eq!(set.size(), vec![1, 2, element_dim(2, 1) as i64]);
        let v: Vec<f32> = Vec::try_from(set.get(0).get(0)).unwrap();
        assert_eq!(v, vec![1.0, 2.0, 3.0, 4.0, 1.0, 5.0, 6.0]);
        let mut b = TaskBuffers::new(10, 10, 2, 1);
        b.enc.push_episode(vec![t.clone()]);
        let c = b.context(3, &mut crate::rng::stream(0, "t", 0), Device::Cpu);
        let row: Vec<f32> = Vec::try_from(c.get(2)).unwrap();
        assert_eq!(row, v);
    }

    #[test]
    fn reward_free_share_counts_contexts_without_any_reward() {
        let step = |r: f32| Transition {
            s: vec![0.5, 0.5],
            a: vec![0.1],
            r,
            done: false,
            s2: vec![0.6, 0.6],
        };
        // Task 0's encoder buffer holds one rewarding transition in 100, task 1's none.
        let mut rewarded = TaskBuffers::new(100, 10, 2, 1);
        let mut ep: Vec<Transition> = (0..99).map(|_| step(0.0)).collect();
        ep.push(step(1.0));
        rewarded.enc.push_episode(ep);
        let mut dry = TaskBuffers::new(100, 10, 2, 1);
        dry.enc.push_episode((0..100).map(|_| step(0.0)).collect());
        let mut rng = crate::rng::stream(0, "t", 1);
        // Contexts of the whole buffer size: a draw of 100 with replacement misses the one
        // reward with probability 0.99^100 = 0.37.
        let n = 400;
        let sets: Vec<Tensor> = (0..n)
            .map(|_| rewarded.context(100, &mut rng, Device::Cpu))
            .collect();
        let share = reward_free_share(&Tensor::stack(&sets, 0), 2, 1);
        assert!((share - 0.366).abs() < 0.07, "share {share}");
        let dry_sets = Tensor::stack(&[dry.context(50, &mut rng, Device::Cpu)], 0);
        assert_eq!(reward_free_share(&dry_sets, 2, 1), 1.0);
        // A context of one rewarding transition only.
        let one = transitions_set(&[&step(1.0)], Device::Cpu);
        assert_eq!(reward_free_share(&one, 2, 1), 0.0);
        let mixed = Tensor::stack(
            &[
                transitions_set(&[&step(0.0), &step(0.0)], Device::Cpu).squeeze_dim(0),
                transitions_set(&[&step(0.0), &step(1.0)], Device::Cpu).squeeze_dim(0),
            ],
            0,
        );
        assert_eq!(holds_reward(&mixed, 2, 1), vec![false, true]);
    }
}
