//! Kill and resume: `simpl run` on a tiny preset (dataset, phase 1, meta-training with SPiRL's
//! target runs beside it, SiMPL's target runs) is SIGKILLed — the instant a checkpoint lands, and
//! at seeded random moments — and started again until it finishes; every file it leaves is
//! byte-identical to an uninterrupted run of the same seed (artefacts, shards, manifests, plots,
//! metrics rows and checkpoints but for their wall-clock columns), apart from `timing.json` and
//! the report's timing phrases. The same for `data kitchen`, killed as each shard lands.
//!
//! `scripts/soak --kill` repeats this with more kills and other seeds (`SIMPL_KILL_SEED`,
//! `SIMPL_KILLS`); the default here is one short round.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const TINY_TARGET: &str = r#"
[target]
tasks = [0]
seeds = [0]
episodes = 8
conditioning_episodes = 2
horizon = 60
"#;

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Wall-clock fields, and the count of shards a generator found already written: the only
/// things an interrupted run may report differently.
fn is_clock(key: &str) -> bool {
    key == "seconds" || key.ends_with("_seconds") || key == "resumed_shards"
}

fn without_clock(v: serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(map) => map
            .into_iter()
            .filter(|(k, _)| !is_clock(k))
            .map(|(k, v)| (k, without_clock(v)))
            .collect(),
        serde_json::Value::Array(items) => items.into_iter().map(without_clock).collect(),
        // Rows are stored as JSON text inside checkpoint metadata.
        serde_json::Value::String(s) if s.starts_with(['[', '{']) => {
            match serde_json::from_str::<serde_json::Value>(&s) {
                Ok(inner) => serde_json::Value::String(without_clock(inner).to_string()),
                Err(_) => serde_json::Value::String(s),
            }
        }
        other => other,
    }
}

/// A file's contents with its wall-clock parts removed: CSV clock columns, JSON clock keys,
/// checkpoint metadata rows' clock fields, the report's timing phrases and table.
fn normalised(path: &Path) -> Vec<u8> {
    let bytes = std::fs::read(path).unwrap();
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    if name.ends_with(".csv") {
        let text = String::from_utf8(bytes).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
        let keep: Vec<bool> = header.iter().map(|h| !is_clock(h)).collect();
        let mut out = String::new();
        for line in text.lines() {
            let cells: Vec<&str> = line.split(',').collect();
            let kept: Vec<&str> = cells
                .iter()
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(c, _)| *c)
                .collect();
            out.push_str(&kept.join(","));
            out.push('\n');
        }
        out.into_bytes()
    } else if name.ends_with(".json") {
        let v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        without_clock(v).to_string().into_bytes()
    } else if name.ends_with(".safetensors")
        && path.parent().is_some_and(|p| p.ends_with("checkpoints"))
    {
        // Checkpoints hold their rows, and rows hold wall-clock columns; artefacts are compared
        // byte for byte.
        let (tensors, meta) = simpl::nn::checkpoint::load_tensors(path).unwrap();
        let mut out = Vec::new();
        for (k, t) in &tensors {
            out.extend_from_slice(format!("{k} {:?} {:?}", t.size(), t.kind()).as_bytes());
            let flat = t.flatten(0, -1).to_kind(tch::Kind::Double);
            for x in Vec::<f64>::try_from(&flat).unwrap() {
                out.extend_from_slice(&x.to_bits().to_le_bytes());
            }
        }
        for (k, v) in meta {
            let v = without_clock(serde_json::Value::String(v));
            out.extend_from_slice(format!("{k}={v}\n").as_bytes());
        }
        out
    } else if name == "report.md" {
        let mut text = String::from_utf8(bytes).unwrap();
        text.truncate(text.find("## Wall-clock time").unwrap_or(text.len()));
        while let Some(at) = text.find("the stage took ") {
            let end = text[at..]
                .find("invocation(s)")
                .map_or(text.len(), |e| at + e + "invocation(s)".len());
            text.replace_range(at..end, "<clock>");
        }
        // " (resumed at step 40)": where the last invocation took over.
        while let Some(at) = text.find(" (resumed at ") {
            let end = at + text[at..].find(')').unwrap() + 1;
            text.replace_range(at..end, "");
        }
        // "(k of n shards reused from an earlier run)": k counts what the killed run had written.
        while let Some(end) = text.find(" shards reused from an earlier run") {
            let at = text[..end].rfind('(').unwrap();
            text.replace_range(at..end + " shards reused".len(), "(<reused>");
        }
        text.into_bytes()
    } else {
        bytes
    }
}

