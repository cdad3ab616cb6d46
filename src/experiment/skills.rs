//! The skill-evaluation stage: the three arms of `skill::eval`, their files and summary.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::env::EnvError;
use crate::env::maze::Layout;
use crate::experiment::plot::{PlotError, visitation_map};
use crate::skill::FrozenSkills;
use crate::skill::eval::{Arm, ArmResult, SkillEvalConfig, maze_arm};

#[derive(Debug, thiserror::Error)]
pub enum SkillEvalError {
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Runs prior, N(0, I) and random-action rollouts and writes `eval.json`, `eval.md` and one
/// visitation map per arm into `out`.
pub fn evaluate_skills(
    skills: &FrozenSkills,
    config: &SkillEvalConfig,
    seed: u64,
    out: &Path,
) -> Result<Vec<ArmResult>, SkillEvalError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SkillEvalError::Io {
            path: path.clone(),
            source,
        }
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    let arms = [Arm::Prior, Arm::StandardNormal, Arm::RandomActions]
        .into_iter()
        .map(|arm| maze_arm(Some(skills), arm, config, seed))
        .collect::<Result<Vec<_>, _>>()?;
    let layout = Layout::named(&config.layout).map_err(|e| EnvError::Config(e.to_string()))?;
    for a in &arms {
        let name = serde_json::to_value(a.arm).expect("arm serialises");
        let name = name.as_str().expect("arm is a string");
        visitation_map(
            &out.join(format!("visits-{name}")),
            &format!("Cells visited: {name}"),
            &layout,
            &a.visits,
        )?;
    }
    let json = serde_json::to_string_pretty(&arms).expect("results serialise");
    std::fs::write(out.join("eval.json"), json).map_err(io(&out.join("eval.json")))?;
    std::fs::write(out.join("eval.md"), eval_markdown(&arms, config))
        .map_err(io(&out.join("eval.md")))?;
    Ok(arms)
}

pub fn eval_markdown(arms: &[ArmResult], config: &SkillEvalConfig) -> String {
    let mut md = format!(
        "## Skill-space coverage ({} episodes of {} steps from (10, 10))\n\n| arm | cells visited | coverage | target goals touched | mean path length |\n|---|---|---|---|---|\n",
        config.episodes, config.horizon
    );
    for a in arms {
        writeln!(
            md,
            "| {:?} | {}/{} | {:.1}% | {:.0}% | {:.1} |",
            a.arm,
            a.cells_visited,
            a.cells_reachable,
            100.0 * a.coverage,
            100.0 * a.target_goals_touched,
            a.mean_path_length
        )
        .expect("String write");
    }
    md.push_str("\n![prior](visits-prior.png) ![N(0, I)](visits-standard-normal.png) ![random](visits-random-actions.png)\n");
    md
}
