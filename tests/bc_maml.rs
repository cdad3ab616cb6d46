//! BC+MAML: the inner REINFORCE step adapts toward each task, meta-training improves what one
//! step reaches and resumes exactly, and the target runs learn from the artefact.

mod common;

use std::path::{Path, PathBuf};
use std::rc::Rc;

use common::toy::{PointLine, line_tasks, two_lines};
use simpl::baselines::maml::{TaskBatch, adapted};
use simpl::baselines::{
    AdaptationConfig, BC_MAML_ARTEFACT, BcMamlConfig, BcMamlRow, BcMamlSettings, MamlLearner,
    bc_maml_meta_train, load_bc_maml_artefact,
};
use simpl::nn::SpirlMlp;
use simpl::rl::trpo::TrpoConfig;
use simpl::rollout::flat_episode;
use simpl::skill::FrozenSkills;
use tch::{Device, Tensor, nn};

/// A flat BC artefact for the 1-D line whose policy is N(0, 0.5²) whatever the state.
fn bc_artefact(dir: &Path) -> PathBuf {
    let vs = nn::VarStore::new(Device::Cpu);
    let _ = SpirlMlp::new(&(vs.root() / "prior"), 1, 16, 2, 2);
    tch::no_grad(|| {
        for (name, mut t) in vs.variables() {
            if name.starts_with("prior.output") {
                let _ = t.zero_();
                if name.ends_with("bias") {
                    let _ = t.get(1).fill_(0.5f64.ln());
                }
            }
        }
    });
    let path = dir.join("bc.safetensors");
    FrozenSkills::export_flat(&vs, 1, 1, 16, 2, &path).unwrap();
    path
}

fn settings(iterations: usize) -> BcMamlSettings {
    BcMamlSettings {
        iterations,
        meta_batch: 2,
        hidden: vec![32, 32],
        adaptation: AdaptationConfig {
            fast_batch: 8,
            fast_lr: 0.1,
            gamma: 0.9,
            kl_coef: 1e-3,
        },
        trpo: TrpoConfig {
            max_kl: 0.02,
            ..TrpoConfig::default()
        },
        checkpoint_every: 2,
        threads: 1,
    }
}

fn config(iterations: usize, bc: &Path) -> BcMamlConfig {
    BcMamlConfig {
        training: line_tasks(),
        settings: settings(iterations),
        bc_sha256: simpl::files::sha256(bc).unwrap().0,
    }
}

fn mean_action(learner: &MamlLearner) -> f64 {
    let s = Tensor::from_slice(&[0.0f32, 0.2, -0.2, 0.4]).reshape([4, 1]);
    let (pi, _) = learner
        .policy
        .dist_and_prior_with(&s, &learner.policy.parameters());
    pi.mean.mean(tch::Kind::Float).double_value(&[])
}

#[test]
fn one_reinforce_step_moves_the_policy_toward_each_tasks_goal() {
    let dir = tempfile::tempdir().unwrap();
    let bc = Rc::new(FrozenSkills::load(&bc_artefact(dir.path()), Device::Cpu).unwrap());
    for goal in [-0.5, 0.5] {
        let start = simpl::nn::seeding::seeded(1, || {
            simpl::rl::PriorResidualPolicy::new(bc.clone(), 0, &[32, 32], Device::Cpu)
        });
        let adaptation = settings(1).adaptation;
        let mut learner = MamlLearner::new(
            bc.clone(),
            &[32, 32],
            &start.parameters(),
            adaptation.clone(),
            Device::Cpu,
        )
        .unwrap();
        assert!(
            mean_action(&learner).abs() < 1e-6,
            "starts at the BC policy"
        );
        let mut env = PointLine::new(goal, 20).unwrap();
        let mut noise = simpl::rng::stream(5, "test", 0);
        let mut stepped = None;
        for e in 0..adaptation.fast_batch {
            let ep =
                flat_episode(&mut env, e as u64, &mut |o| learner.act_one(o, &mut noise)).unwrap();
            stepped = learner.push_episode(ep);
            assert_eq!(stepped.is_some(), e + 1 == adaptation.fast_batch);
        }
        let moved = mean_action(&learner);
        assert!(moved * goal > 0.02, "goal {goal}: mean action {moved}");
        assert!(
            stepped.unwrap().kl_to_bc < 1e-4,
            "the batch was the BC policy's"
        );
    }
}

