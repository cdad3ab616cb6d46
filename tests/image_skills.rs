//! SPiRL's image skill model on random-maze data (the image maze's phase 1): it trains on the
//! views drawn in each episode's own maze, and its frozen artefact sees a state in a maze
//! exactly as the model saw it in training.

use std::path::Path;
use std::sync::Arc;

use simpl::data::maze::{MazeDataConfig, MazeSource};
use simpl::data::{Dataset, Target, generate};
use simpl::env::maze::{Layout, MazeTask, PointMazeEnv};
use simpl::skill::eval::{Arm, SkillEvalConfig, maze_arm};
use simpl::skill::{
    FrozenSkills, ImageInput, SkillConfig, Split, load_trained_model, train_skills,
};
use tch::{Device, Kind, Tensor};

fn random_maze_data(dir: &Path) -> Dataset {
    let source = MazeSource::new(MazeDataConfig {
        layout: "random20".into(),
        seed: 1,
        transitions: 4_000,
        max_steps: 300,
        ..MazeDataConfig::default()
    })
    .unwrap();
    let target = Target {
        transitions: Some(4_000),
        episodes: None,
        shard_size: 32,
        max_indices: 10_000,
    };
    generate(dir, &source, target).unwrap();
    Dataset::load(dir).unwrap()
}

fn image_config() -> SkillConfig {
    SkillConfig {
        z_dim: 4,
        lstm_embed: 32,
        lstm_hidden: 32,
        encoder_out: 32,
        hidden: 32,
        decoder_layers: 2,
        prior_layers: 2,
        batch: 32,
        steps: 150,
        // SPiRL's first 100 steps barely move (gradient norm 0.001): skipped at this size.
        early_clip_steps: 0,
        validation_fraction: 0.2,
        validate_every: 50,
        checkpoint_every: 50,
        threads: 1,
        image: Some(ImageInput {
            features: 16,
            ..ImageInput::default()
        }),
        ..SkillConfig::default()
    }
}

#[test]
fn image_skill_model_trains_on_random_mazes_and_its_artefact_sees_states_as_in_training() {
    let data_dir = tempfile::tempdir().unwrap();
    let d = random_maze_data(data_dir.path());
    let run = tempfile::tempdir().unwrap();
    let config = image_config();
    let report = train_skills(run.path(), &d, &config, 0, Device::Cpu, None).unwrap();
    let val: Vec<f64> = report
        .metrics
        .iter()
        .filter(|m| m.split == Split::Validation)
        .map(|m| m.reconstruction)
        .collect();
    assert_eq!(val.len(), 3);
    assert!(val.iter().all(|v| v.is_finite()));
    assert!(val[2] < val[0], "validation reconstruction falls: {val:?}");

    // The artefact keeps the convolutional encoders and the image sizes.
    let mut frozen = FrozenSkills::load(&report.artefact, Device::Cpu).unwrap();
    assert_eq!(frozen.image_input(), config.image);
    assert_eq!(frozen.sizes.state_dim, 4);
    assert!(frozen.needs_maze());

    // In a maze, the frozen prior and decoder see a state as the trained model saw its views.
    let layout = Arc::new(Layout::named(&d.episodes[0].meta.extra["layout"]).unwrap());
    let env = PointMazeEnv::new(layout.clone(), MazeTask::simpl([5.0, 5.0])).unwrap();
    let dt = env.scene().data().model().timestep();
    assert_eq!(dt, 0.01);
    frozen.set_maze(layout.clone(), dt);
    assert!(!frozen.needs_maze());
    let ep = &d.episodes[0];
    let states: Vec<f32> = (0..8)
        .flat_map(|t| ep.obs_at(t).iter().map(|&v| v as f32).collect::<Vec<_>>())
        .collect();
    let s = Tensor::from_slice(&states).reshape([8, 4]);
    let model = load_trained_model(run.path(), &d, Device::Cpu)
        .unwrap()
        .model;
    let images = config
        .image
        .unwrap()
        .images(&states, 4, dt, |_| layout.as_ref(), Device::Cpu);
    let want = tch::no_grad(|| model.prior_dist(&images, false));
    let got = frozen.prior(&s);
    let diff = |a: &Tensor, b: &Tensor| (a - b).abs().max().double_value(&[]);
    assert!(diff(&got.mean, &want.mean) < 1e-5);
    assert!(diff(&got.std(), &want.std()) < 1e-5);
    let z = Tensor::randn([8, 4], (Kind::Float, Device::Cpu));
    let want_a = tch::no_grad(|| model.decode(&images.unsqueeze(1), &z, false)).squeeze_dim(1);
    assert!(diff(&frozen.decode(&s, &z), &want_a) < 1e-5);
    // A copy for another worker keeps the maze.
    let copy = frozen.duplicate();
    assert!(!copy.needs_maze());
    assert!(diff(&copy.prior(&s).mean, &want.mean) < 1e-5);
    // The views differ between mazes: the prior of the same states in another maze differs.
    let other = Arc::new(Layout::named("random20-s999").unwrap());
    frozen.set_maze(other, dt);
    assert!(diff(&frozen.prior(&s).mean, &want.mean) > 1e-4);
}

