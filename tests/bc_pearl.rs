//! The behaviour-cloning policy and BC+PEARL: BC learns the dataset's actions and resumes
//! exactly; its flat artefact passes actions through; SiMPL's meta-training and phase 3 run on
//! it through the pipeline's `bc`, `bc-pearl-meta` and `bc-pearl` stages.

mod common;

use std::path::Path;

use simpl::data::maze::{MazeDataConfig, MazeSource};
use simpl::data::{Dataset, Target, generate};
use simpl::experiment::{Preset, run_pipeline};
use simpl::skill::{BC_ARTEFACT, BcConfig, BcRow, FrozenSkills, Split, train_bc};
use tch::{Device, Kind, Tensor};

fn dataset(dir: &Path) -> Dataset {
    let source = MazeSource::new(MazeDataConfig {
        seed: 2,
        transitions: 6_000,
        ..MazeDataConfig::default()
    })
    .unwrap();
    let target = Target {
        transitions: Some(6_000),
        episodes: None,
        shard_size: 32,
        max_indices: 6_000,
    };
    generate(dir, &source, target).unwrap();
    Dataset::load(dir).unwrap()
}

fn small(steps: usize) -> BcConfig {
    BcConfig {
        steps,
        batch: 64,
        hidden: 32,
        layers: 2,
        validation_fraction: 0.2,
        validate_every: 50,
        checkpoint_every: 100,
        ..BcConfig::default()
    }
}

fn validation(rows: &[BcRow]) -> Vec<&BcRow> {
    rows.iter()
        .filter(|r| r.split == Split::Validation)
        .collect()
}

#[test]
fn bc_fits_the_datasets_actions_resumes_exactly_and_exports_a_flat_artefact() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(&dir.path().join("data"));
    let whole = train_bc(
        &dir.path().join("bc"),
        &data,
        &small(400),
        0,
        Device::Cpu,
        None,
    )
    .unwrap();
    let val = validation(&whole.rows);
    let (first, last) = (val[0], val[val.len() - 1]);
    println!(
        "validation NLL {:.3} → {:.3}, MSE {:.4} → {:.4}",
        first.nll, last.nll, first.mse, last.mse
    );
    assert!(last.nll < first.nll - 0.3, "{first:?} → {last:?}");
    assert!(last.mse < first.mse, "{first:?} → {last:?}");
    assert!(
        val.iter()
            .all(|r| r.min_std > 0.0 && r.min_std <= 2f64.exp()),
        "{val:?}"
    );

    // Stopped at step 250 (checkpointed there) and resumed: the same rows and artefact.
    let split = dir.path().join("split");
    train_bc(&split, &data, &small(400), 0, Device::Cpu, Some(250)).unwrap();
    let resumed = train_bc(&split, &data, &small(400), 0, Device::Cpu, None).unwrap();
    assert_eq!(resumed.resumed_from, Some(250));
    assert_eq!(resumed.rows, whole.rows);
    assert_eq!(
        std::fs::read(split.join(BC_ARTEFACT)).unwrap(),
        std::fs::read(&whole.artefact).unwrap()
    );

    // The flat artefact: horizon 1, z = a, the identity decoder, the policy as the prior.
    let flat = FrozenSkills::load(&whole.artefact, Device::Cpu).unwrap();
    assert_eq!(
        (flat.sizes.horizon, flat.sizes.z_dim, flat.sizes.state_dim),
        (1, 2, 4)
    );
    assert!(flat.sizes.identity_decoder);
    let s = Tensor::from_slice(&[10.0f32, 10.0, 0.0, 0.0, 3.0, 4.0, 1.0, -1.0]).reshape([2, 4]);
    let z = Tensor::from_slice(&[0.3f32, -1.7, 0.0, 0.9]).reshape([2, 2]);
    assert!(flat.decode(&s, &z).equal(&z));
    let p = flat.prior(&s);
    assert_eq!(p.mean.size(), [2, 2]);
    assert!(p.mean.isfinite().all().int64_value(&[]) == 1);
    let _ = Kind::Float;
}

#[test]
fn a_flat_artefact_must_have_horizon_one_and_z_equal_to_the_action() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(&dir.path().join("data"));
    let r = train_bc(
        &dir.path().join("bc"),
        &data,
        &small(10),
        0,
        Device::Cpu,
        None,
    )
    .unwrap();
    let (t, mut meta) = simpl::nn::checkpoint::load_tensors(&r.artefact).unwrap();
    meta.insert("horizon".into(), "2".into());
    let bad = dir.path().join("bad.safetensors");
    let t: Vec<(String, Tensor)> = t.into_iter().collect();
    simpl::nn::checkpoint::save_tensors(&bad, &t, &meta).unwrap();
    let e = FrozenSkills::load(&bad, Device::Cpu)
        .err()
        .expect("refused");
    assert!(e.to_string().contains("identity decoder"), "{e}");
}

#[test]
fn the_pipeline_runs_bc_pearl_from_the_dataset_to_the_target_tasks() {
    let dir = tempfile::tempdir().unwrap();
    let text = common::tiny_bc_preset(
        dir.path(),
        "bc-tiny",
        r#"["data", "bc", "bc-pearl-meta", "bc-pearl"]"#,
        "episodes = 3\nconditioning_episodes = 2",
    );
    let preset = Preset::parse(&text, Path::new("bc-tiny.toml")).unwrap();
    let report = run_pipeline(&preset, dir.path(), Device::Cpu).unwrap();
    let run = dir.path().join("bc-tiny");
    assert!(run.join("bc").join(BC_ARTEFACT).is_file());
    assert!(run.join("bc-pearl").join("meta.safetensors").is_file());
    assert!(report.contains("## Behaviour-cloning policy"), "{report}");
    assert!(report.contains("## BC+PEARL meta-training"), "{report}");
    assert!(report.contains("(bc-pearl/returns.png)"), "{report}");
    assert!(report.contains("| BC+PEARL |"), "{report}");
    let rows =
        simpl::experiment::target::read_rows(&run.join("targets/bcpearl-task7-seed0/metrics.csv"))
            .unwrap();
    assert_eq!(rows.len(), 3);
    // BC+PEARL's target stage needs its meta-training first, or its artefact.
    let e = Preset::parse(
        &text.replace(
            r#"stages = ["data", "bc", "bc-pearl-meta", "bc-pearl"]"#,
            r#"stages = ["bc-pearl-meta", "bc"]"#,
        ),
        Path::new("p.toml"),
    )
    .unwrap_err();
    assert!(e.to_string().contains("\"bc\""), "{e}");
    let alone = Preset::parse(
        &text.replace(
            r#"stages = ["data", "bc", "bc-pearl-meta", "bc-pearl"]"#,
            r#"stages = ["bc-pearl"]"#,
        ),
        Path::new("p.toml"),
    )
    .unwrap();
    let e = run_pipeline(&alone, &dir.path().join("other"), Device::Cpu).unwrap_err();
    assert!(e.to_string().contains("bc-pearl-meta"), "{e}");
}
