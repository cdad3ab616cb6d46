//! The presets' parsing and validation, and the bundled presets themselves.

use super::*;

#[test]
fn bundled_presets_parse() {
    for name in available_presets() {
        Preset::load(&name).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    assert!(available_presets().contains(&"maze-quick".to_string()));
    // The maze presets below the paper's budget use the leaky encoder head (the paper's
    // ReLU head dies there: docs/maze-reproduction.md); the paper presets keep ReLU.
    for (name, slope) in [
        ("maze-quick", 0.1),
        ("maze-long", 0.1),
        ("maze-paper", 0.0),
        ("kitchen-quick", 0.1),
        ("kitchen-long", 0.1),
        ("kitchen-paper", 0.0),
    ] {
        let p = Preset::load(name).unwrap();
        assert_eq!(p.meta.simpl.encoder_head_slope, slope, "{name}");
    }
    // Every issue preset runs the three phases and SPiRL; the paper presets SAC too (at
    // the few updates a quick preset affords, flat SAC tells nothing: issue 13).
    for name in [
        "maze-quick",
        "maze-long",
        "maze-paper",
        "kitchen-quick",
        "kitchen-long",
        "kitchen-paper",
    ] {
        let p = Preset::load(name).unwrap();
        let sac = name.ends_with("-paper").then_some(Stage::Sac);
        for stage in [Stage::Skills, Stage::Meta, Stage::Simpl, Stage::Spirl]
            .into_iter()
            .chain(sac)
        {
            assert!(p.stages.contains(&stage), "{name} lacks {stage:?}");
        }
    }
    // The paper presets hold the reference's phase-2 values exactly.
    assert_eq!(
        Preset::load("maze-paper").unwrap().meta,
        MetaConfig::paper(EnvKind::Maze)
    );
    assert_eq!(
        Preset::load("kitchen-paper").unwrap().meta,
        MetaConfig::paper(EnvKind::Kitchen)
    );
}

#[test]
fn the_kitchen_presets_run_the_papers_data_tasks_and_protocol() {
    for name in ["kitchen-quick", "kitchen-long", "kitchen-paper"] {
        let p = Preset::load(name).unwrap();
        assert_eq!(p.env, EnvKind::Kitchen, "{name}");
        // The full dataset, the 23 training and 10 target tasks, 3 seeds, 20 conditioning
        // episodes, and the task's 280-step horizon.
        assert_eq!(p.kitchen_data.episodes, 600, "{name}");
        assert_eq!(
            p.meta.tasks,
            crate::env::kitchen::KitchenTaskSet::TRAIN,
            "{name}"
        );
        assert_eq!(p.meta.horizon, 0, "{name}");
        assert_eq!(
            p.target.tasks,
            crate::experiment::task_lists::TargetTasks::Indices((0..10).collect()),
            "{name}"
        );
        assert_eq!(p.target.seeds, vec![0, 1, 2], "{name}");
        assert_eq!(p.target.conditioning_episodes, 20, "{name}");
        // The reference's kitchen phase 1 (β 5e-4) and its meta-training buffers and
        // contexts.
        assert_eq!(p.skills.beta, 5e-4, "{name}");
        assert_eq!((p.meta.enc_buffer, p.meta.buffer), (3000, 3000), "{name}");
        assert_eq!(
            (p.meta.simpl.prior_context, p.meta.simpl.post_context),
            (2, 1024),
            "{name}"
        );
        assert_eq!(p.meta.simpl.kl_clip, 6.0, "{name}");
        assert!(
            p.target.episodes > 60,
            "{name}: the report reads episode 60"
        );
    }
    // A kitchen-quick whose phase-2 contexts cannot fill its encoder buffers is refused.
    let text = std::fs::read_to_string(presets_dir().join("kitchen-quick.toml")).unwrap();
    let broken = text.replace("enc_buffer = 3000", "enc_buffer = 512");
    let e = Preset::parse(&broken, Path::new("kitchen-quick.toml")).unwrap_err();
    assert!(e.to_string().contains("enc_buffer"), "{e}");
}

#[test]
fn bad_phase_settings_name_the_problem() {
    let p = Path::new("x.toml");
    let zero = Preset::parse("name = \"a\"\n[meta.simpl]\npost_context = 0\n", p).unwrap_err();
    assert!(zero.to_string().contains("post_context"), "{zero}");
    let small = Preset::parse("name = \"a\"\n[meta]\nenc_buffer = 10\n", p).unwrap_err();
    assert!(small.to_string().contains("enc_buffer"), "{small}");
    let order = Preset::parse(
        "name = \"a\"\nstages = [\"skills\", \"simpl\", \"meta\"]\n",
        p,
    )
    .unwrap_err();
    assert!(order.to_string().contains("\"meta\""), "{order}");
    // Without a meta stage, phase 3 starts from the run's meta artefact (the pipeline checks
    // that it is there before any stage runs).
    assert!(Preset::parse("name = \"a\"\nstages = [\"skills\", \"simpl\"]\n", p).is_ok());
    // The environment is the preset's, once: a section's own is refused, naming it.
    for (text, field) in [
        ("[meta]\nenv = \"kitchen\"\n", "meta.env"),
        ("[target]\nenv = \"maze\"\n", "target.env"),
        ("dataset = \"kitchen\"\n", "dataset"),
    ] {
        match Preset::parse(&format!("name = \"a\"\n{text}"), p) {
            Err(PresetError::Value { source, .. }) => {
                assert_eq!(source.field, field);
                assert!(source.to_string().contains("top-level `env`"), "{source}");
            }
            other => panic!("{text}: expected a refused field, got {other:?}"),
        }
    }
    let kitchen = Preset::parse("name = \"a\"\nenv = \"kitchen\"\n", p).unwrap();
    assert_eq!(
        (kitchen.meta.env, kitchen.target.env),
        (EnvKind::Kitchen, EnvKind::Kitchen)
    );
}

#[test]
fn every_section_is_validated_when_the_preset_loads() {
    let p = Path::new("x.toml");
    let field = |text: &str| match Preset::parse(text, p) {
        Err(PresetError::Value { source, .. }) => source.field,
        other => panic!("{text}: expected a bad value, got {other:?}"),
    };
    let kitchen = "name = \"a\"\nenv = \"kitchen\"\nstages = [\"data\"]\n";
    assert_eq!(
        field(&format!(
            "{kitchen}[kitchen_data.teleop]\nspeed = [2.0, 1.0]\n"
        )),
        "kitchen_data.teleop.speed"
    );
    assert_eq!(
        field(&format!("{kitchen}[kitchen_data]\nshard_size = 0\n")),
        "kitchen_data.shard_size"
    );
    assert_eq!(
        field("name = \"a\"\n[data]\naction_noise = -1.0\n"),
        "data.action_noise"
    );
    assert_eq!(
        field("name = \"a\"\n[meta.simpl]\nencoder_hidden = 6\n"),
        "meta.simpl.encoder_hidden"
    );
}

#[test]
fn goal_files_are_checked_when_the_preset_loads() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.csv");
    std::fs::write(&good, "x,y\n12,7\n1,19\n").unwrap();
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "x,y\n12,7\n13,16\n").unwrap();
    let p = Path::new("x.toml");
    let with = |table: &str, file: &Path| {
        Preset::parse(
            &format!(
                "name = \"a\"\n[{table}]\ngoals = {:?}\n",
                file.display().to_string()
            ),
            p,
        )
    };
    let preset = with("meta", &good).unwrap();
    assert_eq!(preset.meta.goals, GoalSet::File(good.clone()));
    assert_eq!(preset.meta.goals.goals().unwrap().len(), 2);
    let e = with("meta", &bad).unwrap_err().to_string();
    assert!(e.contains("meta.goals"), "{e}");
    assert!(
        e.contains("bad.csv line 3") && e.contains("cell (13, 16)"),
        "{e}"
    );
    let e = with("expert", &dir.path().join("missing.csv"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("expert.goals") && e.contains("missing.csv"),
        "{e}"
    );
    let target = |tasks: &str| {
        Preset::parse(
            &format!(
                "name = \"a\"\n[target]\ngoals = {:?}\ntasks = {tasks}\n",
                good.display().to_string()
            ),
            p,
        )
    };
    let preset = target("[0, 1]").unwrap();
    assert_eq!(preset.target.goals, GoalSet::File(good.clone()));
    let e = target("[0, 2]").unwrap_err().to_string();
    assert!(
        e.contains("target.tasks") && e.contains("has 2 tasks"),
        "{e}"
    );
    let e = with("target", &bad).unwrap_err().to_string();
    assert!(
        e.contains("target.goals") && e.contains("cell (13, 16)"),
        "{e}"
    );
    let e = Preset::parse("name = \"a\"\n[target]\ntasks = [10]\n", p).unwrap_err();
    let e = e.to_string();
    assert!(
        e.contains("target.tasks") && e.contains("has 10 tasks"),
        "{e}"
    );
    let e = Preset::parse("name = \"a\"\n[meta]\ngoals = \"train30\"\n", p).unwrap_err();
    assert!(e.to_string().contains("train40"), "{e}");
}

