//! `simpl sweep` end to end on a tiny preset (2 seeds × 2 methods: 4 cells on one shared
//! phase-1 unit and one shared phase-2 unit): the local backend killed mid-sweep and started
//! again runs only what was unfinished and collects the same report as a sweep run through;
//! and, where `scripts/test` has started a one-node Slurm (`scripts/slurm-local`), the Slurm
//! backend, with one array element cancelled mid-run and resubmitted, collects the same report
//! too.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const TINY_TARGET: &str = r#"
[target]
goals = "targets.csv"
tasks = [0, 1]
seeds = [0]
episodes = 30
conditioning_episodes = 4
horizon = 60

[target.prior_sac]
batch = 16
"#;

const PLAN: &str = r#"
name = "grid"
preset = "tiny.toml"

[axes]
method = ["simpl", "spirl"]
"target.seeds" = [[0], [1]]

[slurm]
cpus_per_task = 1
mem = "1G"
time = "00:30:00"
"#;

/// A folder with the tiny preset, its goal lists and the plan.
fn workspace() -> tempfile::TempDir {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path();
    std::fs::write(p.join("tiny.toml"), common::tiny_preset_16(TINY_TARGET)).unwrap();
    std::fs::write(p.join("goals.csv"), "x,y\n10,13\n8,10\n10,8\n").unwrap();
    std::fs::write(p.join("targets.csv"), "x,y\n10,11.3\n11.2,10\n").unwrap();
    std::fs::write(p.join("plan.toml"), PLAN).unwrap();
    tmp
}

fn simpl(cwd: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_simpl"));
    c.args(args).current_dir(cwd);
    c
}

