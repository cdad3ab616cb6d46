//! The image maze's tasks: an unseen random 40 × 40 maze, one start, target goals as long as
//! the SPiRL paper's (≈ 710 expert steps on average), meta-training goals apart from them.

use std::sync::Arc;

use simpl::env::Env;
use simpl::env::maze::{
    IMAGE_MAZE_LAYOUT, MazeSite, PointMazeEnv, SPIRL_START, image_maze_goals, image_maze_layout,
    image_maze_site,
};
use simpl::planner::waypoint::{WaypointConfig, WaypointExpert};

/// The waypoint expert's steps to each goal from the site's start (None: not reached in 2000).
fn expert_steps(site: &MazeSite, goals: &[[f64; 2]]) -> Vec<Option<usize>> {
    let layout = Arc::new(image_maze_layout());
    goals
        .iter()
        .map(|&goal| {
            let mut env = PointMazeEnv::new(layout.clone(), site.task(goal)).unwrap();
            let mut expert = WaypointExpert::new((*layout).clone(), WaypointConfig::default(), 0);
            let (mut obs, _) = env.reset(Some(0)).unwrap();
            for t in 0..2000 {
                let (action, _) = expert.act(&obs, goal);
                let step = env.step(&action).unwrap();
                if step.terminated {
                    return Some(t + 1);
                }
                obs = step.obs;
            }
            None
        })
        .collect()
}

#[test]
fn the_image_maze_tasks_are_as_long_as_spirls_and_apart() {
    let site = image_maze_site();
    assert_eq!(site.layout, IMAGE_MAZE_LAYOUT);
    let layout = image_maze_layout();
    assert!(layout.is_free(site.start[0] as i64, site.start[1] as i64));
    let off = (site.start[0] - SPIRL_START[0]).hypot(site.start[1] - SPIRL_START[1]);
    assert!(
        off <= 2.0,
        "start {:?} is {off} cells from SPiRL's",
        site.start
    );
    let (target, train) = image_maze_goals();
    assert_eq!((target.len(), train.len()), (10, 40));
    assert!(target.iter().all(|g| !train.contains(g)));
    let steps = expert_steps(&site, &target);
    let reached: Vec<usize> = steps
        .iter()
        .map(|s| s.expect("the expert reaches every target"))
        .collect();
    let mean = reached.iter().sum::<usize>() as f64 / reached.len() as f64;
    eprintln!(
        "target expert steps {reached:?}, mean {mean}; start {:?}; targets {target:?}",
        site.start
    );
    assert!((640.0..=780.0).contains(&mean), "mean expert steps {mean}");
    let train_steps = expert_steps(&site, &train);
    assert!(train_steps.iter().all(Option::is_some), "{train_steps:?}");
}

#[test]
fn the_image_lists_are_named_goal_sets_checked_in_their_own_maze() {
    use simpl::env::any::TaskSpec;
    use simpl::env::maze::GoalSet;
    let (target, train) = image_maze_goals();
    let t: GoalSet = "image-target".parse().unwrap();
    assert_eq!(t, GoalSet::ImageTarget);
    assert_eq!(t.to_string(), "image-target");
    assert_eq!(t.goals().unwrap(), target);
    assert_eq!(GoalSet::ImageTrain.goals().unwrap(), train);
    let tasks = TaskSpec::maze_goals_in(&GoalSet::ImageTarget, &image_maze_site()).unwrap();
    assert_eq!(tasks.len(), 10);
    // SiMPL's maze is another maze: the image goals do not all fit it.
    let simpl = simpl::env::maze::Layout::simpl();
    assert!(
        GoalSet::ImageTrain
            .goals_in(&simpl, simpl::env::maze::SIMPL_START)
            .is_err()
    );
}
