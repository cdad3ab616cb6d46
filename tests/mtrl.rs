//! MTRL: distillation of two constructed expert policies into one task-conditioned policy,
//! its exact resumption, and the pipeline's experts → distillation → target stages.

mod common;

use std::path::Path;
use std::rc::Rc;

use simpl::baselines::{
    Expert, MTRL_ARTEFACT, MtrlDistillConfig, MtrlSettings, distill, load_mtrl_artefact,
    mean_task_vector,
};
use simpl::nn::seeding::{seeded, standard_normal};
use simpl::rl::{PriorResidualPolicy, ReplayBuffer, Transition};
use simpl::skill::FrozenSkills;
use tch::{Device, Kind, Tensor};

/// An expert whose residual pushes the skill mean by `shift` in every dimension (its output
/// bias), with 400 states near SiMPL's start in its replay buffer.
fn expert(skills: &Rc<FrozenSkills>, shift: f64, seed: u64) -> Expert {
    let policy = seeded(seed, || {
        PriorResidualPolicy::new(skills.clone(), 0, &[16], Device::Cpu)
    });
    let z = skills.sizes.z_dim;
    tch::no_grad(|| {
        for (name, mut v) in policy.vs.variables() {
            if name.ends_with("layer1.bias") {
                let mut bias = vec![0.0f32; 2 * z];
                bias[..z].iter_mut().for_each(|b| *b = shift as f32);
                v.copy_(&Tensor::from_slice(&bias));
            }
        }
    });
    let mut r = simpl::rng::stream(seed, "mtrl-test-states", 0);
    let states = standard_normal(&[400, 4], &mut r, Device::Cpu) * 0.5
        + Tensor::from_slice(&[10.0f32, 10.0, 0.0, 0.0]);
    let states = Vec::<f32>::try_from(states.flatten(0, -1)).unwrap();
    let mut replay = ReplayBuffer::new(1000, 4, z);
    replay.push_episode(
        states
            .chunks(4)
            .map(|s| Transition {
                s: s.to_vec(),
                a: vec![0.0; z],
                r: 0.0,
                done: false,
                s2: s.to_vec(),
            })
            .collect(),
    );
    Expert { policy, replay }
}

fn config(steps: usize) -> MtrlDistillConfig {
    MtrlDistillConfig {
        settings: MtrlSettings {
            steps,
            tasks_per_step: 2,
            batch: 64,
            lr: 3e-3,
            hidden: vec![32, 32],
            target_kl: 0.5,
            checkpoint_every: 50,
            ..MtrlSettings::default()
        },
        experts: vec!["left".into(), "right".into()],
    }
}

/// KL(π_T ‖ π_0(· | s, e_T)) per task on the experts' own states.
fn per_task_kl(experts: &[Expert], shared: &PriorResidualPolicy) -> Vec<f64> {
    experts
        .iter()
        .enumerate()
        .map(|(t, e)| {
            let b = e.replay.all(Device::Cpu);
            let n = b.s.size()[0];
            let mut one = vec![0.0f32; experts.len()];
            one[t] = 1.0;
            let x = Tensor::cat(
                &[
                    &b.s,
                    &Tensor::from_slice(&one).unsqueeze(0).expand([n, 2], false),
                ],
                -1,
            );
            tch::no_grad(|| e.policy.dist(&b.s).kl(&shared.dist(&x)).mean(Kind::Float))
                .double_value(&[])
        })
        .collect()
}