#[test]
fn an_image_artefact_refuses_to_act_before_it_knows_its_maze() {
    let data_dir = tempfile::tempdir().unwrap();
    let d = random_maze_data(data_dir.path());
    let run = tempfile::tempdir().unwrap();
    let config = SkillConfig {
        steps: 2,
        validate_every: 1,
        checkpoint_every: 1,
        ..image_config()
    };
    let report = train_skills(run.path(), &d, &config, 0, Device::Cpu, None).unwrap();
    let frozen = FrozenSkills::load(&report.artefact, Device::Cpu).unwrap();
    let s = Tensor::zeros([1, 4], (Kind::Float, Device::Cpu));
    let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| frozen.prior(&s)));
    let message = caught.unwrap_err();
    let text = message
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| message.downcast_ref::<String>().cloned())
        .unwrap();
    assert!(text.contains("set_maze"), "{text}");
    // The skill evaluation runs it in the evaluation's maze.
    let eval = SkillEvalConfig {
        episodes: 2,
        horizon: 30,
        ..SkillEvalConfig::default()
    };
    let r = maze_arm(Some(&frozen), Arm::Prior, &eval, 0).unwrap();
    assert!(
        frozen.needs_maze(),
        "the caller's artefact is left as it was"
    );
    assert_eq!(r.target_success.len(), 10);
    // At the image maze's site: its start, its target goals, the cells reachable from there.
    let site = simpl::env::maze::image_maze_site();
    let at_site = SkillEvalConfig {
        layout: site.layout.clone(),
        start: site.start,
        goals: simpl::env::maze::GoalSet::ImageTarget,
        ..eval.clone()
    };
    at_site.validate().unwrap();
    let r = maze_arm(Some(&frozen), Arm::Prior, &at_site, 0).unwrap();
    assert_eq!(r.target_success.len(), 10);
    // One step from the site's start, against a one-goal list at that start: every episode is
    // still in the start's cell and touches the goal.
    let dir = tempfile::tempdir().unwrap();
    let goal_file = dir.path().join("at-start.csv");
    std::fs::write(
        &goal_file,
        format!("x,y\n{},{}\n", site.start[0], site.start[1]),
    )
    .unwrap();
    let one_step = SkillEvalConfig {
        horizon: 1,
        goals: simpl::env::maze::GoalSet::File(goal_file),
        ..at_site.clone()
    };
    one_step.validate().unwrap();
    let r = maze_arm(Some(&frozen), Arm::Prior, &one_step, 0).unwrap();
    let layout = simpl::env::maze::Layout::named(&site.layout).unwrap();
    let [row, col] = site.start.map(|v| v as usize);
    assert_eq!(
        r.visits[row * layout.cols() + col],
        2,
        "both episodes' one step"
    );
    assert_eq!(r.cells_visited, 1);
    assert_eq!(r.target_success, vec![1.0]);
    // A start in a wall is refused, naming the field.
    let in_wall = SkillEvalConfig {
        start: [0.0, 0.0],
        ..at_site
    };
    let e = in_wall.validate().unwrap_err().to_string();
    assert!(e.contains("start") && e.contains("not a free cell"), "{e}");
    let between = SkillEvalConfig {
        start: [10.4, 24.0],
        ..in_wall
    };
    let e = between.validate().unwrap_err().to_string();
    assert!(e.contains("whole-number"), "{e}");
}

/// Phases 2 and 3 start from an image artefact: meta-training in the unseen 40 × 40 maze and
/// SiMPL's and SPiRL's target runs there each tell the artefact that maze, and run.
#[test]
fn meta_training_and_target_runs_start_from_an_image_artefact() {
    use simpl::env::EnvKind;
    use simpl::env::maze::{GoalSet, image_maze_goals, image_maze_site};
    use simpl::experiment::target::{Artefacts, Method, TargetConfig, run_target_with};
    use simpl::meta::{MetaConfig, SimplConfig, run_meta};
    let data_dir = tempfile::tempdir().unwrap();
    let d = random_maze_data(data_dir.path());
    let dir = tempfile::tempdir().unwrap();
    let config = SkillConfig {
        steps: 20,
        validate_every: 20,
        checkpoint_every: 20,
        ..image_config()
    };
    let report = train_skills(
        &dir.path().join("skills"),
        &d,
        &config,
        0,
        Device::Cpu,
        None,
    )
    .unwrap();
    let site = image_maze_site();
    let meta = MetaConfig {
        env: EnvKind::Maze,
        goals: GoalSet::ImageTrain,
        maze: site.clone(),
        horizon: 30,
        epochs: 1,
        enc_buffer: 300,
        buffer: 300,
        reuse_rate: 8.0,
        threads: 1,
        simpl: SimplConfig {
            hidden: vec![16, 16],
            encoder_hidden: 16,
            batch: 8,
            n_prior_batch: 1,
            n_post_batch: 1,
            prior_context: 2,
            post_context: 8,
            ..SimplConfig::maze()
        },
        ..MetaConfig::default()
    };
    let meta_report = run_meta(
        &dir.path().join("meta"),
        &meta,
        &report.artefact,
        0,
        Device::Cpu,
        None,
    )
    .unwrap();
    assert_eq!(meta_report.rows.len(), 1);
    let (targets, _) = image_maze_goals();
    for method in [Method::Simpl, Method::Spirl] {
        let mut target = TargetConfig {
            task: 0,
            goal: Some(targets[0]),
            maze: site.clone(),
            episodes: 2,
            horizon: 30,
            conditioning_episodes: 1,
            ..TargetConfig::paper(method, EnvKind::Maze)
        };
        target.prior_sac.batch = 8;
        target.prior_sac.hidden = vec![16];
        let artefacts = Artefacts {
            skills: Some(&report.artefact),
            meta: Some(&meta_report.artefact),
            ..Artefacts::default()
        };
        let rows = run_target_with(
            &dir.path().join(format!("{method:?}")),
            &target,
            artefacts,
            Device::Cpu,
            None,
        )
        .unwrap();
        assert_eq!(rows.len(), 2, "{method:?}");
    }
}