fn learning(rows: &[BcMamlRow]) -> Vec<(u64, u64, u64, u64, usize)> {
    rows.iter()
        .map(|r| {
            (
                r.pre_return.to_bits(),
                r.post_return.to_bits(),
                r.trpo.loss_after.to_bits(),
                r.adaptation_kl.to_bits(),
                r.env_steps,
            )
        })
        .collect()
}

#[test]
fn meta_training_improves_the_adapted_return_and_resumes_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let bc = bc_artefact(dir.path());
    let frozen = || Rc::new(FrozenSkills::load(&bc, Device::Cpu).unwrap());
    let learned = dir.path().join("learned");
    let r = bc_maml_meta_train(
        &learned,
        &mut two_lines(),
        frozen(),
        &config(30, &bc),
        2,
        Device::Cpu,
        None,
    )
    .unwrap();
    assert!(learned.join(BC_MAML_ARTEFACT).is_file() && learned.join("success.png").is_file());
    let mean = |rows: &[BcMamlRow], f: fn(&BcMamlRow) -> f64| {
        rows.iter().map(f).sum::<f64>() / rows.len() as f64
    };
    let (first, last) = (&r.rows[..5], &r.rows[25..]);
    let (post0, post1) = (
        mean(first, |r| r.post_return),
        mean(last, |r| r.post_return),
    );
    let accepted = r.rows.iter().filter(|r| r.trpo.accepted).count();
    println!("adapted return {post0:.2} → {post1:.2}; {accepted} of 30 outer steps accepted");
    assert!(post1 > post0 + 0.5, "{post0} → {post1}");
    assert!(r.rows.iter().all(|r| r.trpo.kl <= 0.02 + 1e-9));
    assert!(accepted >= 15, "{accepted} accepted");
    assert_eq!(r.rows.last().unwrap().env_steps, 30 * 2 * 2 * 8 * 20);

    // Stopped after 3 outer steps (checkpoint at 2) and resumed: the same rows and artefact.
    let run = |out: &Path, stop: Option<usize>| {
        bc_maml_meta_train(
            out,
            &mut two_lines(),
            frozen(),
            &config(5, &bc),
            2,
            Device::Cpu,
            stop,
        )
        .unwrap()
    };
    let whole = dir.path().join("whole");
    let a = run(&whole, None);
    let split = dir.path().join("split");
    run(&split, Some(3));
    let b = run(&split, None);
    assert_eq!(b.resumed_from, Some(3));
    assert_eq!(learning(&a.rows), learning(&b.rows));
    assert_eq!(
        std::fs::read(split.join(BC_MAML_ARTEFACT)).unwrap(),
        std::fs::read(whole.join(BC_MAML_ARTEFACT)).unwrap()
    );
    // Another BC policy cannot resume the run.
    let mut other = config(5, &bc);
    other.bc_sha256 = "0".repeat(64);
    let e = bc_maml_meta_train(
        &split,
        &mut two_lines(),
        frozen(),
        &other,
        2,
        Device::Cpu,
        None,
    )
    .expect_err("a different BC policy");
    assert!(e.to_string().contains("config"), "{e}");

    // The artefact loads as a target-task learner with the meta-trained weights, over the BC
    // policy it was meta-trained over only.
    let artefact = whole.join(BC_MAML_ARTEFACT);
    let learner = load_bc_maml_artefact(&artefact, frozen(), &bc, Device::Cpu).unwrap();
    assert_eq!(learner.config, settings(5).adaptation);
    let (stored, _) = simpl::nn::checkpoint::load_tensors(&artefact).unwrap();
    for (i, p) in learner.policy.parameters().iter().enumerate() {
        assert!(p.equal(&stored[&format!("theta{i}")]), "theta{i}");
    }
    // Meta-training moved the output layer off its zero start.
    let out = &learner.policy.parameters()[4];
    assert!(out.abs().sum(tch::Kind::Float).double_value(&[]) > 0.0);
    let other = dir.path().join("other-bc.safetensors");
    let mut bytes = std::fs::read(&bc).unwrap();
    bytes.push(b' ');
    std::fs::write(&other, bytes).unwrap();
    let Err(e) = load_bc_maml_artefact(&artefact, frozen(), &other, Device::Cpu) else {
        panic!("another BC policy was accepted");
    };
    assert!(e.to_string().contains("another BC policy"), "{e}");
}