#[test]
fn a_preset_reads_back_from_its_toml() {
    for name in available_presets() {
        let p = Preset::load(&name).unwrap();
        let text = p.to_toml().unwrap();
        assert!(
            !text.contains("[meta]\nenv") && text.starts_with("name"),
            "{text}"
        );
        assert_eq!(
            Preset::parse(&text, Path::new("resolved.toml")).unwrap(),
            p,
            "{name}"
        );
    }
}

#[test]
fn bad_presets_name_the_problem() {
    let p = Path::new("x.toml");
    let unknown = Preset::parse("name = \"a\"\nsed = 1\n", p).unwrap_err();
    assert!(unknown.to_string().contains("sed"), "{unknown}");
    let zero = Preset::parse("name = \"a\"\n[expert]\nepisodes_per_goal = 0\n", p).unwrap_err();
    assert!(
        zero.to_string().contains("expert.episodes_per_goal"),
        "{zero}"
    );
    let layout = Preset::parse("name = \"a\"\n[expert]\nlayout = \"mars\"\n", p).unwrap_err();
    assert!(layout.to_string().contains("mars"), "{layout}");
    let missing = Preset::load("no-such-preset").unwrap_err();
    assert!(missing.to_string().contains("maze-quick"), "{missing}");
}

#[test]
fn values_that_were_silently_accepted_are_errors_naming_their_field() {
    let p = Path::new("x.toml");
    let field = |text: &str| match Preset::parse(&format!("name = \"a\"\n{text}"), p) {
        Err(PresetError::Value { source, .. }) => source.field,
        Err(PresetError::Parse { message, .. }) => format!("parse: {message}"),
        other => panic!("{text}: expected an error, got {other:?}"),
    };
    // Sizes that made phase 1 panic or abort (issue 25), and an untrained artefact.
    for key in [
        "hidden",
        "lstm_hidden",
        "encoder_out",
        "decoder_layers",
        "prior_layers",
        "steps",
    ] {
        assert_eq!(
            field(&format!("[skills]\n{key} = 0\n")),
            format!("skills.{key}")
        );
    }
    assert_eq!(field("[skills]\nz_dim = 1000000000\n"), "skills.z_dim");
    // Sizes each within bounds whose networks no machine holds, a batch no step can take.
    assert_eq!(
        field("[skills]\nhidden = 16384\ndecoder_layers = 256\n"),
        "skills.hidden"
    );
    assert_eq!(field("[skills]\nbatch = 1000000000000\n"), "skills.batch");
    assert_eq!(
        field("[skills]\nearly_clip_norm = nan\n"),
        "skills.early_clip_norm"
    );
    assert_eq!(
        field("stages = [\"meta\", \"simpl\"]\n[target]\nepisodes = 20\n"),
        "target.conditioning_episodes"
    );
    assert_eq!(field("[skills]\nbeta = -1.0\n"), "skills.beta");
    assert_eq!(field("[meta]\nepochs = 0\n"), "meta.epochs");
    assert_eq!(field("stages = []\n"), "stages");
    assert_eq!(
        field("[data]\nmax_steps = 20\ndrop_at_most = 20\n"),
        "data.drop_at_most"
    );
    let unknown = field("[expert.waypoint]\np_gian = 1.0\n");
    assert!(
        unknown.starts_with("parse:") && unknown.contains("p_gian"),
        "{unknown}"
    );
    let unknown = field("[data.waypoint]\nradius = 1.0\n");
    assert!(unknown.contains("radius"), "{unknown}");
    for name in ["", "..", ".", "../x", "/tmp/x", "a/b"] {
        match Preset::parse(&format!("name = {name:?}\n"), p) {
            Err(PresetError::Value { source, .. }) => assert_eq!(source.field, "name", "{name}"),
            other => panic!("name {name:?}: expected an error, got {other:?}"),
        }
    }
}

