//! Kitchen `Env::step` against a bare loop of 40 `mj_step`s on the same compiled model (one
//! core), with contacts and constraint rows per physics step. Targets: ratio ≥ 0.8 and
//! ≥ 800 env steps/s. Then the primitive scene against the original mesh scene, the same
//! `Env::step` on the same actions (target: primitive ≥ 4× as fast).

mod common;

use std::cell::RefCell;

use common::{EnvDriver, random_actions};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use simpl::env::kitchen::{
    CONTROL_DT, FRAME_SKIP, KitchenConfig, KitchenEnv, KitchenSceneKind, KitchenTask, kitchen_model,
};
use simpl::mujoco::Data;

const BLOCK: usize = 20;

/// The same velocity-to-target law without the Env: ctrl = qpos + 2·a·dt, 40 bare steps.
struct Bare {
    data: Data,
    actions: Vec<Vec<f64>>,
    cursor: usize,
    contacts: usize,
    rows: usize,
    iterations: usize,
    substeps: usize,
}

impl Bare {
    fn block(&mut self, n: usize) -> u64 {
        for _ in 0..n {
            let a = &self.actions[self.cursor % self.actions.len()];
            self.cursor += 1;
            for (i, ai) in a.iter().enumerate() {
                let target = self.data.qpos()[i] + 2.0 * ai * CONTROL_DT;
                self.data.ctrl_mut()[i] = target;
            }
            for _ in 0..FRAME_SKIP {
                self.data.step_unchecked();
                self.contacts += self.data.ncon();
                self.rows += self.data.nefc();
                self.iterations += self.data.solver_iterations();
                self.substeps += 1;
            }
            if self.cursor.is_multiple_of(280) {
                self.data.reset_keyframe(0).unwrap();
            }
        }
        n as u64
    }
}

fn bench(c: &mut Criterion) {
    let model = kitchen_model().unwrap();
    let env = KitchenEnv::with_model(
        model.clone(),
        KitchenTask::mixed(),
        KitchenConfig::default(),
    )
    .unwrap();
    let env = RefCell::new(EnvDriver::new(env, 0));
    let mut data = Data::new(model).unwrap();
    data.reset_keyframe(0).unwrap();
    let bare = RefCell::new(Bare {
        data,
        actions: random_actions(9, 4096, 0),
        cursor: 0,
        contacts: 0,
        rows: 0,
        iterations: 0,
        substeps: 0,
    });
    let ratio = common::paired(
        "kitchen (1 core)",
        "bare 40 x mj_step",
        || bare.borrow_mut().block(BLOCK),
        "Env::step",
        || env.borrow_mut().block(BLOCK),
    );
    let b = bare.borrow();
    println!(
        "kitchen: {:.0} env steps/s; per physics step {:.2} contacts, {:.1} constraint rows, {:.2} solver iterations ({:.1} µs per mj_step in the bare loop)",
        ratio.candidate,
        b.contacts as f64 / b.substeps as f64,
        b.rows as f64 / b.substeps as f64,
        b.iterations as f64 / b.substeps as f64,
        1e6 / (ratio.baseline * FRAME_SKIP as f64)
    );
    drop(b);
    match KitchenEnv::new(
        KitchenTask::mixed(),
        KitchenConfig {
            scene: KitchenSceneKind::Mesh,
            ..KitchenConfig::default()
        },
    ) {
        Ok(mesh) => {
            let mesh = RefCell::new(EnvDriver::new(mesh, 0));
            let scenes = common::paired(
                "kitchen scenes (1 core)",
                "mesh Env::step",
                || mesh.borrow_mut().block(BLOCK),
                "primitive Env::step",
                || env.borrow_mut().block(BLOCK),
            );
            println!(
                "kitchen scenes: the primitive scene is {:.2}x as fast as the mesh scene",
                scenes.value()
            );
        }
        Err(e) => println!("kitchen scenes: mesh scene not measured: {e}"),
    }
    let mut group = c.benchmark_group("kitchen");
    group.throughput(Throughput::Elements(BLOCK as u64));
    group.bench_function("bare_40x_mj_step_x20", |bch| {
        bch.iter(|| bare.borrow_mut().block(BLOCK))
    });
    group.bench_function("env_step_x20", |bch| {
        bch.iter(|| env.borrow_mut().block(BLOCK))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