/// Every file under `root` (relative path → normalised contents), without `timing.json`.
fn files(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(root, &path, out);
                continue;
            }
            let rel = path.strip_prefix(root).unwrap().to_path_buf();
            if rel.file_name().is_some_and(|n| n == "timing.json") {
                continue;
            }
            out.insert(rel, normalised(&path));
        }
    }
    let mut out = BTreeMap::new();
    walk(root, root, &mut out);
    out
}

fn assert_same_files(reference: &Path, resumed: &Path) {
    let (a, b) = (files(reference), files(resumed));
    let only = |x: &BTreeMap<PathBuf, Vec<u8>>, y: &BTreeMap<PathBuf, Vec<u8>>| {
        x.keys()
            .filter(|k| !y.contains_key(*k))
            .cloned()
            .collect::<Vec<_>>()
    };
    assert!(
        only(&a, &b).is_empty() && only(&b, &a).is_empty(),
        "only in the uninterrupted run: {:?}; only in the killed one: {:?}",
        only(&a, &b),
        only(&b, &a)
    );
    let differ: Vec<&PathBuf> = a.keys().filter(|k| a[*k] != b[*k]).collect();
    for path in &differ {
        if let (Ok(x), Ok(y)) = (
            std::str::from_utf8(&a[*path]),
            std::str::from_utf8(&b[*path]),
        ) {
            let first = x.lines().zip(y.lines()).find(|(p, q)| p != q);
            eprintln!("{}: first differing line:\n  {first:?}", path.display());
        }
    }
    if !differ.is_empty()
        && let Ok(keep) = std::env::var("SIMPL_KILL_KEEP")
    {
        let _ = Command::new("cp")
            .args(["-r"])
            .arg(reference)
            .arg(&keep)
            .status();
        let _ = Command::new("cp")
            .args(["-r"])
            .arg(resumed)
            .arg(&keep)
            .status();
    }
    assert!(differ.is_empty(), "files that differ: {differ:?}");
    assert!(a.len() >= 3, "the runs left files: {:?}", a.keys());
}

/// Runs `args` in `cwd` to the end; returns how long it took.
fn run_through(cwd: &Path, args: &[&str]) -> Duration {
    let start = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_simpl"))
        .args(args)
        .current_dir(cwd)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    start.elapsed()
}

