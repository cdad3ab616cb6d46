//! Random maze layouts (the sampler SPiRL's and SiMPL's mazes were drawn with): deterministic
//! by seed, bordered, connected, about a quarter wall.

use simpl::env::maze::{Layout, RandomLayout};

fn connected(layout: &Layout) -> bool {
    let free = layout.free_cells();
    let from = free[0];
    let dist = layout.bfs_distances(from);
    free.iter()
        .all(|&(r, c)| dist[r * layout.cols() + c].is_some())
}

#[test]
fn random_layouts_are_deterministic_bordered_and_connected() {
    for size in [20, 40] {
        let sampler = RandomLayout {
            size,
            ..RandomLayout::default()
        };
        let mut distinct = std::collections::BTreeSet::new();
        for seed in 0..25 {
            let layout = sampler.sample(seed).unwrap();
            assert_eq!(layout, sampler.sample(seed).unwrap(), "seed {seed} repeats");
            assert_eq!((layout.rows(), layout.cols()), (size + 2, size + 2));
            assert_eq!(layout.name(), format!("random{size}-s{seed}"));
            for i in 0..size + 2 {
                for (r, c) in [(0, i), (size + 1, i), (i, 0), (i, size + 1)] {
                    assert!(!layout.is_free(r as i64, c as i64), "border ({r}, {c})");
                }
            }
            assert!(connected(&layout), "size {size} seed {seed}:\n{layout}");
            let inside = (size * size) as f64;
            let walls = layout.walls().count() - 4 * (size + 1);
            let share = walls as f64 / inside;
            // The sampler stops at 25 %; filled pockets add a little.
            assert!(
                (0.25..0.45).contains(&share),
                "wall share {share:.3} (seed {seed})"
            );
            // Parses back from its text.
            assert_eq!(
                Layout::parse(layout.name(), &layout.to_string()).unwrap(),
                layout
            );
            distinct.insert(layout.to_string());
        }
        assert_eq!(distinct.len(), 25, "every seed draws its own maze");
    }
}

#[test]
fn random_layout_settings_are_checked() {
    for (bad, field) in [
        (
            RandomLayout {
                size: 3,
                ..Default::default()
            },
            "size",
        ),
        (
            RandomLayout {
                min_len_frac: 0.6,
                max_len_frac: 0.5,
                ..Default::default()
            },
            "wall lengths",
        ),
        (
            RandomLayout {
                coverage_frac: 0.9,
                ..Default::default()
            },
            "coverage",
        ),
        (
            RandomLayout {
                temp: f64::NAN,
                ..Default::default()
            },
            "temp",
        ),
    ] {
        let err = bad.sample(0).unwrap_err();
        assert!(err.to_string().contains(field), "{err}");
    }
}

#[test]
fn random_layouts_are_found_by_name() {
    let sampler = RandomLayout::default();
    assert_eq!(
        Layout::named("random20-s7").unwrap(),
        sampler.sample(7).unwrap()
    );
    let big = RandomLayout {
        size: 40,
        ..RandomLayout::default()
    };
    assert_eq!(
        Layout::named("random40-s3").unwrap(),
        big.sample(3).unwrap()
    );
    // Malformed names are unknown layouts; a size the sampler refuses says why.
    for name in [
        "random20",
        "random-s3",
        "random20-s",
        "random20-sx",
        "randomx-s1",
    ] {
        let e = Layout::named(name).unwrap_err().to_string();
        assert!(
            e.contains("unknown layout") && e.contains("random<size>-s<seed>"),
            "{name}: {e}"
        );
    }
    let e = Layout::named("random3-s1").unwrap_err().to_string();
    assert!(
        e.contains("random3-s1") && e.contains("outside 6..=200"),
        "{e}"
    );
}

#[test]
fn tasks_at_another_site_run_in_its_maze_from_its_start() {
    use simpl::env::Env;
    use simpl::env::any::{AnyEnv, TaskSpec, build_envs};
    use simpl::env::kitchen::KitchenSceneKind;
    use simpl::env::maze::{GoalSet, MazeSite};

    let layout = Layout::named("random40-s0").unwrap();
    let free = layout.free_cells();
    let (start, goal) = (free[0], free[free.len() - 1]);
    let site = MazeSite {
        layout: "random40-s0".into(),
        start: [start.0 as f64, start.1 as f64],
        ..MazeSite::default()
    };
    assert!(!site.is_simpl() && MazeSite::default().is_simpl());
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("goals.csv");
    std::fs::write(&file, format!("x,y\n{},{}\n", goal.0, goal.1)).unwrap();
    let tasks = TaskSpec::maze_goals_in(&GoalSet::File(file.clone()), &site).unwrap();
    let mut envs = build_envs(&tasks, 0, KitchenSceneKind::Primitive).unwrap();
    let AnyEnv::Maze(env) = &mut envs[0] else {
        panic!("a maze task builds a maze");
    };
    assert_eq!(env.layout().name(), "random40-s0");
    let (obs, _) = env.reset(Some(3)).unwrap();
    assert!((obs[0] - site.start[0]).abs() <= 0.1 && (obs[1] - site.start[1]).abs() <= 0.1);
    assert_eq!(env.task().goal, [goal.0 as f64, goal.1 as f64]);
    let (maze, dt) = envs[0].maze().unwrap();
    assert_eq!((maze.name(), dt), ("random40-s0", 0.01));
    // The same goal is checked against the site's maze, not SiMPL's: SiMPL's bundled target
    // goals are refused where they fall in a wall of it, naming the list.
    let e = TaskSpec::maze_goals_in(&GoalSet::Target, &site).err();
    if let Some(e) = e {
        assert!(e.to_string().contains("target"), "{e}");
    }
    let wall = layout.walls().next().unwrap();
    std::fs::write(&file, format!("x,y\n{},{}\n", wall.0, wall.1)).unwrap();
    let e = TaskSpec::maze_goals_in(&GoalSet::File(file), &site)
        .err()
        .unwrap();
    assert!(e.to_string().contains("wall"), "{e}");
}
