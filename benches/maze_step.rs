//! Point-maze `Env::step` against a bare `mj_step` loop on the same compiled model (one core).
//! Target: the Env reaches at least 0.8 of the bare loop. Then the bare loop on the cell-box
//! walls against the merged ones (one box per maximal rectangle of wall cells). Then one
//! environment against 64 stepped in turn on one core, the Python vector env's work without
//! Python: each of the 64 has its own `mjData`, which no longer stays in cache.

mod common;

use std::cell::RefCell;
use std::sync::Arc;

use common::{BareDriver, EnvDriver};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use simpl::env::maze::{
    GoalSet, Layout, MazeTask, PointMazeEnv, WallGeometry, point_maze_model, point_maze_model_with,
};

const BLOCK: usize = 1000;
/// The vector env of `docs/python.md`'s profile: 64 environments.
const MANY: usize = 64;

fn bench(c: &mut Criterion) {
    let layout = Arc::new(Layout::simpl());
    let model = point_maze_model(&layout).unwrap();
    let goal = GoalSet::Target.goals().unwrap()[8];
    let env =
        PointMazeEnv::with_model(model.clone(), layout.clone(), MazeTask::simpl(goal)).unwrap();
    let env = RefCell::new(EnvDriver::new(env, 0));
    let start = |d: &mut simpl::mujoco::Data| d.qpos_mut().copy_from_slice(&[10.0, 10.0]);
    let merged = point_maze_model_with(&layout, WallGeometry::Merged).unwrap();
    let merged = RefCell::new(BareDriver::new(merged, 1, 1.0, 2000, start));
    let bare = RefCell::new(BareDriver::new(model, 1, 1.0, 2000, start));
    common::paired(
        "point maze (1 core)",
        "bare mj_step",
        || bare.borrow_mut().block(BLOCK),
        "Env::step",
        || env.borrow_mut().block(BLOCK),
    );
    common::paired(
        "point maze walls (1 core)",
        "cell boxes",
        || bare.borrow_mut().block(BLOCK),
        "merged boxes",
        || merged.borrow_mut().block(BLOCK),
    );
    // One compiled model for all, as the Python package shares one per layout.
    let shared = point_maze_model(&layout).unwrap();
    let many: Vec<_> = (0..MANY as u64)
        .map(|seed| {
            let env =
                PointMazeEnv::with_model(shared.clone(), layout.clone(), MazeTask::simpl(goal))
                    .unwrap();
            EnvDriver::new(env, seed)
        })
        .collect();
    let many = RefCell::new(many);
    common::paired(
        "point maze, environments stepped in turn (1 core)",
        "one environment",
        || env.borrow_mut().block(BLOCK),
        &format!("{MANY} environments"),
        || {
            let mut steps = 0;
            for _ in 0..BLOCK / MANY {
                for d in many.borrow_mut().iter_mut() {
                    steps += d.block(1);
                }
            }
            steps
        },
    );
    let mut group = c.benchmark_group("point_maze");
    group.throughput(Throughput::Elements(BLOCK as u64));
    group.bench_function("bare_mj_step_x1000", |b| {
        b.iter(|| bare.borrow_mut().block(BLOCK))
    });
    group.bench_function("env_step_x1000", |b| {
        b.iter(|| env.borrow_mut().block(BLOCK))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