#[test]
fn distillation_matches_each_expert_given_its_task_and_resumes_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let skills = common::maze_skills(dir.path());
    // Two experts that disagree: one shifts every skill dimension by −1, the other by +1.
    let experts = [expert(&skills, -1.0, 1), expert(&skills, 1.0, 2)];
    let untrained = seeded(0, || {
        PriorResidualPolicy::new(skills.clone(), 2, &[32, 32], Device::Cpu)
    });
    let before = per_task_kl(&experts, &untrained);
    let out = dir.path().join("distill");
    let r = distill(&out, skills.clone(), &experts, &config(400), 0, None).unwrap();
    let shared = load_mtrl_artefact(&r.artefact, skills.clone(), Device::Cpu).unwrap();
    let after = per_task_kl(&experts, &shared);
    println!(
        "KL(π_T ‖ π_0) per task {before:?} → {after:?}; rows {:?}",
        r.rows.last()
    );
    // The shared policy follows each expert on its own task: its KL falls to a small fraction,
    // which one policy for both tasks could not do (the experts' means are 2 apart).
    for (b, a) in before.iter().zip(&after) {
        assert!(*a < 0.2 * b, "{before:?} → {after:?}");
    }
    // Conditioned on the mean task vector, π_0 sits between the two experts.
    assert_eq!(mean_task_vector(2), vec![0.5, 0.5]);
    // α moved toward its target KL(π_0 ‖ p) of 0.5.
    let (first, last) = (&r.rows[0], r.rows.last().unwrap());
    assert!(last.distill_kl < first.distill_kl);
    assert!(
        r.rows
            .iter()
            .all(|row| row.alpha > 0.0 && row.prior_kl.is_finite())
    );

    // Stopped after 120 steps, between two rows, and resumed: the same rows and artefact.
    let split = dir.path().join("split");
    distill(&split, skills.clone(), &experts, &config(400), 0, Some(120)).unwrap();
    let resumed = distill(&split, skills.clone(), &experts, &config(400), 0, None).unwrap();
    assert_eq!(resumed.rows, r.rows);
    assert_eq!(
        std::fs::read(split.join(MTRL_ARTEFACT)).unwrap(),
        std::fs::read(&r.artefact).unwrap()
    );
    // A directory of other experts is refused.
    let mut other = config(400);
    other.experts = vec!["a".into(), "b".into()];
    let e = distill(&split, skills, &experts, &other, 0, None)
        .err()
        .unwrap();
    assert!(e.to_string().contains("config"), "{e}");
}

#[test]
fn the_pipeline_runs_mtrl_from_the_experts_to_the_target_tasks() {
    use simpl::experiment::{Preset, run_pipeline};
    let dir = tempfile::tempdir().unwrap();
    let goals = dir.path().join("goals.csv");
    std::fs::write(&goals, "x,y\n12,7\n7,8\n").unwrap();
    std::env::set_current_dir(dir.path()).unwrap();
    let text = format!(
        r#"name = "mtrl-tiny"
stages = ["data", "skills", "mtrl-experts", "mtrl-distill", "mtrl"]
{}
{}
[target]
tasks = [7]
seeds = [0]
episodes = 3
horizon = 60
baseline_hidden = [16, 16]
[target.prior_sac]
batch = 16
"#,
        common::tiny_phases_32(&goals).replace("horizon = 150", "horizon = 60"),
        common::TINY_BASELINES
    );
    let preset = Preset::parse(&text, Path::new("mtrl-tiny.toml")).unwrap();
    let report = run_pipeline(&preset, dir.path(), Device::Cpu).unwrap();
    let run = dir.path().join("mtrl-tiny");
    assert!(run.join("mtrl/distill").join(MTRL_ARTEFACT).is_file());
    for t in 0..2 {
        assert!(
            run.join(format!("mtrl/experts/spirl-task{t}-seed0/metrics.csv"))
                .is_file()
        );
    }
    assert!(
        report.contains("## MTRL experts") && report.contains("## MTRL distillation"),
        "{report}"
    );
    assert!(report.contains("| MTRL |"), "{report}");
    let rows =
        simpl::experiment::target::read_rows(&run.join("targets/mtrl-task7-seed0/metrics.csv"))
            .unwrap();
    assert_eq!(rows.len(), 3);
    // MTRL learns from its first episode: no conditioning.
    assert!(rows.iter().all(|r| r["conditioning"] == 0.0));
    let e = Preset::parse(
        &text.replace(
            r#"stages = ["data", "skills", "mtrl-experts", "mtrl-distill", "mtrl"]"#,
            r#"stages = ["mtrl", "mtrl-distill"]"#,
        ),
        Path::new("p.toml"),
    )
    .unwrap_err();
    assert!(e.to_string().contains("mtrl-distill"), "{e}");
}