#[test]
fn the_pipeline_runs_bc_maml_from_the_dataset_to_the_target_tasks_and_its_runs_resume() {
    use simpl::experiment::Preset;
    use simpl::experiment::pipeline::run_pipeline;
    use simpl::experiment::target::{Artefacts, Method, read_rows, run_target_with};
    let dir = tempfile::tempdir().unwrap();
    let text = common::tiny_bc_preset(
        dir.path(),
        "maml-tiny",
        r#"["data", "bc", "bc-maml-meta", "bc-maml"]"#,
        "episodes = 5",
    );
    let preset = Preset::parse(&text, Path::new("maml-tiny.toml")).unwrap();
    let report = run_pipeline(&preset, dir.path(), Device::Cpu).unwrap();
    let run = dir.path().join("maml-tiny");
    let artefact = run.join("bc-maml").join(BC_MAML_ARTEFACT);
    assert!(artefact.is_file());
    assert!(report.contains("## BC+MAML meta-training"), "{report}");
    assert!(report.contains("(bc-maml/success.png)"), "{report}");
    assert!(report.contains("| BC+MAML |"), "{report}");
    let rows = read_rows(&run.join("targets/bcmaml-task7-seed0/metrics.csv")).unwrap();
    // A REINFORCE step after every second episode.
    let updates: Vec<f64> = rows.iter().map(|r| r["updates"]).collect();
    assert_eq!(updates, vec![0.0, 1.0, 0.0, 1.0, 0.0]);

    // A target run stopped after three episodes (one pending for the next step) and resumed
    // ends as one run straight through.
    let config = preset.target.config(Method::BcMaml, 7, 0).unwrap();
    let bc = run.join("bc").join("bc.safetensors");
    let artefacts = || Artefacts {
        skills: Some(&bc),
        maml: Some(&artefact),
        ..Artefacts::default()
    };
    let whole = run_target_with(
        &dir.path().join("whole"),
        &config,
        artefacts(),
        Device::Cpu,
        None,
    )
    .unwrap();
    let split = dir.path().join("split");
    run_target_with(&split, &config, artefacts(), Device::Cpu, Some(3)).unwrap();
    let resumed = run_target_with(&split, &config, artefacts(), Device::Cpu, None).unwrap();
    let key = |rows: &[simpl::experiment::target::EpisodeRow]| -> Vec<(u64, u64)> {
        rows.iter()
            .map(|r| (r.ret.to_bits(), r.policy_loss.to_bits()))
            .collect()
    };
    assert_eq!(key(&whole), key(&resumed));
    let returns: Vec<f64> = rows.iter().map(|r| r["return"]).collect();
    let whole_returns: Vec<f64> = whole.iter().map(|r| r.ret).collect();
    assert_eq!(returns.len(), 5);
    for (a, b) in returns.iter().zip(&whole_returns) {
        assert!(
            (a - b).abs() < 1e-9,
            "the pipeline's run and this one: {a} vs {b}"
        );
    }
    // Without its artefact the target stage says which stage makes it.
    let alone = Preset::parse(
        &text.replace(
            r#"stages = ["data", "bc", "bc-maml-meta", "bc-maml"]"#,
            r#"stages = ["bc-maml"]"#,
        ),
        Path::new("p.toml"),
    )
    .unwrap();
    let e = run_pipeline(&alone, &dir.path().join("other"), Device::Cpu).unwrap_err();
    assert!(e.to_string().contains("bc-maml-meta"), "{e}");
}

