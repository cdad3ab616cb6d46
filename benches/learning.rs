//! Network updates: one SAC update at batch 256 and 1024 (4 × 256 MLPs, kitchen-sized
//! 60-d states and 9-d actions), one prior-regularised SAC update (maze, 3 × 256), and one
//! skill-model training step at batch 128 (the SPiRL architecture on 60-d kitchen states), and
//! one SiMPL meta-update at the maze presets' sizes (2 prior + 4 posterior contexts of 1024 or
//! 2048 transitions, 256 RL rows per task, 3 × 128 or 3 × 256 networks): the three sizes
//! separate the encoder's share (context size) from the networks' (width), so a preset's
//! update budget can be set from them.

use std::rc::Rc;

use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use simpl::meta::{SimplAgent, SimplConfig, TaskBuffers};
use simpl::nn::Adam;
use simpl::nn::seeding::standard_normal;
use simpl::rl::{PriorSac, PriorSacConfig, ReplayBuffer, Sac, SacConfig, Transition};
use simpl::skill::{FrozenSkills, SkillConfig, SkillModel, export_artefact};
use tch::{Device, Kind, Tensor};

fn filled(state: usize, action: usize, n: usize) -> ReplayBuffer {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut b = ReplayBuffer::new(n, state, action);
    let mut v = |d: usize| -> Vec<f32> {
        (0..d)
            .map(|_| rand::Rng::random_range(&mut rng, -1.0..1.0))
            .collect()
    };
    let ep: Vec<Transition> = (0..n)
        .map(|_| Transition {
            s: v(state),
            a: v(action),
            r: 0.5,
            done: false,
            s2: v(state),
        })
        .collect();
    b.push_episode(ep);
    b
}

fn bench(c: &mut Criterion) {
    // The allocator settings and numerics `simpl` runs with (SIMPL_MALLOC=system for glibc's
    // defaults, SIMPL_NUMERICS=native for the machine's own code paths).
    if let Some(e) = simpl::startup::reexec_with_settings() {
        println!("going on with glibc's malloc defaults and native numerics: {e}");
    }
    println!("numerics: {}", simpl::numerics::label());
    tch::set_num_threads(1);
    let mut rng = simpl::rng::stream(0, "bench", 0);
    let mut group = c.benchmark_group("updates");
    group.sample_size(20);
    for batch in [256usize, 1024] {
        let replay = filled(60, 9, 4096);
        let mut sac = Sac::new(
            60,
            9,
            SacConfig {
                batch,
                hidden: vec![256; 4],
                ..SacConfig::default()
            },
            Device::Cpu,
        );
        group.bench_function(format!("sac_update_batch{batch}_4x256"), |b| {
            b.iter(|| {
                let batch = replay.sample(batch, &mut rng, Device::Cpu);
                sac.update(&batch, &mut rng)
            })
        });
    }
    let dir = tempfile::tempdir().unwrap();
    let model = SkillModel::new(SkillConfig::default(), 4, 2, Device::Cpu);
    export_artefact(&model, &dir.path().join("skills.safetensors")).unwrap();
    let skills =
        Rc::new(FrozenSkills::load(&dir.path().join("skills.safetensors"), Device::Cpu).unwrap());
    let prior_sac = PriorSacConfig::default();
    let sizes = skills.sizes;
    let mut agent = PriorSac::new(skills, 0, prior_sac.clone(), Device::Cpu);
    let replay = filled(4, 10, 4096);
    let shape = serde_json::json!({
        "kind": "prior_sac", "s": sizes.state_dim, "z": sizes.z_dim, "hidden": prior_sac.hidden,
        "prior_hidden": sizes.hidden, "prior_layers": sizes.prior_layers, "batch": 256,
        "buffer": 4096,
    });
    beside_pytorch("prior_sac_update_batch256_3x256_maze", shape, || {
        let batch = replay.sample(256, &mut rng, Device::Cpu);
        agent.update(&batch, &mut rng);
    });
    group.bench_function("prior_sac_update_batch256_3x256_maze", |b| {
        b.iter(|| {
            let batch = replay.sample(256, &mut rng, Device::Cpu);
            agent.update(&batch, &mut rng)
        })
    });
    let skill = SkillModel::new(
        SkillConfig {
            beta: 5e-4,
            ..SkillConfig::default()
        },
        60,
        9,
        Device::Cpu,
    );
    let mut opt = Adam::radam(&skill.vs, 1e-3);
    let obs = Tensor::randn([128, 10, 60], (Kind::Float, Device::Cpu));
    let actions = Tensor::randn([128, 10, 9], (Kind::Float, Device::Cpu));
    let sc = &skill.config;
    let shape = serde_json::json!({
        "kind": "skill", "s": 60, "a": 9, "z": sc.z_dim, "hidden": sc.hidden,
        "lstm_embed": sc.lstm_embed, "lstm_hidden": sc.lstm_hidden,
        "encoder_out": sc.encoder_out, "decoder_layers": sc.decoder_layers,
        "prior_layers": sc.prior_layers, "batch": 128, "horizon": 10, "beta": sc.beta,
    });
    beside_pytorch("skill_model_step_batch128_kitchen", shape, || {
        let eps = standard_normal(&[128, 10], &mut rng, Device::Cpu);
        let losses = skill.losses(&obs, &actions, true, Some(&eps));
        opt.backward_step(&losses.total, None);
    });
    group.bench_function("skill_model_step_batch128_kitchen", |b| {
        b.iter(|| {
            let eps = standard_normal(&[128, 10], &mut rng, Device::Cpu);
            let losses = skill.losses(&obs, &actions, true, Some(&eps));
            opt.backward_step(&losses.total, None);
        })
    });
    // SiMPL's meta-update on 8 maze tasks with filled buffers (one reward per 500 transitions).
    let buffers: Vec<TaskBuffers> = (0..8)
        .map(|_| {
            let mut b = TaskBuffers::new(4096, 4096, 4, 10);
            let mut enc = filled(4, 10, 4096);
            let ep: Vec<Transition> = enc
                .transitions()
                .enumerate()
                .map(|(i, t)| Transition {
                    r: if i % 500 == 0 { 1.0 } else { 0.0 },
                    ..t.clone()
                })
                .collect();
            enc = ReplayBuffer::new(4096, 4, 10);
            enc.push_episode(ep);
            b.enc = enc;
            b.rl = filled(4, 10, 4096);
            b
        })
        .collect();
    // The maze-quick preset's own update (1 prior + 5 posterior tasks, 64-wide encoder).
    let quick = simpl::experiment::Preset::load("maze-quick")
        .unwrap()
        .meta
        .simpl;
    let mut configs: Vec<(String, SimplConfig)> =
        vec![("simpl_meta_update_maze_quick".into(), quick)];
    for (hidden, context) in [(128, 1024), (128, 2048), (256, 1024)] {
        configs.push((
            format!("simpl_meta_update_3x{hidden}_2x4+4x{context}_rows6x256"),
            SimplConfig {
                hidden: vec![hidden; 3],
                batch: 256,
                n_prior_batch: 2,
                n_post_batch: 4,
                post_context: context,
                ..SimplConfig::maze()
            },
        ));
    }
    for (name, config) in configs {
        let dir = tempfile::tempdir().unwrap();
        let model = SkillModel::new(SkillConfig::default(), 4, 2, Device::Cpu);
        export_artefact(&model, &dir.path().join("skills.safetensors")).unwrap();
        let skills = Rc::new(
            FrozenSkills::load(&dir.path().join("skills.safetensors"), Device::Cpu).unwrap(),
        );
        let mut agent = SimplAgent::new(skills.clone(), buffers.len(), config.clone(), Device::Cpu);
        if name == "simpl_meta_update_maze_quick" {
            let sizes = &skills.sizes;
            let shape = serde_json::json!({
                "kind": "simpl", "s": sizes.state_dim, "z": sizes.z_dim, "e": config.e_dim,
                "hidden": config.hidden, "enc_hidden": config.encoder_hidden, "heads": 4,
                "points": 32, "slope": config.encoder_head_slope, "prior_hidden": sizes.hidden,
                "prior_layers": sizes.prior_layers, "batch": config.batch,
                "n_prior": config.n_prior_batch, "n_post": config.n_post_batch,
                "prior_ctx": config.prior_context, "post_ctx": config.post_context,
                "buffer": 4096,
            });
            beside_pytorch(&name, shape, || {
                agent.update(&buffers, &mut rng);
            });
        }
        group.bench_function(name, |b| b.iter(|| agent.update(&buffers, &mut rng)));
    }
    group.finish();
}

