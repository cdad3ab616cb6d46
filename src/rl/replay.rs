//! The replay buffer: FIFO over whole episodes (evicting the oldest episode, as SiMPL's
//! storage does), uniform sampling over transitions.

#![warn(missing_docs)]

use std::collections::{BTreeMap, VecDeque};

use rand::Rng as _;
use tch::{Device, Kind, Tensor};

use crate::nn::checkpoint::StateError;
use crate::rng::Rng;

/// One transition (s, a, r, done, s'), with `done` false at time-limit cuts.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// State.
    pub s: Vec<f32>,
    /// Action (a skill z for the high-level learners).
    pub a: Vec<f32>,
    /// Reward (summed over the skill's steps at the high level).
    pub r: f32,
    /// Terminal: no bootstrapping from `s2`.
    pub done: bool,
    /// Next state.
    pub s2: Vec<f32>,
}

/// A batch as tensors: s [B, S], a [B, A], r [B, 1], done [B, 1], s2 [B, S].
#[derive(Debug)]
#[allow(missing_docs)] // the fields are the transition's, as the struct doc lays them out
pub struct Batch {
    pub s: Tensor,
    pub a: Tensor,
    pub r: Tensor,
    pub done: Tensor,
    pub s2: Tensor,
}

/// Whole episodes, first in first out: when a new episode does not fit, the oldest episodes
/// go (SiMPL's storage), so no episode is ever cut.
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    capacity: usize,
    state_dim: usize,
    action_dim: usize,
    episodes: VecDeque<Vec<Transition>>,
    len: usize,
}

