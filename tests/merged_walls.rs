//! Merged wall boxes as a selectable construction of MuJoCo's maze: every consumer of a maze
//! site, the dataset generator and the expert check build them when asked, the default stays one
//! box per cell, and the light simulator refuses them.

use simpl::data::maze::MazeDataConfig;
use simpl::env::Env;
use simpl::env::any::{AnyEnv, TaskSpec, build_envs};
use simpl::env::kitchen::KitchenSceneKind;
use simpl::env::maze::{GoalSet, MazePhysics, MazeSite, WallGeometry};
use simpl::experiment::{ExpertStage, run_expert_stage};

fn geoms(site: &MazeSite) -> usize {
    let tasks = TaskSpec::maze_goals_in(&GoalSet::Target, site).unwrap();
    let envs = build_envs(&tasks[..2], 0, KitchenSceneKind::Primitive).unwrap();
    assert!(matches!(envs[0], AnyEnv::Maze(_)));
    envs[0].physics().unwrap().model().ngeom()
}

#[test]
fn a_merged_site_builds_the_merged_walls_and_is_left_out_of_configs_when_cells() {
    let merged = MazeSite {
        walls: WallGeometry::Merged,
        ..MazeSite::default()
    };
    // SiMPL's maze: 192 wall cells become 45 boxes; nothing else in the model changes.
    assert_eq!(geoms(&MazeSite::default()) - geoms(&merged), 192 - 45);
    let text = toml::to_string(&merged).unwrap();
    assert!(text.contains("walls = \"merged\""), "{text}");
    assert_eq!(toml::from_str::<MazeSite>(&text).unwrap(), merged);
    let default = toml::to_string(&MazeSite::default()).unwrap();
    assert!(!default.contains("walls"), "{default}");
    let e = toml::from_str::<MazeSite>("walls = \"bricks\"").unwrap_err();
    assert!(e.to_string().contains("bricks"), "{e}");
    // The light simulator has the layout's squares: merged boxes there are an error.
    let light = MazeSite {
        physics: MazePhysics::Light,
        ..merged.clone()
    };
    let tasks = TaskSpec::maze_goals_in(&GoalSet::Target, &light).unwrap();
    let e = build_envs(&tasks[..1], 0, KitchenSceneKind::Primitive)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("merged") && e.contains("light"), "{e}");
}

#[test]
fn the_expert_reaches_every_target_goal_on_merged_walls_and_steps_like_on_cells_in_open_space() {
    let stage = |walls| ExpertStage {
        walls,
        threads: 2,
        ..ExpertStage::default()
    };
    let merged = run_expert_stage(&stage(WallGeometry::Merged), 0).unwrap();
    assert_eq!(merged.episodes.len(), 10);
    assert!(merged.episodes.iter().all(|e| e.success), "{merged:?}");
    // Away from the walls the two constructions are the same physics.
    let cells = MazeSite::default();
    let site = MazeSite {
        walls: WallGeometry::Merged,
        ..cells.clone()
    };
    let build = |s: &MazeSite| {
        let tasks = TaskSpec::maze_goals_in(&GoalSet::Target, s).unwrap();
        build_envs(&tasks[..1], 0, KitchenSceneKind::Primitive).unwrap()
    };
    let (mut a, mut b) = (build(&cells), build(&site));
    assert_eq!(
        a[0].reset(Some(3)).unwrap().0,
        b[0].reset(Some(3)).unwrap().0
    );
    for _ in 0..20 {
        assert_eq!(
            a[0].step(&[0.3, 0.2]).unwrap().obs,
            b[0].step(&[0.3, 0.2]).unwrap().obs
        );
    }
}

#[test]
fn a_light_maze_dataset_with_merged_walls_is_refused_naming_the_field() {
    let config = MazeDataConfig {
        physics: MazePhysics::Light,
        walls: WallGeometry::Merged,
        ..MazeDataConfig::default()
    };
    let e = config.validate().unwrap_err().to_string();
    assert!(e.contains("walls") && e.contains("light"), "{e}");
    let mujoco = MazeDataConfig {
        walls: WallGeometry::Merged,
        ..MazeDataConfig::default()
    };
    mujoco.validate().unwrap();
}