/// The same step in PyTorch (`scripts/bench-torch`, the project's `.venv`), timed in this run
/// beside ours, one thread each: three rounds of 30 of ours then 30 of PyTorch's, alternated so
/// that a load elsewhere on the machine falls on both; each round's ratio of medians, and the
/// median of the three.
fn beside_pytorch(name: &str, shape: serde_json::Value, mut ours: impl FnMut()) {
    let python = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/bench-torch");
    if !python.is_file() {
        println!(
            "{name} beside PyTorch: skipped, no {} (run scripts/setup)",
            python.display()
        );
        return;
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut shape = shape;
    shape["iters"] = 30.into();
    for _ in 0..5 {
        ours();
    }
    let mut rounds = Vec::new();
    let mut version = String::from("?");
    for _ in 0..3 {
        let mine = median(
            (0..30)
                .map(|_| {
                    let t = std::time::Instant::now();
                    ours();
                    t.elapsed().as_secs_f64() * 1e3
                })
                .collect(),
        );
        // PyTorch as its users run it: the allocator's defaults (ours may be tuned).
        let out = std::process::Command::new(&python)
            .env_remove("GLIBC_TUNABLES")
            .arg(&script)
            .arg(shape.to_string())
            .output();
        let theirs = out.ok().and_then(|o| {
            let v: serde_json::Value = serde_json::from_slice(&o.stdout).ok()?;
            version = v["torch"].as_str().unwrap_or("?").to_string();
            let ms: Vec<f64> = v["ms"]
                .as_array()?
                .iter()
                .filter_map(|x| x.as_f64())
                .collect();
            (!ms.is_empty()).then(|| median(ms))
        });
        match theirs {
            Some(t) => rounds.push((mine, t)),
            None => {
                println!(
                    "{name} beside PyTorch: {} gave no timings",
                    script.display()
                );
                return;
            }
        }
    }
    let ratios: Vec<f64> = rounds.iter().map(|(m, t)| m / t).collect();
    let shown: Vec<String> = rounds
        .iter()
        .map(|(m, t)| format!("{m:.1}/{t:.1}"))
        .collect();
    println!(
        "{name} beside PyTorch {version}: ratio {:.2} (ours/PyTorch ms, medians of 30 per round, one thread each: {})",
        median(ratios),
        shown.join(", ")
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
