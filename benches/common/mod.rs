// Each benchmark compiles this module and uses only part of it.
#![allow(dead_code)]

//! Paired throughput measurement: a candidate and its baseline are timed in alternating
//! blocks in the same process, so machine noise hits both alike and their ratio is stable.

use std::time::{Duration, Instant};

/// Steps per second of each side and candidate / baseline.
pub struct Ratio {
    pub baseline: f64,
    pub candidate: f64,
}

impl Ratio {
    pub fn value(&self) -> f64 {
        self.candidate / self.baseline
    }
}

fn block(f: &mut dyn FnMut() -> u64, budget: Duration) -> f64 {
    let start = Instant::now();
    let mut steps = 0u64;
    while start.elapsed() < budget {
        steps += f();
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Times `rounds` alternating blocks of each closure; each call returns the steps it ran.
pub fn paired(
    label: &str,
    baseline_label: &str,
    mut baseline: impl FnMut() -> u64,
    candidate_label: &str,
    mut candidate: impl FnMut() -> u64,
) -> Ratio {
    let (rounds, budget) = (15, Duration::from_millis(80));
    block(&mut baseline, budget);
    block(&mut candidate, budget);
    let (mut b, mut c) = (Vec::new(), Vec::new());
    for _ in 0..rounds {
        b.push(block(&mut baseline, budget));
        c.push(block(&mut candidate, budget));
    }
    let ratio = Ratio {
        baseline: median(b),
        candidate: median(c),
    };
    println!(
        "{label}: {baseline_label} {:.0} steps/s, {candidate_label} {:.0} steps/s, ratio {:.3}",
        ratio.baseline,
        ratio.candidate,
        ratio.value()
    );
    ratio
}

/// Fixed pseudo-random actions in [−1, 1], so both sides of a pair replay the same inputs.
pub fn random_actions(dim: usize, count: usize, seed: u64) -> Vec<Vec<f64>> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect()
}

/// Steps an `Env` through the fixed actions, resetting when an episode ends.
pub struct EnvDriver<E> {
    pub env: E,
    actions: Vec<Vec<f64>>,
    cursor: usize,
}

impl<E: simpl::env::Env> EnvDriver<E> {
    pub fn new(mut env: E, seed: u64) -> Self {
        env.reset(Some(seed)).unwrap();
        let dim = env.action_space().dim();
        EnvDriver {
            env,
            actions: random_actions(dim, 4096, seed),
            cursor: 0,
        }
    }

    /// `n` env steps; returns `n`.
    pub fn block(&mut self, n: usize) -> u64 {
        for _ in 0..n {
            let a = &self.actions[self.cursor % self.actions.len()];
            self.cursor += 1;
            let step = self.env.step(std::hint::black_box(a)).unwrap();
            if step.done() {
                self.env.reset(None).unwrap();
            }
            std::hint::black_box(step.obs);
        }
        n as u64
    }
}

/// The baseline: the same actions written to `ctrl` (scaled), then `frame_skip` bare
/// `mj_step`s, resetting the state every `episode` env steps.
pub struct BareDriver {
    pub data: simpl::mujoco::Data,
    actions: Vec<Vec<f64>>,
    cursor: usize,
    frame_skip: usize,
    scale: f64,
    episode: usize,
    init: Box<dyn Fn(&mut simpl::mujoco::Data)>,
}

impl BareDriver {
    pub fn new(
        model: std::sync::Arc<simpl::mujoco::Model>,
        frame_skip: usize,
        scale: f64,
        episode: usize,
        init: impl Fn(&mut simpl::mujoco::Data) + 'static,
    ) -> Self {
        let mut data = simpl::mujoco::Data::new(model).unwrap();
        init(&mut data);
        let dim = data.ctrl().len();
        BareDriver {
            data,
            actions: random_actions(dim, 4096, 0),
            cursor: 0,
            frame_skip,
            scale,
            episode,
            init: Box::new(init),
        }
    }

    /// `n` env-step equivalents; returns `n`.
    pub fn block(&mut self, n: usize) -> u64 {
        for _ in 0..n {
            let a = &self.actions[self.cursor % self.actions.len()];
            self.cursor += 1;
            for (u, v) in self.data.ctrl_mut().iter_mut().zip(a) {
                *u = v * self.scale;
            }
            for _ in 0..self.frame_skip {
                self.data.step_unchecked();
            }
            if self.cursor.is_multiple_of(self.episode) {
                self.data.reset();
                (self.init)(&mut self.data);
            }
        }
        n as u64
    }
}