/// MAML's outer gradient goes through the inner step: d/dθ of the post-update surrogate at
/// θ' = θ − α∇L_pre(θ) matches a central finite difference along a direction, and differs from
/// the first-order gradient (the surrogate's gradient at θ' with θ' treated as θ's copy).
#[test]
fn the_outer_gradient_is_second_order_through_the_inner_step() {
    let dir = tempfile::tempdir().unwrap();
    let bc = Rc::new(FrozenSkills::load(&bc_artefact(dir.path()), Device::Cpu).unwrap());
    let policy = simpl::nn::seeding::seeded(4, || {
        simpl::rl::PriorResidualPolicy::new(bc.clone(), 0, &[8], Device::Cpu)
    });
    tch::manual_seed(5);
    tch::no_grad(|| {
        for p in policy.parameters() {
            p.shallow_clone().copy_(&(p.randn_like() * 0.2));
        }
    });
    let batch = || {
        let states = Tensor::randn([64, 1], (tch::Kind::Float, Device::Cpu)) * 0.5;
        TaskBatch {
            prior: policy.prior(&states),
            actions: Tensor::randn([64, 1], (tch::Kind::Float, Device::Cpu)) * 0.5,
            advantages: Tensor::randn([64], (tch::Kind::Float, Device::Cpu)),
            states,
            kl_to_bc: 0.0,
        }
    };
    let (pre, post) = (batch(), batch());
    let surrogate = |fast: &[Tensor]| {
        let pi = policy.dist_on_prior(&post.states, &post.prior, fast);
        -(pi.log_prob(&post.actions) * &post.advantages).mean(tch::Kind::Float)
    };
    let outer = |theta: &[Tensor]| surrogate(&adapted(&policy, theta, &pre, 0.5, true));
    let theta = policy.parameters();
    // Along the output layer only: the hidden ReLUs' kinks then stay where they are, except
    // for what the inner step moves, and the finite difference stays smooth.
    let n = theta.len();
    let v: Vec<Tensor> = theta
        .iter()
        .enumerate()
        .map(|(i, p)| {
            if i + 2 >= n {
                p.randn_like()
            } else {
                p.zeros_like()
            }
        })
        .collect();
    let along = |g: &[Tensor]| -> f64 {
        g.iter()
            .zip(&v)
            .map(|(g, v)| (g * v).sum(tch::Kind::Float).double_value(&[]))
            .sum()
    };
    let second = along(&Tensor::run_backward(
        &[outer(&theta)],
        &theta,
        false,
        false,
    ));
    let fast: Vec<Tensor> = adapted(&policy, &theta, &pre, 0.5, false)
        .into_iter()
        .map(|t| t.set_requires_grad(true))
        .collect();
    let first = along(&Tensor::run_backward(
        &[surrogate(&fast)],
        &fast,
        false,
        false,
    ));
    let h = 1e-2;
    let shifted = |sign: f64| -> f64 {
        let t: Vec<Tensor> = theta
            .iter()
            .zip(&v)
            .map(|(p, v)| (p.detach() + v * (sign * h)).set_requires_grad(true))
            .collect();
        outer(&t).double_value(&[])
    };
    let fd = (shifted(1.0) - shifted(-1.0)) / (2.0 * h);
    println!("second-order {second:.5}, finite difference {fd:.5}, first-order {first:.5}");
    assert!(
        (second - fd).abs() < 0.02 * fd.abs().max(0.1),
        "{second} vs {fd}"
    );
    assert!(
        (first - fd).abs() > 0.1 * fd.abs().max(0.1),
        "first-order {first} vs {fd}"
    );
}
