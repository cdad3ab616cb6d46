//! Paired throughput measurement: a candidate and its baseline are timed in alternating
//! blocks in the same process, so machine noise hits both alike and their ratio is stable.

use std::time::{Duration, Instant};

/// Steps per second of each side and candidate / baseline.
pub struct Ratio {
    pub baseline: f64,
    pub candidate: f64,
}

impl Ratio {
    pub fn value(&self) -> f64 {
        self.candidate / self.baseline
    }
}

fn block(f: &mut dyn FnMut() -> u64, budget: Duration) -> f64 {
    let start = Instant::now();
    let mut steps = 0u64;
    while start.elapsed() < budget {
        steps += f();
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Times `rounds` alternating blocks of each closure; each call returns the steps it ran.
pub fn paired(
    label: &str,
    baseline_label: &str,
    mut baseline: impl FnMut() -> u64,
    candidate_label: &str,
    mut candidate: impl FnMut() -> u64,
) -> Ratio {
    let (rounds, budget) = (15, Duration::from_millis(80));
    block(&mut baseline, budget);
    block(&mut candidate, budget);
    let (mut b, mut c) = (Vec::new(), Vec::new());
    for _ in 0..rounds {
        b.push(block(&mut baseline, budget));
        c.push(block(&mut candidate, budget));
    }
    let ratio = Ratio {
        baseline: median(b),
        candidate: median(c),
    };
    println!(
        "{label}: {baseline_label} {:.0} steps/s, {candidate_label} {:.0} steps/s, ratio {:.3}",
        ratio.baseline,
        ratio.candidate,
        ratio.value()
    );
    ratio
}
