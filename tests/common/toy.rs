//! A 1-D point that must reach a goal: the smallest continuous-control task on which an RL
//! algorithm can be shown to learn in seconds (used by the SAC tests).

use simpl::env::{BoxSpace, Env, EnvError, EpisodeClock, Info, Step, check_action};

/// x ∈ [−1, 1] starts at 0; an action a ∈ [−1, 1] moves it by 0.1·a; reward −|x − goal|;
/// success within 0.05 of the goal (the episode runs to its horizon).
pub struct PointLine {
    pub goal: f64,
    x: f64,
    observation_space: BoxSpace,
    action_space: BoxSpace,
    clock: EpisodeClock,
}

impl PointLine {
    pub fn new(goal: f64, horizon: usize) -> Result<Self, EnvError> {
        Ok(PointLine {
            goal,
            x: 0.0,
            observation_space: BoxSpace::uniform(1, -1.0, 1.0),
            action_space: BoxSpace::uniform(1, -1.0, 1.0),
            clock: EpisodeClock::new(horizon)?,
        })
    }

    fn info(&self) -> Info {
        let d = (self.x - self.goal).abs();
        Info {
            success: d < 0.05,
            goal_distance: Some(d),
            elapsed_steps: self.clock.steps(),
            ..Info::default()
        }
    }
}

impl Env for PointLine {
    fn observation_space(&self) -> &BoxSpace {
        &self.observation_space
    }
    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }
    fn reset(&mut self, _seed: Option<u64>) -> Result<(Vec<f64>, Info), EnvError> {
        self.x = 0.0;
        self.clock.begin();
        Ok((vec![self.x], self.info()))
    }
    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        self.clock.check_running()?;
        check_action(&self.action_space, action)?;
        self.x = (self.x + 0.1 * action[0].clamp(-1.0, 1.0)).clamp(-1.0, 1.0);
        let outcome = self.clock.finish(false, None);
        let mut info = self.info();
        info.truncation = outcome.truncation;
        Ok(Step {
            obs: vec![self.x],
            reward: -(self.x - self.goal).abs(),
            terminated: false,
            truncated: outcome.truncated,
            info,
        })
    }
}

/// Two 1-D tasks that only the reward tells apart (goals ∓0.5, 20 steps): the meta-RL tests'
/// training tasks.
pub fn two_lines() -> Vec<PointLine> {
    vec![
        PointLine::new(-0.5, 20).unwrap(),
        PointLine::new(0.5, 20).unwrap(),
    ]
}

/// The description a meta-training run's config records for [`two_lines`] (the tests build
/// the environments themselves).
pub fn line_tasks() -> simpl::baselines::TrainingTasks {
    simpl::baselines::TrainingTasks {
        env: simpl::env::EnvKind::Maze,
        goals: simpl::env::maze::GoalSet::Train10,
        maze: simpl::env::maze::MazeSite::default(),
        tasks: simpl::env::kitchen::KitchenTaskSet::TRAIN,
        horizon: 20,
        kitchen_scene: simpl::env::kitchen::KitchenSceneKind::Primitive,
    }
}
