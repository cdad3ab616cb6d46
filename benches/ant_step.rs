//! Ant-maze `Env::step` against a bare loop of 5 `mj_step`s on the same compiled model (one
//! core). Target: the Env reaches at least 0.8 of the bare loop. Then the bare loop on the
//! cell-box walls against the merged ones.

mod common;

use std::cell::RefCell;

use common::{BareDriver, EnvDriver};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use simpl::env::maze::{
    ANT_FRAME_SKIP, ANT_TORQUE, AntMazeEnv, AntMazeTask, Layout, WallGeometry, ant_maze_model,
    ant_maze_model_with,
};

const BLOCK: usize = 100;

fn bench(c: &mut Criterion) {
    let layout = Layout::named("ant-umaze").unwrap();
    let model = ant_maze_model(&layout).unwrap();
    let task = AntMazeTask::d4rl(&layout).unwrap();
    let horizon = task.horizon;
    let env = AntMazeEnv::with_model(model.clone(), &layout, task).unwrap();
    let env = RefCell::new(EnvDriver::new(env, 0));
    let merged = RefCell::new(BareDriver::new(
        ant_maze_model_with(&layout, WallGeometry::Merged).unwrap(),
        ANT_FRAME_SKIP,
        ANT_TORQUE,
        horizon,
        |_| {},
    ));
    let bare = RefCell::new(BareDriver::new(
        model,
        ANT_FRAME_SKIP,
        ANT_TORQUE,
        horizon,
        |_| {},
    ));
    common::paired(
        "ant maze (1 core)",
        "bare 5 x mj_step",
        || bare.borrow_mut().block(BLOCK),
        "Env::step",
        || env.borrow_mut().block(BLOCK),
    );
    common::paired(
        "ant maze walls (1 core)",
        "cell boxes",
        || bare.borrow_mut().block(BLOCK),
        "merged boxes",
        || merged.borrow_mut().block(BLOCK),
    );
    let mut group = c.benchmark_group("ant_maze");
    group.throughput(Throughput::Elements(BLOCK as u64));
    group.bench_function("bare_5x_mj_step_x100", |b| {
        b.iter(|| bare.borrow_mut().block(BLOCK))
    });
    group.bench_function("env_step_x100", |b| {
        b.iter(|| env.borrow_mut().block(BLOCK))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
