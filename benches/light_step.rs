//! The lightweight point maze against the MuJoCo point maze, both through `Env::step` on the
//! SiMPL maze with the same actions (one core). Target: the light simulator ≥ 10× faster.

mod common;

use std::cell::RefCell;
use std::sync::Arc;

use common::EnvDriver;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use simpl::env::light::{LightMazeEnv, LightParams};
use simpl::env::maze::{GoalSet, Layout, MazeTask, PointMazeEnv};

const BLOCK: usize = 1000;

fn bench(c: &mut Criterion) {
    let layout = Arc::new(Layout::simpl());
    let task = MazeTask::simpl(GoalSet::Target.goals().unwrap()[8]);
    let mujoco = PointMazeEnv::new(layout.clone(), task.clone()).unwrap();
    let light = LightMazeEnv::light(layout, task, LightParams::default()).unwrap();
    let mujoco = RefCell::new(EnvDriver::new(mujoco, 0));
    let light = RefCell::new(EnvDriver::new(light, 0));
    common::paired(
        "point maze, light vs MuJoCo (1 core)",
        "MuJoCo Env::step",
        || mujoco.borrow_mut().block(BLOCK),
        "light Env::step",
        || light.borrow_mut().block(BLOCK),
    );
    let mut group = c.benchmark_group("light_vs_mujoco");
    group.throughput(Throughput::Elements(BLOCK as u64));
    group.bench_function("mujoco_env_step_x1000", |b| {
        b.iter(|| mujoco.borrow_mut().block(BLOCK))
    });
    group.bench_function("light_env_step_x1000", |b| {
        b.iter(|| light.borrow_mut().block(BLOCK))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
