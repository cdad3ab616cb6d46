//! Phase 1: the skill model trains, round-trips through its artefact, and resumes exactly.

mod common;

use std::path::Path;

use simpl::data::maze::{MazeDataConfig, MazeSource};
use simpl::data::{Dataset, Target, generate};
use simpl::skill::eval::{Arm, SkillEvalConfig, maze_arm};
use simpl::skill::{FrozenSkills, SkillConfig, SkillModel, Split, train_skills};
use tch::{Device, Kind, Tensor};

const HALF_LOG_2PI: f64 = 0.918_938_533_204_672_7;

fn dataset(dir: &Path) -> Dataset {
    dataset_of_seed(dir, 4)
}

fn dataset_of_seed(dir: &Path, seed: u64) -> Dataset {
    let source = MazeSource::new(MazeDataConfig {
        seed,
        transitions: 10_000,
        ..MazeDataConfig::default()
    })
    .unwrap();
    let target = Target {
        transitions: Some(10_000),
        episodes: None,
        shard_size: 32,
        max_indices: 10_000,
    };
    generate(dir, &source, target).unwrap();
    Dataset::load(dir).unwrap()
}

/// The shared small model, validating and checkpointing every 20 steps on a 20 % split.
fn tiny(steps: usize) -> SkillConfig {
    SkillConfig {
        validation_fraction: 0.2,
        validate_every: 20,
        checkpoint_every: 20,
        ..common::small_skills(steps)
    }
}

#[test]
fn tiny_dataset_trains_and_validation_reconstruction_falls() {
    let data_dir = tempfile::tempdir().unwrap();
    let run = tempfile::tempdir().unwrap();
    let d = dataset(data_dir.path());
    let report = train_skills(run.path(), &d, &tiny(240), 0, Device::Cpu, None).unwrap();
    let val = report.validation();
    // The Gaussian NLL minus its constant is half the mean squared error.
    let mse = |nll: f64| 2.0 * (nll - HALF_LOG_2PI);
    let (first, last) = (
        mse(val[0].reconstruction),
        mse(val.last().unwrap().reconstruction),
    );
    assert!(last < 0.7 * first, "validation MSE {first} → {last}");
    let (p0, p1) = (val[0].prior_nll, val.last().unwrap().prior_nll);
    assert!(p1 < p0, "prior NLL {p0} → {p1}");
    for f in [
        "metrics.csv",
        "plots/losses.png",
        "plots/losses.svg",
        "skills.safetensors",
        "checkpoints/latest.safetensors",
    ] {
        assert!(run.path().join(f).exists(), "{f} missing");
    }
}

#[test]
fn artefact_round_trip_is_identical_and_the_decoder_deterministic() {
    let data_dir = tempfile::tempdir().unwrap();
    let run = tempfile::tempdir().unwrap();
    let d = dataset(data_dir.path());
    let config = tiny(40);
    train_skills(run.path(), &d, &config, 1, Device::Cpu, None).unwrap();
    let frozen = FrozenSkills::load(&run.path().join("skills.safetensors"), Device::Cpu).unwrap();
    assert_eq!(
        (
            frozen.sizes.horizon,
            frozen.sizes.z_dim,
            frozen.sizes.state_dim,
            frozen.sizes.action_dim
        ),
        (10, 10, 4, 2)
    );
    let states = Tensor::randn([16, 4], (Kind::Float, Device::Cpu));
    let z = Tensor::randn([16, 10], (Kind::Float, Device::Cpu));
    let a1 = frozen.decode(&states, &z);
    let a2 = frozen.decode(&states, &z);
    assert!(a1.equal(&a2), "decoder is deterministic");
    // A single row decodes the same alone as in a batch (BatchNorm in inference mode).
    assert!(
        frozen
            .decode(&states.narrow(0, 0, 1), &z.narrow(0, 0, 1))
            .allclose(&a1.narrow(0, 0, 1), 1e-6, 1e-6, false)
    );
    let again = FrozenSkills::load(&run.path().join("skills.safetensors"), Device::Cpu).unwrap();
    assert!(again.decode(&states, &z).equal(&a1));
    assert!(again.prior(&states).mean.equal(&frozen.prior(&states).mean));
    // Loading a training checkpoint as an artefact is refused with the reason.
    let err = FrozenSkills::load(
        &run.path().join("checkpoints/latest.safetensors"),
        Device::Cpu,
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("simpl-skills/1"), "{err}");
    // Prior rollouts run in the MuJoCo maze.
    let eval = SkillEvalConfig {
        episodes: 2,
        horizon: 60,
        ..SkillEvalConfig::default()
    };
    let r = maze_arm(Some(&frozen), Arm::Prior, &eval, 0).unwrap();
    assert!(r.cells_visited >= 1 && r.coverage <= 1.0);
    let _ = SkillModel::new(config, 4, 2, Device::Cpu);
}