/// The modification times of every file named `watch` under `root`.
fn stamps(root: &Path, watch: &str) -> BTreeMap<PathBuf, std::time::SystemTime> {
    fn walk(dir: &Path, watch: &str, out: &mut BTreeMap<PathBuf, std::time::SystemTime>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                walk(&path, watch, out);
            } else if path.file_name().is_some_and(|n| n == watch)
                && let Ok(m) = entry.metadata().and_then(|m| m.modified())
            {
                out.insert(path, m);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(root, watch, &mut out);
    out
}

/// Starts `args` in `cwd` and SIGKILLs it `kills` times, then lets it finish; returns how many
/// kills landed before the run ended. Even rounds kill at a chosen moment — the instant a file
/// named `watch` (a checkpoint, a manifest) is written, the window between a commit and the
/// files written after it —, odd rounds after a random delay drawn within `span`.
fn run_with_kills(
    cwd: &Path,
    args: &[&str],
    span: Duration,
    kills: u64,
    seed: u64,
    watch: &str,
) -> u64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut landed = 0;
    for round in 0..=kills {
        let before = stamps(cwd, watch);
        let mut child = Command::new(env!("CARGO_BIN_EXE_simpl"))
            .args(args)
            .current_dir(cwd)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        if round < kills {
            let chosen = round % 2 == 0;
            let deadline = Instant::now() + span.mul_f64(rng.random_range(0.15..0.6));
            loop {
                if child.try_wait().unwrap().is_some() {
                    break;
                }
                if chosen {
                    if stamps(cwd, watch) != before {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(1));
                } else {
                    if Instant::now() >= deadline {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
            if child.try_wait().unwrap().is_none() {
                child.kill().unwrap(); // SIGKILL
                child.wait().unwrap();
                landed += 1;
                continue;
            }
        }
        let out = child.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{args:?} after {landed} kills: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        break;
    }
    landed
}

#[test]
fn a_pipeline_killed_at_random_moments_ends_byte_identical_to_one_run_through() {
    let kills = env_u64("SIMPL_KILLS", 4);
    let seed = env_u64("SIMPL_KILL_SEED", 1);
    let tmp = tempfile::tempdir().unwrap();
    let (reference, killed) = (tmp.path().join("reference"), tmp.path().join("killed"));
    for dir in [&reference, &killed] {
        std::fs::create_dir(dir).unwrap();
        std::fs::write(dir.join("tiny.toml"), common::tiny_preset_16(TINY_TARGET)).unwrap();
        std::fs::write(dir.join("goals.csv"), "x,y\n10,13\n8,10\n10,8\n").unwrap();
    }
    let args = ["run", "--preset", "tiny.toml", "--out", "runs"];
    let took = run_through(&reference, &args);
    let landed = run_with_kills(&killed, &args, took, kills, seed, "latest.safetensors");
    eprintln!("pipeline: {landed} of {kills} kills landed (a run through took {took:.1?})");
    assert!(landed >= 1, "no kill landed before the run ended");
    assert_same_files(&reference, &killed);
}

#[test]
fn the_baselines_killed_at_random_moments_end_byte_identical_to_one_run_through() {
    let kills = env_u64("SIMPL_KILLS", 4);
    let seed = env_u64("SIMPL_KILL_SEED", 2);
    let tmp = tempfile::tempdir().unwrap();
    let (reference, killed) = (tmp.path().join("reference"), tmp.path().join("killed"));
    let preset = common::tiny_preset_16(&format!(
        "{}\n{TINY_TARGET}\nsac_updates_per_transition = 0.05\n[target.sac]\nbatch = 16\n",
        common::TINY_BASELINES
    ))
    .replace(
        r#"stages = ["data", "skills", "meta", "spirl", "simpl"]"#,
        r#"stages = ["data", "skills", "pearl-meta", "pearl-ft", "bc", "bc-pearl-meta", "bc-pearl", "mtrl-experts", "mtrl-distill", "mtrl"]"#,
    );
    assert!(preset.contains("\"mtrl\"]"), "the stages line was replaced");
    for dir in [&reference, &killed] {
        std::fs::create_dir(dir).unwrap();
        std::fs::write(dir.join("tiny.toml"), &preset).unwrap();
        std::fs::write(dir.join("goals.csv"), "x,y\n10,13\n8,10\n10,8\n").unwrap();
    }
    let args = ["run", "--preset", "tiny.toml", "--out", "runs"];
    let took = run_through(&reference, &args);
    let landed = run_with_kills(&killed, &args, took, kills, seed, "latest.safetensors");
    eprintln!("baselines: {landed} of {kills} kills landed (a run through took {took:.1?})");
    assert!(landed >= 1, "no kill landed before the run ended");
    assert_same_files(&reference, &killed);
}

#[test]
fn a_run_carried_with_its_finished_stages_sealed_goes_on_to_what_one_run_through_gives() {
    let tmp = tempfile::tempdir().unwrap();
    let (reference, first, carried) = (
        tmp.path().join("reference"),
        tmp.path().join("first"),
        tmp.path().join("carried"),
    );
    let full = common::tiny_preset_16(TINY_TARGET);
    let phases = r#"stages = ["data", "skills", "meta", "spirl", "simpl"]"#;
    let partial = full.replace(phases, r#"stages = ["data", "skills", "meta", "spirl"]"#);
    assert_ne!(partial, full, "the stages line was replaced");
    for (dir, preset) in [(&reference, &full), (&first, &partial), (&carried, &full)] {
        std::fs::create_dir(dir).unwrap();
        std::fs::write(dir.join("tiny.toml"), preset).unwrap();
        std::fs::write(dir.join("goals.csv"), "x,y\n10,13\n8,10\n10,8\n").unwrap();
    }
    let args = ["run", "--preset", "tiny.toml", "--out", "runs"];
    run_through(&reference, &args);
    // One machine runs the first stages; the next carries them and runs SiMPL's phase 3.
    run_through(&first, &args);
    let (from, to) = (first.join("runs/tiny"), carried.join("runs/tiny"));
    run_through(
        tmp.path(),
        &[
            "carry",
            from.to_str().unwrap(),
            "--to",
            to.to_str().unwrap(),
            "--without-figures",
        ],
    );
    let sealed = [
        PathBuf::from("runs/tiny/meta/checkpoints/latest.safetensors"),
        PathBuf::from("runs/tiny/targets/spirl-task0-seed0/checkpoints/latest.safetensors"),
    ];
    for rel in &sealed {
        let (tensors, meta) = simpl::nn::checkpoint::load_tensors(&carried.join(rel)).unwrap();
        let names: Vec<&String> = tensors.keys().collect();
        assert!(
            names == ["sealed"] && meta["sealed"] == "true",
            "{}: {names:?}",
            rel.display()
        );
        let size = |dir: &Path| std::fs::metadata(dir.join(rel)).unwrap().len();
        assert!(size(&carried) * 10 < size(&first), "{}", rel.display());
    }
    assert!(
        !to.join("targets/curves.png").exists(),
        "figures are left out"
    );
    // The sealed stages' tables are written again from their checkpoints' rows.
    for rel in [
        "runs/tiny/meta/metrics.csv",
        "runs/tiny/targets/spirl-task0-seed0/metrics.csv",
    ] {
        std::fs::remove_file(carried.join(rel)).unwrap();
    }
    run_through(&carried, &args);
    // Every file but the sealed checkpoints is what one run through left, and those hold its
    // metadata and rows.
    let (mut a, mut b) = (files(&reference), files(&carried));
    for rel in &sealed {
        let (_, mut meta) = simpl::nn::checkpoint::load_tensors(&carried.join(rel)).unwrap();
        meta.remove("sealed");
        let (_, kept) = simpl::nn::checkpoint::load_tensors(&reference.join(rel)).unwrap();
        let clockless = |m: &BTreeMap<String, String>| {
            m.iter()
                .map(|(k, v)| {
                    (
                        k.clone(),
                        without_clock(serde_json::Value::String(v.clone())),
                    )
                })
                .collect::<BTreeMap<_, _>>()
        };
        assert_eq!(clockless(&meta), clockless(&kept), "{}", rel.display());
        a.remove(rel);
        b.remove(rel);
    }
    let differ: Vec<&PathBuf> = a.keys().filter(|k| b.get(*k) != Some(&a[*k])).collect();
    assert!(
        differ.is_empty() && a.len() == b.len(),
        "files that differ: {differ:?}"
    );
    // A sealed stage refuses to run on, naming its checkpoint.
    let longer = full.replace("episodes = 8", "episodes = 9");
    std::fs::write(carried.join("tiny.toml"), longer).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_simpl"))
        .args(args)
        .current_dir(&carried)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("is sealed"),
        "{stderr}"
    );
    assert!(stderr.contains("spirl-task0-seed0"), "{stderr}");
    // The refused run leaves the sealed run's record as it was.
    let record =
        std::fs::read_to_string(carried.join("runs/tiny/targets/spirl-task0-seed0/config.toml"));
    assert!(record.unwrap().contains("episodes = 8"));
}

#[test]
fn a_kitchen_dataset_killed_at_random_moments_ends_byte_identical() {
    let kills = env_u64("SIMPL_KILLS", 3);
    let seed = env_u64("SIMPL_KILL_SEED", 1);
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("kitchen.toml");
    std::fs::write(&config, "episodes = 4\nshard_size = 1\nseed = 4\n").unwrap();
    let c = config.to_str().unwrap();
    let (reference, killed) = (tmp.path().join("reference"), tmp.path().join("killed"));
    let args = |out: &Path| {
        vec![
            "data".to_string(),
            "kitchen".into(),
            "--out".into(),
            out.to_str().unwrap().into(),
            "--config".into(),
            c.into(),
        ]
    };
    let a = args(&reference);
    let took = run_through(
        tmp.path(),
        &a.iter().map(String::as_str).collect::<Vec<_>>(),
    );
    let b = args(&killed);
    let b: Vec<&str> = b.iter().map(String::as_str).collect();
    let landed = run_with_kills(tmp.path(), &b, took, kills, seed, "manifest.json");
    eprintln!("kitchen data: {landed} of {kills} kills landed (a run through took {took:.1?})");
    assert!(landed >= 1, "no kill landed before the run ended");
    assert_same_files(&reference, &killed);
}