impl ReplayBuffer {
    /// An empty buffer of `capacity` transitions.
    pub fn new(capacity: usize, state_dim: usize, action_dim: usize) -> Self {
        ReplayBuffer {
            capacity,
            state_dim,
            action_dim,
            episodes: VecDeque::new(),
            len: 0,
        }
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Holds no transition.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Episodes held.
    pub fn episodes(&self) -> usize {
        self.episodes.len()
    }

    /// Empties the buffer (PEARL clears a task's encoder buffer before collecting its new
    /// prior episodes).
    pub fn clear(&mut self) {
        self.episodes.clear();
        self.len = 0;
    }

    /// Adds an episode, then evicts whole oldest episodes while over capacity (the newest
    /// episode is always kept).
    pub fn push_episode(&mut self, episode: Vec<Transition>) {
        if episode.is_empty() {
            return;
        }
        for t in &episode {
            assert!(
                t.s.len() == self.state_dim
                    && t.a.len() == self.action_dim
                    && t.s2.len() == self.state_dim,
                "transition dims"
            );
        }
        self.len += episode.len();
        self.episodes.push_back(episode);
        while self.len > self.capacity && self.episodes.len() > 1 {
            let old = self.episodes.pop_front().expect("non-empty");
            self.len -= old.len();
        }
    }

    /// Samples `batch` transitions uniformly with replacement.
    pub fn sample(&self, batch: usize, rng: &mut Rng, device: Device) -> Batch {
        assert!(!self.is_empty(), "sampling an empty replay buffer");
        let mut idx: Vec<usize> = (0..batch).map(|_| rng.random_range(0..self.len)).collect();
        let order = idx.clone();
        idx.sort_unstable();
        // One pass over the episodes for sorted indices, then restore the sampled order.
        let mut picked: BTreeMap<usize, &Transition> = BTreeMap::new();
        let (mut ep_i, mut offset) = (0, 0);
        for &i in &idx {
            while i >= offset + self.episodes[ep_i].len() {
                offset += self.episodes[ep_i].len();
                ep_i += 1;
            }
            picked.insert(i, &self.episodes[ep_i][i - offset]);
        }
        let rows: Vec<&Transition> = order.iter().map(|i| picked[i]).collect();
        stack(&rows, self.state_dim, self.action_dim, device)
    }

    /// Every transition (oldest first) as one batch.
    pub fn all(&self, device: Device) -> Batch {
        let rows: Vec<&Transition> = self.transitions().collect();
        stack(&rows, self.state_dim, self.action_dim, device)
    }

    /// Every transition (oldest first), for checkpoints.
    pub fn transitions(&self) -> impl Iterator<Item = &Transition> {
        self.episodes.iter().flatten()
    }

    /// Episode lengths, oldest first, for checkpoints.
    pub fn episode_lengths(&self) -> Vec<usize> {
        self.episodes.iter().map(Vec::len).collect()
    }

    /// The buffer as named tensors (for a resumable checkpoint).
    pub fn to_tensors(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let all: Vec<&Transition> = self.transitions().collect();
        let b = stack(&all, self.state_dim, self.action_dim, Device::Cpu);
        let lengths: Vec<i64> = self.episode_lengths().iter().map(|&l| l as i64).collect();
        vec![
            (format!("{prefix}/s"), b.s),
            (format!("{prefix}/a"), b.a),
            (format!("{prefix}/r"), b.r),
            (format!("{prefix}/done"), b.done),
            (format!("{prefix}/s2"), b.s2),
            (
                format!("{prefix}/episode_lengths"),
                Tensor::from_slice(&lengths).to_kind(Kind::Double),
            ),
        ]
    }

    /// Restores a buffer written by `to_tensors`.
    pub fn load_tensors(
        &mut self,
        tensors: &BTreeMap<String, Tensor>,
        prefix: &str,
    ) -> Result<(), StateError> {
        let rows = |k: &str| -> Result<Vec<f32>, StateError> {
            let key = format!("{prefix}/{k}");
            let t = StateError::get(tensors, &key)?.to_kind(Kind::Float);
            Vec::<f32>::try_from(t.flatten(0, -1))
                .map_err(|source| StateError::Tensor { key, source })
        };
        let lengths = rows("episode_lengths")?;
        let (s, a, r, done, s2) = (
            rows("s")?,
            rows("a")?,
            rows("r")?,
            rows("done")?,
            rows("s2")?,
        );
        let (sd, ad) = (self.state_dim, self.action_dim);
        let total: usize = lengths.iter().map(|&l| l as usize).sum();
        if r.len() != total || s.len() != total * sd || a.len() != total * ad {
            return Err(StateError::Inconsistent {
                key: prefix.to_string(),
                problem: format!(
                    "stored arrays do not match {total} transitions of dims ({sd}, {ad})"
                ),
            });
        }
        self.episodes.clear();
        self.len = 0;
        let mut i = 0;
        for &l in &lengths {
            let ep = (i..i + l as usize)
                .map(|k| Transition {
                    s: s[k * sd..(k + 1) * sd].to_vec(),
                    a: a[k * ad..(k + 1) * ad].to_vec(),
                    r: r[k],
                    done: done[k] > 0.5,
                    s2: s2[k * sd..(k + 1) * sd].to_vec(),
                })
                .collect();
            i += l as usize;
            self.push_episode(ep);
        }
        Ok(())
    }
}

fn stack(rows: &[&Transition], sd: usize, ad: usize, device: Device) -> Batch {
    let n = rows.len() as i64;
    let flat = |f: &dyn Fn(&Transition) -> &[f32]| -> Vec<f32> {
        rows.iter().flat_map(|t| f(t).iter().copied()).collect()
    };
    let s = Tensor::from_slice(&flat(&|t| &t.s)).reshape([n, sd as i64]);
    let a = Tensor::from_slice(&flat(&|t| &t.a)).reshape([n, ad as i64]);
    let s2 = Tensor::from_slice(&flat(&|t| &t.s2)).reshape([n, sd as i64]);
    let r: Vec<f32> = rows.iter().map(|t| t.r).collect();
    let d: Vec<f32> = rows.iter().map(|t| f32::from(u8::from(t.done))).collect();
    Batch {
        s: s.to_device(device),
        a: a.to_device(device),
        r: Tensor::from_slice(&r).reshape([n, 1]).to_device(device),
        done: Tensor::from_slice(&d).reshape([n, 1]).to_device(device),
        s2: s2.to_device(device),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(id: f32, len: usize) -> Vec<Transition> {
        (0..len)
            .map(|t| Transition {
                s: vec![id, t as f32],
                a: vec![id],
                r: t as f32,
                done: t + 1 == len,
                s2: vec![id, t as f32 + 1.0],
            })
            .collect()
    }

    #[test]
    fn evicts_whole_oldest_episodes_and_round_trips() {
        let mut b = ReplayBuffer::new(10, 2, 1);
        b.push_episode(ep(0.0, 4));
        b.push_episode(ep(1.0, 4));
        assert_eq!((b.len(), b.episodes()), (8, 2));
        b.push_episode(ep(2.0, 5));
        // 13 > 10: the oldest whole episode goes, leaving 9.
        assert_eq!((b.len(), b.episodes()), (9, 2));
        assert!(b.transitions().all(|t| t.s[0] != 0.0));
        let batch = b.sample(64, &mut crate::rng::stream(0, "t", 0), Device::Cpu);
        assert_eq!(batch.s.size(), vec![64, 2]);
        let ids: Vec<f32> = Vec::try_from(batch.a.flatten(0, -1)).unwrap();
        assert!(ids.iter().all(|&i| i == 1.0 || i == 2.0));
        let saved: BTreeMap<String, Tensor> = b.to_tensors("replay").into_iter().collect();
        let mut c = ReplayBuffer::new(10, 2, 1);
        c.load_tensors(&saved, "replay").unwrap();
        assert_eq!(
            c.transitions().cloned().collect::<Vec<_>>(),
            b.transitions().cloned().collect::<Vec<_>>()
        );
    }
}
