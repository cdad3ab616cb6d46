//! Hierarchical maze rollouts (32 environments in two lockstep chunks of 16, batched skill
//! inference per chunk, one worker per thread): low-level steps/s with 1 and 2 threads. Target scaling ≥ 1.8×.

mod common;

use std::cell::RefCell;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use simpl::env::maze::{Layout, MazeTask, PointMazeEnv, point_maze_model};
use simpl::nn::seeding::standard_normal;
use simpl::rng::{Rng, stream};
use simpl::rollout::{RolloutWorker, parallel_hierarchical_episodes};
use simpl::skill::{FrozenSkills, SkillConfig, SkillModel, export_artefact};
use tch::{Device, Tensor};

const ENVS: usize = 32;

/// Per-environment noise streams, so results do not depend on how environments are split.
fn selector() -> impl FnMut(&Tensor, &[usize]) -> Tensor + Send {
    let mut rngs: Vec<Rng> = (0..ENVS as u64)
        .map(|i| stream(0, "bench-rollout", i))
        .collect();
    move |s: &Tensor, idx: &[usize]| {
        let rows: Vec<Tensor> = idx
            .iter()
            .map(|&i| standard_normal(&[1, 10], &mut rngs[i], Device::Cpu))
            .collect();
        let z = Tensor::cat(&rows, 0);
        assert_eq!(z.size()[0], s.size()[0]);
        z
    }
}

fn bench(c: &mut Criterion) {
    tch::set_num_threads(1);
    let dir = tempfile::tempdir().unwrap();
    let model = SkillModel::new(SkillConfig::default(), 4, 2, Device::Cpu);
    export_artefact(&model, &dir.path().join("skills.safetensors")).unwrap();
    let skills = FrozenSkills::load(&dir.path().join("skills.safetensors"), Device::Cpu).unwrap();
    let layout = Arc::new(Layout::simpl());
    let physics = point_maze_model(&layout).unwrap();
    let task = MazeTask {
        horizon: 200,
        terminate_on_success: false,
        ..MazeTask::simpl([1.0, 19.0])
    };
    let mut envs: Vec<PointMazeEnv> = (0..ENVS)
        .map(|_| PointMazeEnv::with_model(physics.clone(), layout.clone(), task.clone()).unwrap())
        .collect();
    let pools = [1, 2].map(|n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    });
    let mut workers: [Vec<_>; 2] = [1, 2].map(|n| {
        (0..n)
            .map(|_| RolloutWorker {
                skills: skills.duplicate(),
                select: selector(),
            })
            .collect()
    });
    let seeds: Vec<u64> = (0..ENVS as u64).collect();
    let mut run = |threads: usize| {
        let eps = parallel_hierarchical_episodes(
            &mut envs,
            ENVS / 2,
            &mut workers[threads - 1],
            &seeds,
            &pools[threads - 1],
        )
        .unwrap();
        eps.iter().map(|e| e.steps as u64).sum::<u64>()
    };
    let run = RefCell::new(&mut run);
    common::paired(
        "hierarchical maze rollout, 32 envs",
        "1 thread",
        || (run.borrow_mut())(1),
        "2 threads",
        || (run.borrow_mut())(2),
    );
    let mut group = c.benchmark_group("rollout");
    group.sample_size(10);
    group.bench_function("hierarchical_32_envs_200_steps_1_thread", |b| {
        b.iter(|| (run.borrow_mut())(1))
    });
    group.bench_function("hierarchical_32_envs_200_steps_2_threads", |b| {
        b.iter(|| (run.borrow_mut())(2))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
