//! A method's target-task curve: every run's per-episode scores, and their statistics over
//! runs (mean, standard deviation, standard error), as the report's tables and figure read them.

use serde::Serialize;

use super::target::Method;

/// One run's per-episode scores (maze success as 0/1, kitchen completed subtasks).
#[derive(Debug, Clone, Serialize)]
pub struct RunScores {
    /// The target task.
    pub task: usize,
    /// The run's seed.
    pub seed: u64,
    /// One score per episode.
    pub scores: Vec<f64>,
    /// Per episode, the kitchen subtasks it completed, in order, joined by `+` (empty in the
    /// maze).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub completed: Vec<String>,
}

/// Every run of one method on the target tasks.
#[derive(Debug, Clone, Serialize)]
pub struct Curve {
    /// SiMPL, SPiRL or SAC.
    pub method: Method,
    /// Leading episodes that were SiMPL conditioning episodes (0 for the baselines).
    pub conditioning: usize,
    /// One entry per (task, seed).
    pub runs: Vec<RunScores>,
}

/// Mean, sample standard deviation and standard error of the mean (NaN for the last two
/// with fewer than two values).
pub fn mean_std_se(v: &[f64]) -> (f64, f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return (mean, f64::NAN, f64::NAN);
    }
    let std = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    (mean, std, std / n.sqrt())
}

impl Curve {
    /// Episodes every run has.
    pub fn episodes(&self) -> usize {
        self.runs.iter().map(|r| r.scores.len()).min().unwrap_or(0)
    }

    /// Mean, std and standard error over runs at `episode`.
    pub fn at(&self, episode: usize) -> Option<(f64, f64, f64)> {
        (episode < self.episodes() && !self.runs.is_empty()).then(|| {
            let v: Vec<f64> = self.runs.iter().map(|r| r.scores[episode]).collect();
            mean_std_se(&v)
        })
    }

    /// Each run's mean score over episodes `first..=last` (as many of them as it has), with
    /// the last episode that every run reached; None if some run stops before `first`.
    pub fn window(&self, first: usize, last: usize) -> Option<(Vec<f64>, usize)> {
        let n = self.episodes();
        if n <= first || self.runs.is_empty() {
            return None;
        }
        let end = last.min(n - 1);
        let means = self
            .runs
            .iter()
            .map(|r| {
                let w = &r.scores[first..=end];
                w.iter().sum::<f64>() / w.len() as f64
            })
            .collect();
        Some((means, end))
    }
}

/// The methods' names as the paper writes them.
pub fn method_name(method: Method) -> &'static str {
    match method {
        Method::Sac => "SAC",
        Method::Spirl => "SPiRL",
        Method::Simpl => "SiMPL",
        Method::Pearl => "PEARL",
        Method::PearlFt => "PEARL-ft",
        Method::BcPearl => "BC+PEARL",
        Method::Mtrl => "MTRL",
        Method::BcMaml => "BC+MAML",
    }
}