#[test]
fn resuming_continues_the_loss_curve_exactly() {
    let data_dir = tempfile::tempdir().unwrap();
    let d = dataset(data_dir.path());
    let config = tiny(60);
    let whole = tempfile::tempdir().unwrap();
    let uninterrupted = train_skills(whole.path(), &d, &config, 7, Device::Cpu, None).unwrap();
    let split = tempfile::tempdir().unwrap();
    // "Killed" after step 40 (the last checkpoint), then restarted in the same directory.
    let first = train_skills(split.path(), &d, &config, 7, Device::Cpu, Some(40)).unwrap();
    assert_eq!(first.resumed_from, None);
    let resumed = train_skills(split.path(), &d, &config, 7, Device::Cpu, None).unwrap();
    assert_eq!(resumed.resumed_from, Some(40));
    assert_eq!(resumed.metrics, uninterrupted.metrics);
    let a = FrozenSkills::load(&whole.path().join("skills.safetensors"), Device::Cpu).unwrap();
    let b = FrozenSkills::load(&split.path().join("skills.safetensors"), Device::Cpu).unwrap();
    let s = Tensor::randn([8, 4], (Kind::Float, Device::Cpu));
    let z = Tensor::randn([8, 10], (Kind::Float, Device::Cpu));
    assert!(a.decode(&s, &z).equal(&b.decode(&s, &z)));
    // Another seed in the same directory is refused instead of mixing runs.
    let err = train_skills(split.path(), &d, &config, 8, Device::Cpu, None)
        .err()
        .unwrap();
    assert!(err.to_string().contains("another seed"), "{err}");
}

#[test]
fn the_kitchen_skill_model_trains_on_generated_kitchen_data() {
    use simpl::data::kitchen::{KitchenDataConfig, generate_kitchen};
    let data = tempfile::tempdir().unwrap();
    let config = KitchenDataConfig {
        seed: 3,
        episodes: 3,
        ..KitchenDataConfig::default()
    };
    generate_kitchen(data.path(), config, Some(2)).unwrap();
    let d = Dataset::load(data.path()).unwrap();
    assert_eq!(
        (d.manifest.layout.obs_dim, d.manifest.layout.action_dim),
        (60, 9)
    );
    let run = tempfile::tempdir().unwrap();
    let skill = SkillConfig {
        beta: 5e-4,
        validation_fraction: 0.34,
        ..tiny(200)
    };
    let report = train_skills(run.path(), &d, &skill, 0, Device::Cpu, None).unwrap();
    // Two training episodes: the fit to them (not generalisation) is what this checks.
    let train: Vec<_> = report
        .metrics
        .iter()
        .filter(|m| m.split == Split::Train)
        .collect();
    let mse = |nll: f64| 2.0 * (nll - HALF_LOG_2PI);
    let (first, last) = (
        mse(train[0].reconstruction),
        mse(train.last().unwrap().reconstruction),
    );
    assert!(last < 0.8 * first, "train MSE {first} → {last}");
    let frozen = FrozenSkills::load(&report.artefact, Device::Cpu).unwrap();
    assert_eq!((frozen.sizes.state_dim, frozen.sizes.action_dim), (60, 9));
    reconstruction_probe(run.path(), &d, &frozen);
}