fn ok(out: Output, what: &str) -> String {
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{what}: {}\n{text}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

/// Collects the sweep under `out` and returns its report and summary table.
fn collected(cwd: &Path, out: &str) -> (String, String) {
    ok(
        simpl(cwd, &["sweep", "collect", "plan.toml", "--out", out])
            .output()
            .unwrap(),
        "collect",
    );
    let root = cwd.join(out).join("grid");
    let read = |f: &str| std::fs::read_to_string(root.join(f)).unwrap();
    (read("report.md"), read("summary.csv"))
}

fn markers(root: &Path) -> usize {
    ["shared", "cells"]
        .iter()
        .filter_map(|d| std::fs::read_dir(root.join(d)).ok())
        .flatten()
        .filter(|e| e.as_ref().unwrap().path().join("sweep.json").is_file())
        .count()
}

#[test]
fn a_killed_local_sweep_resumes_and_collects_what_one_run_through_does() {
    let tmp = workspace();
    let cwd = tmp.path();
    let through = ok(
        simpl(
            cwd,
            &["sweep", "plan.toml", "--out", "through", "--jobs", "2"],
        )
        .output()
        .unwrap(),
        "sweep",
    );
    assert!(
        through.contains("6 units run, 0 already finished"),
        "{through}"
    );
    let (report, summary) = collected(cwd, "through");
    assert!(
        report.contains("4 cells over the axes method, target.seeds; 4 finished"),
        "{report}"
    );
    for cell in [
        "method-simpl_seeds-0",
        "method-simpl_seeds-1",
        "method-spirl_seeds-0",
        "method-spirl_seeds-1",
    ] {
        assert!(report.contains(&format!("| {cell} |")), "{cell}:\n{report}");
    }
    assert_eq!(summary.lines().count(), 5, "{summary}");

    // Killed (the whole process group) once the shared units and a cell are done, then started
    // again: only the unfinished units run.
    let mut child = simpl(
        cwd,
        &["sweep", "plan.toml", "--out", "killed", "--jobs", "1"],
    );
    std::os::unix::process::CommandExt::process_group(&mut child, 0);
    let mut child = child.spawn().unwrap();
    let root = cwd.join("killed/grid");
    let start = Instant::now();
    while markers(&root) < 3 {
        assert!(start.elapsed() < Duration::from_secs(600), "no progress");
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before the kill"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let group = format!("-{}", child.id());
    Command::new("kill")
        .args(["-KILL", "--", &group])
        .status()
        .unwrap();
    child.wait().unwrap();
    let done = markers(&root);
    assert!((3..6).contains(&done), "{done} units done at the kill");
    let resumed = ok(
        simpl(
            cwd,
            &["sweep", "plan.toml", "--out", "killed", "--jobs", "2"],
        )
        .output()
        .unwrap(),
        "resumed sweep",
    );
    assert!(
        resumed.contains(&format!("{} units run, {done} already finished", 6 - done)),
        "{resumed}"
    );
    assert_eq!(collected(cwd, "killed"), (report, summary));
    let status = ok(
        simpl(cwd, &["sweep", "status", "plan.toml", "--out", "killed"])
            .output()
            .unwrap(),
        "status",
    );
    assert_eq!(status.matches("| done |").count(), 6, "{status}");
}

fn wait_for(what: &str, limit: Duration, mut f: impl FnMut() -> bool) {
    let start = Instant::now();
    while !f() {
        assert!(start.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn squeue(job: &str) -> String {
    let out = Command::new("squeue")
        .args([
            "--noheader",
            "--array",
            "--format=%i %T",
            &format!("--jobs={job}"),
        ])
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
#[ignore = "needs a running Slurm: scripts/test starts one with scripts/slurm-local"]
fn a_slurm_sweep_with_a_cancelled_element_resubmitted_collects_what_the_local_one_does() {
    let tmp = workspace();
    let cwd = tmp.path();
    ok(
        simpl(
            cwd,
            &["sweep", "plan.toml", "--out", "local", "--jobs", "2"],
        )
        .output()
        .unwrap(),
        "local sweep",
    );
    let local = collected(cwd, "local");

    let submitted = ok(
        simpl(
            cwd,
            &["sweep", "plan.toml", "--out", "slurm", "--backend", "slurm"],
        )
        .output()
        .unwrap(),
        "sbatch",
    );
    println!("{submitted}");
    let cells_job = submitted
        .lines()
        .find(|l| l.starts_with("level 2: job array "))
        .and_then(|l| l.split_whitespace().nth(4))
        .expect("the cells' array")
        .to_string();
    // Cancel the first cell's element once it runs (a checkpoint of its first target run).
    let root: PathBuf = cwd.join("slurm/grid");
    let first_cell = root.join("cells/method-simpl_seeds-0/targets");
    wait_for("the first cell to start", Duration::from_secs(900), || {
        let queue = squeue(&cells_job);
        if queue.trim().is_empty() {
            let status = simpl(cwd, &["sweep", "status", "plan.toml", "--out", "slurm"]).output();
            panic!("the cells' array left the queue before its first cell ran:\n{status:?}");
        }
        first_cell.is_dir() && queue.contains(&format!("{cells_job}_0 RUNNING"))
    });
    let cancelled = Command::new("scancel")
        .arg(format!("{cells_job}_0"))
        .status()
        .unwrap();
    assert!(cancelled.success());
    wait_for(
        "the sweep's arrays to leave the queue",
        Duration::from_secs(900),
        || squeue(&cells_job).trim().is_empty(),
    );
    let status = ok(
        simpl(cwd, &["sweep", "status", "plan.toml", "--out", "slurm"])
            .output()
            .unwrap(),
        "status",
    );
    println!("{status}");
    assert_eq!(status.matches("| done |").count(), 5, "{status}");
    assert!(
        status.contains("| method-simpl_seeds-0 | Cell | failed | ")
            && status.contains("/slurm/logs/level2-"),
        "{status}"
    );
    // Submitted again: only the cancelled cell, which resumes from its checkpoint.
    let again = ok(
        simpl(
            cwd,
            &["sweep", "plan.toml", "--out", "slurm", "--backend", "slurm"],
        )
        .output()
        .unwrap(),
        "sbatch again",
    );
    assert!(
        again.contains("level 2: job array") && again.contains("(1 units: method-simpl_seeds-0)"),
        "{again}"
    );
    assert!(
        !again.contains("level 0") && !again.contains("level 1"),
        "{again}"
    );
    wait_for("the resubmitted cell", Duration::from_secs(900), || {
        root.join("cells/method-simpl_seeds-0/sweep.json").is_file()
    });
    assert_eq!(collected(cwd, "slurm"), local);
}
