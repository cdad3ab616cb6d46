//! Point-maze `Env::step` against a bare `mj_step` loop on the same compiled model (one core).
//! Target: the Env reaches at least 0.8 of the bare loop.

mod common;

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use simpl::env::Env;
use simpl::env::maze::{GoalSet, Layout, MazeTask, PointMazeEnv, point_maze_model};
use simpl::mujoco::Data;

const BLOCK: usize = 1000;

struct Fixture {
    env: PointMazeEnv,
    data: Data,
    actions: Vec<[f64; 2]>,
    cursor: usize,
    data_steps: usize,
}

impl Fixture {
    fn new() -> Self {
        let layout = Arc::new(Layout::simpl());
        let model = point_maze_model(&layout).unwrap();
        let goal = GoalSet::Target.goals()[8];
        let mut env =
            PointMazeEnv::with_model(model.clone(), layout, MazeTask::simpl(goal)).unwrap();
        env.reset(Some(0)).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let actions = (0..4096)
            .map(|_| [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)])
            .collect();
        let mut data = Data::new(model).unwrap();
        data.qpos_mut().copy_from_slice(&[10.0, 10.0]);
        Fixture {
            env,
            data,
            actions,
            cursor: 0,
            data_steps: 0,
        }
    }

    fn env_block(&mut self) -> u64 {
        for _ in 0..BLOCK {
            let a = self.actions[self.cursor & 4095];
            self.cursor += 1;
            let step = self.env.step(black_box(&a)).unwrap();
            if step.done() {
                self.env.reset(None).unwrap();
            }
            black_box(step.obs);
        }
        BLOCK as u64
    }

    fn bare_block(&mut self) -> u64 {
        for _ in 0..BLOCK {
            let a = self.actions[self.cursor & 4095];
            self.cursor += 1;
            self.data.ctrl_mut().copy_from_slice(black_box(&a));
            self.data.step_unchecked();
            self.data_steps += 1;
            if self.data_steps.is_multiple_of(2000) {
                self.data.reset();
                self.data.qpos_mut().copy_from_slice(&[10.0, 10.0]);
            }
        }
        BLOCK as u64
    }
}

fn bench(c: &mut Criterion) {
    let fixture = std::cell::RefCell::new(Fixture::new());
    common::paired(
        "point maze (1 core)",
        "bare mj_step",
        || fixture.borrow_mut().bare_block(),
        "Env::step",
        || fixture.borrow_mut().env_block(),
    );
    let mut group = c.benchmark_group("point_maze");
    group.throughput(Throughput::Elements(BLOCK as u64));
    group.bench_function("bare_mj_step_x1000", |b| {
        b.iter(|| fixture.borrow_mut().bare_block())
    });
    group.bench_function("env_step_x1000", |b| {
        b.iter(|| fixture.borrow_mut().env_block())
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