#[test]
fn kitchen_task_files_are_checked_when_the_preset_loads() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("mine.csv");
    std::fs::write(&good, "s1,s2,s3,s4\n0,1,2,3\n6,5,4,3\n2,3,4,5\n").unwrap();
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "s1,s2,s3,s4\n0,1,2,3\n6,5,6,3\n").unwrap();
    let p = Path::new("k.toml");
    let kitchen =
        |body: &str| Preset::parse(&format!("name = \"k\"\nenv = \"kitchen\"\n{body}"), p);
    let file = |f: &Path| format!("{:?}", f.display().to_string());

    let preset = kitchen(&format!(
        "[meta]\ntasks = {}\n[target]\ntasks = {}\n",
        file(&good),
        file(&good)
    ))
    .unwrap();
    assert_eq!(preset.meta.tasks.tasks().unwrap().len(), 3);
    assert_eq!(preset.target.tasks.indices().unwrap(), vec![0, 1, 2]);
    let run = preset
        .target
        .config(crate::experiment::target::Method::Spirl, 1, 0)
        .unwrap();
    assert_eq!(
        run.kitchen_task.unwrap().label(),
        "kettle → microwave → hinge cabinet → slide cabinet"
    );
    // The preset writes and reads back its lists.
    let again = Preset::parse(&preset.to_toml().unwrap(), p).unwrap();
    assert_eq!(again.target.tasks, preset.target.tasks);
    assert_eq!(again.meta.tasks, preset.meta.tasks);

    for table in ["meta", "target"] {
        let e = kitchen(&format!("[{table}]\ntasks = {}\n", file(&bad)))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("{table}.tasks"))
                && e.contains("bad.csv row 1 (line 3)")
                && e.contains("subtask 6 (kettle) appears twice"),
            "{e}"
        );
    }
    // Indices past SiMPL's 10 target tasks, and kitchen lists on the maze, are refused.
    let e = kitchen("[target]\ntasks = [10]\n").unwrap_err().to_string();
    assert!(
        e.contains("target.tasks") && e.contains("has 10 tasks"),
        "{e}"
    );
    let maze = |body: &str| Preset::parse(&format!("name = \"m\"\n{body}"), p);
    let e = maze(&format!("[target]\ntasks = {}\n", file(&good)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("target.tasks") && e.contains("kitchen task list"),
        "{e}"
    );
    let e = maze(&format!("[meta]\ntasks = {}\n", file(&good)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("meta.tasks") && e.contains("lists kitchen tasks"),
        "{e}"
    );
    let e = kitchen("[meta]\ngoals = \"train20\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("meta.goals") && e.contains("applies to the maze"),
        "{e}"
    );
}

#[test]
fn the_image_maze_preset_learns_skills_on_random_mazes_and_tasks_in_the_unseen_one() {
    let p = Preset::load("maze-image-quick").unwrap();
    assert_eq!(p.data.random_size(), Some(20));
    assert_eq!(p.skills.image, Some(crate::skill::ImageInput::default()));
    let site = crate::env::maze::image_maze_site();
    assert_eq!((&p.meta.maze, &p.target.maze), (&site, &site));
    // The skill evaluation looks from the target tasks' start, at their goals.
    let e = &p.skill_eval;
    assert_eq!((&e.layout, e.start), (&site.layout, site.start));
    assert_eq!(e.goals, crate::env::maze::GoalSet::ImageTarget);
    e.validate().unwrap();
    assert_eq!(p.meta.goals, crate::env::maze::GoalSet::ImageTrain);
    assert_eq!(p.target.goals, crate::env::maze::GoalSet::ImageTarget);
    // Every target run is a goal of the image list in the unseen maze.
    let (targets, _) = crate::env::maze::image_maze_goals();
    assert_eq!(targets.len(), 10);
    for (task, goal) in targets.into_iter().enumerate() {
        let c = p
            .target
            .config(crate::experiment::target::Method::Simpl, task, 0)
            .unwrap();
        assert_eq!((c.goal, &c.maze), (Some(goal), &site));
    }
}

#[test]
fn the_sim_to_sim_preset_is_maze_quick_with_phases_0_to_2_in_the_light_maze() {
    use crate::env::maze::MazePhysics;
    let quick = Preset::load("maze-quick").unwrap();
    let light = Preset::load("maze-sim2sim-quick").unwrap();
    assert_eq!(light.data.physics, MazePhysics::Light);
    assert_eq!(light.meta.maze.physics, MazePhysics::Light);
    assert_eq!(light.target.maze.physics, MazePhysics::Mujoco);
    // Nothing else differs: the two reports compare the simulator of phases 0-2 alone.
    let back = Preset {
        name: quick.name.clone(),
        data: crate::data::maze::MazeDataConfig {
            physics: MazePhysics::Mujoco,
            ..light.data.clone()
        },
        meta: crate::meta::MetaConfig {
            maze: crate::env::maze::MazeSite::default(),
            ..light.meta.clone()
        },
        ..light.clone()
    };
    assert_eq!(back, quick);
    // Its dataset has a folder of its own, and phase 3's runs are MuJoCo's.
    use crate::experiment::pipeline::dataset_dir;
    assert_ne!(dataset_dir(&light.data), dataset_dir(&quick.data));
    let c = light
        .target
        .config(crate::experiment::target::Method::Simpl, 0, 0)
        .unwrap();
    assert!(c.maze.physics.is_mujoco());
}

#[test]
fn only_the_point_maze_runs_in_the_lightweight_simulator() {
    use crate::env::maze::MazePhysics;
    for (name, field) in [
        ("kitchen-quick", "target.maze.physics"),
        ("ant-quick", "meta.maze.physics"),
        ("ant-quick", "data.physics"),
    ] {
        let mut p = Preset::load(name).unwrap();
        match field {
            "target.maze.physics" => p.target.maze.physics = MazePhysics::Light,
            "meta.maze.physics" => p.meta.maze.physics = MazePhysics::Light,
            _ => p.data.physics = MazePhysics::Light,
        }
        let e = p.validate(Path::new("p.toml")).unwrap_err().to_string();
        assert!(e.contains(field) && e.contains("light"), "{name}: {e}");
    }
    Preset::load("maze-sim2sim-quick").unwrap();
}