/// The reconstruction probe on the kitchen run above: the whole model loads from the checkpoint
/// (its decoder is the artefact's), every arm follows every trajectory, and the skills read
/// from the data reproduce its actions better than the prior's.
fn reconstruction_probe(run: &Path, d: &Dataset, frozen: &FrozenSkills) {
    use simpl::experiment::skill_reconstruction::{ReconstructionArm, reconstruct};
    let trained = simpl::skill::load_trained_model(run, d, Device::Cpu).unwrap();
    assert_eq!(trained.step, 200, "the checkpoint's step");
    let model = trained.model;
    // The dataset is the one the checkpoint was trained on, recorded in the primitive scene.
    let other_dir = tempfile::tempdir().unwrap();
    let other = dataset(other_dir.path());
    let err = simpl::skill::load_trained_model(run, &other, Device::Cpu)
        .err()
        .expect("another dataset is refused");
    assert!(err.to_string().contains("another dataset"), "{err}");
    use simpl::env::kitchen::KitchenSceneKind;
    use simpl::experiment::skill_reconstruction::recording_scene;
    assert_eq!(recording_scene(d).unwrap(), KitchenSceneKind::Primitive);
    let mut altered = d.clone();
    altered.manifest.physics = Some("0000".into());
    let err = recording_scene(&altered).unwrap_err().to_string();
    assert!(err.contains("0000") && err.contains("regenerate"), "{err}");
    let cpu = (Kind::Float, Device::Cpu);
    let (s, z) = (Tensor::randn([5, 60], cpu), Tensor::randn([5, 10], cpu));
    let ours = tch::no_grad(|| model.decode(&s.unsqueeze(1), &z, false)).squeeze_dim(1);
    assert!(ours.allclose(&frozen.decode(&s, &z), 1e-6, 1e-6, false));

    let episodes: Vec<_> = d.episodes.iter().collect();
    let mut mse = std::collections::BTreeMap::new();
    for arm in ReconstructionArm::ALL {
        let r = reconstruct(&model, &episodes, KitchenSceneKind::Primitive, arm, 4).unwrap();
        assert_eq!(r.episodes, 3);
        // Each trajectory's first subtask is due from the start, and each later one once the
        // one before it is done: due = done + the trajectories that stopped short of 4.
        let done: usize = r.per_subtask.values().map(|c| c.done).sum();
        let due: usize = r.per_subtask.values().map(|c| c.due).sum();
        assert!(due >= 3 && due - done <= 3, "{arm:?}: {:?}", r.per_subtask);
        assert!(r.per_subtask.values().all(|c| c.done <= c.due));
        assert!((r.mean_completed - done as f64 / 3.0).abs() < 1e-12);
        let again = reconstruct(&model, &episodes, KitchenSceneKind::Primitive, arm, 4).unwrap();
        assert_eq!(
            (again.per_subtask, again.action_mse),
            (r.per_subtask, r.action_mse)
        );
        mse.insert(format!("{arm:?}"), r.action_mse);
    }
    assert!(mse["RecordedStates"] < mse["Prior"], "{mse:?}");

    // A model of other widths is refused, naming them.
    let maze_model = simpl::skill::SkillModel::new(tiny(1), 4, 2, Device::Cpu);
    let err = reconstruct(
        &maze_model,
        &episodes,
        KitchenSceneKind::Primitive,
        ReconstructionArm::Prior,
        0,
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("4-d states") && err.contains("60"), "{err}");
}

#[test]
fn a_resumed_phase_1_keeps_its_libtorch_threads() {
    // libtorch's thread count changes phase 1's floating-point results (measured at the quick
    // preset's sizes), so it is part of the checkpoint's fingerprint, unlike the length.
    let data_dir = tempfile::tempdir().unwrap();
    let d = dataset(data_dir.path());
    let run = tempfile::tempdir().unwrap();
    train_skills(run.path(), &d, &tiny(40), 5, Device::Cpu, Some(20)).unwrap();
    let more_threads = SkillConfig {
        threads: 2,
        ..tiny(40)
    };
    let err = train_skills(run.path(), &d, &more_threads, 5, Device::Cpu, None)
        .err()
        .unwrap();
    assert!(err.to_string().contains("another config"), "{err}");
    // A longer run of the same config extends it.
    let longer = train_skills(run.path(), &d, &tiny(60), 5, Device::Cpu, None).unwrap();
    assert_eq!(longer.resumed_from, Some(20));
    assert_eq!(longer.metrics.last().unwrap().step, 60);
}

#[test]
fn phase_1_refuses_another_dataset_on_resume_and_another_env_from_a_preset() {
    let a = tempfile::tempdir().unwrap();
    let d = dataset(a.path());
    let run = tempfile::tempdir().unwrap();
    train_skills(run.path(), &d, &tiny(40), 0, Device::Cpu, Some(20)).unwrap();
    // Another dataset (another seed) in the same run directory.
    let b = tempfile::tempdir().unwrap();
    let other = dataset_of_seed(b.path(), 5);
    let err = train_skills(run.path(), &other, &tiny(40), 0, Device::Cpu, None)
        .err()
        .unwrap();
    assert!(err.to_string().contains("another dataset"), "{err}");
    // A kitchen preset on this maze dataset is refused before training.
    let kitchen =
        simpl::experiment::Preset::parse("name = \"k\"\nenv = \"kitchen\"\n", Path::new("k.toml"))
            .unwrap();
    let err = kitchen.check_dataset(&d).unwrap_err().to_string();
    assert!(err.contains("maze") && err.contains("kitchen"), "{err}");
}

#[test]
fn an_artefact_whose_header_sizes_are_absurd_is_refused_before_any_network_is_built() {
    use simpl::nn::checkpoint::{load_tensors, save_tensors};
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("skills/skills.safetensors");
    drop(common::maze_skills(dir.path()));
    let (tensors, meta) = load_tensors(&good).unwrap();
    let tensors: Vec<(String, Tensor)> = tensors.into_iter().collect();
    for (key, value) in [
        ("hidden", "0"),
        ("decoder_layers", "100000"),
        ("z_dim", "0"),
    ] {
        let mut bad = meta.clone();
        bad.insert(key.into(), value.into());
        let path = dir.path().join(format!("{key}.safetensors"));
        // Saved anew, so its checksum is right and only the sizes are wrong.
        save_tensors(&path, &tensors, &bad).unwrap();
        let e = FrozenSkills::load(&path, Device::Cpu)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains(&format!("header {key} = {value}")), "{e}");
    }
}
