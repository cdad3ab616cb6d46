//! The networks' pinned code paths (docs/reliability.md, "Numerics across machines"): the
//! command line pins them unless told not to, and a checkpoint resumed under other numerics says
//! so and records the new label, and the committed maze report repeats from its published
//! artefacts, digit for digit, on whatever machine runs the tests.

use std::path::Path;
use std::process::{Command, Output};

/// The `simpl` binary with `args` in the crate's directory, the numerics variables only as
/// `env` sets them.
fn simpl(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_simpl"));
    command
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env_remove("SIMPL_NUMERICS");
    for (k, _) in simpl::numerics::PINS {
        command.env_remove(k);
    }
    command.envs(env.iter().copied());
    let out = command.output().unwrap();
    assert!(
        out.status.success(),
        "simpl {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn info(env: &[(&str, &str)]) -> String {
    String::from_utf8(simpl(&["info"], env).stdout).unwrap()
}

fn pinnable() -> bool {
    simpl::numerics::has_avx2()
}

#[test]
fn the_command_line_pins_the_networks_code_paths_unless_told_not_to() {
    let default = info(&[]);
    if pinnable() {
        assert!(default.contains("numerics: avx2\n"), "{default}");
    } else {
        assert!(default.contains("numerics: native ("), "{default}");
    }
    let native = info(&[("SIMPL_NUMERICS", "native")]);
    assert!(native.contains("numerics: native ("), "{native}");
    // Opting out of the pinning leaves the allocator tuned.
    assert!(native.contains("malloc: tuned"), "{native}");
    // A variable the user set is kept; the others are pinned beside it.
    let user = info(&[("MKL_CBWR", "COMPATIBLE")]);
    if pinnable() {
        assert!(
            user.contains(
                "numerics: user (MKL_CBWR=COMPATIBLE, ATEN_CPU_CAPABILITY=avx2, ONEDNN_MAX_CPU_ISA=AVX2; "
            ),
            "{user}"
        );
    }
}

#[test]
fn a_run_resumed_under_other_numerics_warns_and_records_them() {
    if !pinnable() {
        eprintln!("skipped: this CPU has no AVX2, so every process runs native");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("spirl");
    let out_s = out.to_str().unwrap();
    let run = |episodes: &str, env: &[(&str, &str)]| {
        let args = [
            "train",
            "--method",
            "spirl",
            "--from",
            "reports/maze-quick",
            "--task",
            "0",
            "--episodes",
            episodes,
            "--out",
            out_s,
        ];
        String::from_utf8(simpl(&args, env).stderr).unwrap()
    };
    let first = run("1", &[]);
    assert!(!first.contains("written under numerics"), "{first}");
    let config = |dir: &Path| std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(
        config(&out).contains("numerics = \"avx2\""),
        "{}",
        config(&out)
    );
    let resumed = run("2", &[("SIMPL_NUMERICS", "native")]);
    assert!(
        resumed.contains("was written under numerics avx2 and resumes under native ("),
        "{resumed}"
    );
    assert!(
        config(&out).contains("numerics = \"native ("),
        "{}",
        config(&out)
    );
}

/// The first `n` rows of `method`'s run on task 0, seed 0 from `reports/maze-quick`'s
/// artefacts, and the report's own.
fn rerun_and_reported(method: &str, n: usize) -> (Vec<String>, Vec<String>) {
    let report = Path::new(env!("CARGO_MANIFEST_DIR")).join("reports/maze-quick");
    let reported_dir = report.join(format!("targets/{method}-task0-seed0"));
    let recorded = std::fs::read_to_string(reported_dir.join("config.toml")).unwrap();
    assert!(
        recorded.contains("numerics = \"avx2\""),
        "the report's runs were made under other numerics: {recorded}"
    );
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join(method);
    let (command, method_args): (&str, &[&str]) = match method {
        "simpl" => ("adapt", &[]),
        _ => ("train", &["--method", method]),
    };
    let episodes = n.to_string();
    let mut args = vec![command];
    args.extend_from_slice(method_args);
    args.extend_from_slice(&[
        "--from",
        "reports/maze-quick",
        "--task",
        "0",
        "--episodes",
        &episodes,
        "--out",
        out.to_str().unwrap(),
    ]);
    simpl(&args, &[]);
    let rows = |dir: &Path| -> Vec<String> {
        std::fs::read_to_string(dir.join("metrics.csv"))
            .unwrap()
            .lines()
            .take(n + 1)
            .map(str::to_string)
            .collect()
    };
    (rows(&out), rows(&reported_dir))
}

#[test]
fn the_committed_maze_report_repeats_from_its_artefacts_on_this_machine() {
    if !pinnable() {
        eprintln!("skipped: this CPU has no AVX2, and the report was made on the pinned paths");
        return;
    }
    // SPiRL: an episode without updates, then two with 200 updates each; SiMPL: conditioning
    // episodes under the meta-trained encoder's prior.
    for (method, n) in [("spirl", 3), ("simpl", 3)] {
        let (rerun, reported) = rerun_and_reported(method, n);
        assert_eq!(
            rerun, reported,
            "{method}: the rerun's rows, then the report's"
        );
    }
}
