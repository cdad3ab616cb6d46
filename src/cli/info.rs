//! `simpl info` (the linked MuJoCo and libtorch) and `simpl profile` (MuJoCo's timers).

use anyhow::Result;
use clap::Args;
use rand::{Rng, SeedableRng};
use simpl::env::Env;
use simpl::env::kitchen::{KitchenEnv, KitchenTask};
use simpl::env::maze::{AntMazeEnv, AntMazeTask, Layout, MazeTask, PointMazeEnv};
use simpl::experiment::target::EnvKind;
use simpl::nn::Backend;

use super::Common;

/// Print the linked MuJoCo and libtorch versions and check that both run.
#[derive(Args)]
pub struct InfoArgs {}

impl InfoArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        println!("MuJoCo {}", simpl::mujoco::version());
        let device = common.torch_device()?;
        let backend = Backend::probe(device);
        println!("libtorch: {}", serde_json::to_string(&backend)?);
        let malloc = match simpl::malloc::current() {
            simpl::malloc::MallocSettings::Tuned => {
                format!("tuned ({})", simpl::malloc::TUNABLES)
            }
            simpl::malloc::MallocSettings::OptedOut => {
                "glibc's defaults (SIMPL_MALLOC=system)".to_string()
            }
            simpl::malloc::MallocSettings::User(t) => format!("the user's GLIBC_TUNABLES ({t})"),
            simpl::malloc::MallocSettings::Default => "glibc's defaults".to_string(),
        };
        println!("malloc: {malloc}");
        println!("numerics: {}", simpl::numerics::label());
        Ok(())
    }
}

/// MuJoCo's per-stage timers over random-action env steps (where the physics time goes).
#[derive(Args)]
pub struct ProfileArgs {
    #[arg(long, default_value = "kitchen")]
    env: EnvKind,
    #[arg(long, default_value_t = 250)]
    steps: usize,
}

impl ProfileArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        simpl::mujoco::enable_timers();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(common.seed_or(0));
        let steps = self.steps;
        let start = std::time::Instant::now();
        let timers = match self.env {
            EnvKind::Kitchen => {
                let mut e = KitchenEnv::new(KitchenTask::mixed(), Default::default())?;
                e.reset(Some(0))?;
                for _ in 0..steps {
                    let a: Vec<f64> = (0..9).map(|_| rng.random_range(-1.0..1.0)).collect();
                    if e.step(&a)?.done() {
                        e.reset(None)?;
                    }
                }
                e.scene().data.timers()
            }
            EnvKind::Maze => {
                let layout = std::sync::Arc::new(Layout::simpl());
                let mut e = PointMazeEnv::new(layout, MazeTask::simpl([1.0, 19.0]))?;
                e.reset(Some(0))?;
                for _ in 0..steps {
                    let a = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
                    if e.step(&a)?.done() {
                        e.reset(None)?;
                    }
                }
                e.scene().data().timers()
            }
            EnvKind::Ant => {
                let layout = Layout::named("ant-big")?;
                let mut e = AntMazeEnv::new(&layout, AntMazeTask::d4rl(&layout)?)?;
                e.reset(Some(0))?;
                for _ in 0..steps {
                    let a: Vec<f64> = (0..8).map(|_| rng.random_range(-1.0..1.0)).collect();
                    if e.step(&a)?.done() {
                        e.reset(None)?;
                    }
                }
                e.data().timers()
            }
        };
        println!(
            "{steps} env steps in {:.2} s",
            start.elapsed().as_secs_f64()
        );
        println!("| stage | µs per call | calls |\n|---|---|---|");
        for (name, us, n) in timers {
            println!("| {name} | {us:.2} | {n} |");
        }
        Ok(())
    }
}
