//! A seeded mutation fuzzer over every parser of user input: the MJCF loader, the MCAP episode
//! reader, the dataset manifest, presets and the `data kitchen` config.
//!
//! Each case mutates a valid input (bytes, or the parsed TOML/JSON tree) and sorts the result:
//! *accepted*, *refused* (a clean error), *panicked*, or *silent* — a known-bad input accepted
//! (an unknown key, a value of the wrong type) or damaged data read back as different data
//! without an error. The test fails on any panic or silent accept; a MuJoCo abort ends the
//! process and fails it too.
//!
//! `scripts/test` runs the default few thousand cases (seconds). `scripts/soak` drives the same
//! test for hours through the environment: `SIMPL_FUZZ_CASES` (cases per target, default as
//! below), `SIMPL_FUZZ_SEED`, `SIMPL_FUZZ_START` (first case index), `SIMPL_FUZZ_TARGET` (one
//! target only), `SIMPL_FUZZ_REPORT` (a file each target appends its tally to, as a JSON line)
//! and `SIMPL_FUZZ_PROGRESS` (a file holding the case under test and the counts before it, as
//! JSON, so a driver can tell which input ended the process and lose no count).

use std::collections::BTreeMap;
use std::io::Write;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

use simpl::data::kitchen::KitchenDataConfig;
use simpl::data::maze::{MazeDataConfig, MazeSource};
use simpl::data::{Dataset, Target, generate, read_episodes};
use simpl::experiment::preset::Preset;
use simpl::mujoco::{Data, Model};

// ---------------------------------------------------------------------------------------------
// The harness

enum Outcome {
    Accepted,
    Refused,
    Silent(String),
}

#[derive(Default, serde::Serialize)]
struct Tally {
    target: String,
    seed: u64,
    start: u64,
    inputs: u64,
    accepted: u64,
    refused: u64,
    panicked: u64,
    silent: u64,
    examples: Vec<String>,
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Runs `cases` mutated inputs of one target; case `i` draws from its own stream, so a
/// driver can resume at any case.
fn fuzz(target: &str, default_cases: u64, mut case: impl FnMut(&mut ChaCha8Rng) -> Outcome) {
    if std::env::var("SIMPL_FUZZ_TARGET").is_ok_and(|t| t != target) {
        return;
    }
    let seed = env_u64("SIMPL_FUZZ_SEED", 0x51_4d_50_4c);
    let start = env_u64("SIMPL_FUZZ_START", 0);
    let cases = env_u64("SIMPL_FUZZ_CASES", default_cases);
    let progress = std::env::var("SIMPL_FUZZ_PROGRESS").ok();
    let mut tally = Tally {
        target: target.into(),
        seed,
        start,
        ..Tally::default()
    };
    for i in start..start + cases {
        if let Some(p) = &progress {
            // The case under test and the counts before it: what a driver needs if it aborts.
            let line = serde_json::json!({
                "target": target, "seed": seed, "case": i, "inputs": tally.inputs,
                "accepted": tally.accepted, "refused": tally.refused,
                "panicked": tally.panicked, "silent": tally.silent,
            });
            std::fs::write(p, line.to_string()).unwrap();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ i.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        rng.set_stream(
            target
                .bytes()
                .fold(0u64, |h, b| h.wrapping_mul(31) ^ b as u64),
        );
        tally.inputs += 1;
        match catch_unwind(AssertUnwindSafe(|| case(&mut rng))) {
            Ok(Outcome::Accepted) => tally.accepted += 1,
            Ok(Outcome::Refused) => tally.refused += 1,
            Ok(Outcome::Silent(why)) => {
                tally.silent += 1;
                if tally.examples.len() < 10 {
                    tally.examples.push(format!("case {i}: silent: {why}"));
                }
            }
            Err(payload) => {
                tally.panicked += 1;
                let message = payload
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                if tally.examples.len() < 10 {
                    tally.examples.push(format!("case {i}: panic: {message}"));
                }
            }
        }
    }
    if let Ok(report) = std::env::var("SIMPL_FUZZ_REPORT") {
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(report)
            .unwrap();
        writeln!(f, "{}", serde_json::to_string(&tally).unwrap()).unwrap();
    }
    eprintln!(
        "{target}: {} inputs, {} accepted, {} refused, {} panicked, {} silent",
        tally.inputs, tally.accepted, tally.refused, tally.panicked, tally.silent
    );
    assert!(
        tally.panicked == 0 && tally.silent == 0,
        "{target}: {:#?}",
        tally.examples
    );
}

const TOKENS: &[&[u8]] = &[
    b"<",
    b">",
    b"/>",
    b"\"",
    b"=",
    b" ",
    b"\0",
    b"-1",
    b"0",
    b"1e308",
    b"-1e308",
    b"nan",
    b"inf",
    b"4294967296",
    b"18446744073709551616",
    b"<body>",
    b"</body>",
    b"<geom/>",
    b"<joint/>",
    b"<include file=\"x.xml\"/>",
    b"size=\"",
    b"pos=\"",
    b"type=\"",
    b"name=\"",
    b"[",
    b"]",
    b"{",
    b"}",
    b",",
    b"\n",
    b"#",
    b"'",
    b"\\",
    b"\xff\xfe",
];

/// One to four byte-level edits: bit flips, random bytes, deletions, duplications, tokens, a
/// truncation.
fn mutate_bytes(rng: &mut ChaCha8Rng, input: &[u8]) -> Vec<u8> {
    let mut out = input.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        if out.is_empty() {
            out.push(rng.random());
            continue;
        }
        let at = rng.random_range(0..out.len());
        match rng.random_range(0..7) {
            0 => out[at] ^= 1 << rng.random_range(0..8),
            1 => out[at] = rng.random(),
            2 => {
                let end = (at + rng.random_range(1..=16)).min(out.len());
                out.drain(at..end);
            }
            3 => {
                let end = (at + rng.random_range(1..=32)).min(out.len());
                let piece = out[at..end].to_vec();
                let to = rng.random_range(0..=out.len());
                out.splice(to..to, piece);
            }
            4 | 5 => {
                let token = TOKENS[rng.random_range(0..TOKENS.len())];
                out.splice(at..at, token.iter().copied());
            }
            _ => out.truncate(at),
        }
    }
    out
}

/// A known-bad edit of a config tree, or a neutral one: what `mutate_tree` did.
enum TreeEdit {
    /// An unknown key added to a table: every table refuses them.
    UnknownKey(String),
    /// A scalar replaced by a value of another type: serde does not coerce.
    WrongType(String),
    /// A scalar set to another value of its type (where, and the new value): known-bad only
    /// for the fields a target's rules name.
    Value(String, Value),
    /// Anything else (a removed key, a duplicated or removed element, a byte edit).
    Neutral,
}

fn leaves(v: &Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Object(map) => {
            out.push(path.clone());
            for (k, child) in map {
                path.push(k.clone());
                leaves(child, path, out);
                path.pop();
            }
        }
        Value::Array(items) => {
            out.push(path.clone());
            for (i, child) in items.iter().enumerate() {
                path.push(i.to_string());
                leaves(child, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

fn at_mut<'v>(v: &'v mut Value, path: &[String]) -> &'v mut Value {
    path.iter().fold(v, |v, k| match v {
        Value::Object(map) => map.get_mut(k).unwrap(),
        Value::Array(items) => &mut items[k.parse::<usize>().unwrap()],
        _ => unreachable!("paths lead through containers"),
    })
}

fn interesting_number(rng: &mut ChaCha8Rng) -> Value {
    let choices = [
        serde_json::json!(0),
        serde_json::json!(-1),
        serde_json::json!(1),
        serde_json::json!(2),
        serde_json::json!(4_294_967_296u64),
        serde_json::json!(i64::MAX),
        serde_json::json!(u64::MAX),
        serde_json::json!(-0.5),
        serde_json::json!(1e-300),
        serde_json::json!(1e300),
        serde_json::json!(0.5),
    ];
    choices[rng.random_range(0..choices.len())].clone()
}

/// One edit of a config tree (`Value`s from TOML or JSON).
fn mutate_tree(rng: &mut ChaCha8Rng, tree: &mut Value) -> TreeEdit {
    let mut paths = Vec::new();
    leaves(tree, &mut Vec::new(), &mut paths);
    let path = paths[rng.random_range(0..paths.len())].clone();
    let node = at_mut(tree, &path);
    let name = path.join(".");
    match node {
        Value::Object(map) => {
            if rng.random_bool(0.5) || map.is_empty() {
                map.insert("fuzz_unknown_key".into(), Value::from(1));
                TreeEdit::UnknownKey(name)
            } else {
                let keys: Vec<String> = map.keys().cloned().collect();
                map.remove(&keys[rng.random_range(0..keys.len())]);
                TreeEdit::Neutral
            }
        }
        Value::Array(items) => {
            if !items.is_empty() {
                let i = rng.random_range(0..items.len());
                if rng.random_bool(0.5) {
                    let dup = items[i].clone();
                    items.insert(i, dup);
                } else {
                    items.remove(i);
                }
            }
            TreeEdit::Neutral
        }
        Value::Number(_) => {
            if rng.random_bool(0.3) {
                *node = Value::String("x".into());
                TreeEdit::WrongType(name)
            } else {
                *node = interesting_number(rng);
                TreeEdit::Value(name, node.clone())
            }
        }
        Value::String(s) => {
            if rng.random_bool(0.3) {
                *node = serde_json::json!([1]);
                TreeEdit::WrongType(name)
            } else {
                let picks = [
                    "",
                    "x",
                    "../outside",
                    "/abs",
                    "nan",
                    "-1",
                    "kitchen",
                    "maze",
                ];
                let mut text = s.clone();
                let pick = picks[rng.random_range(0..picks.len())];
                if rng.random_bool(0.5) {
                    text = pick.to_string();
                } else {
                    text.push_str(pick);
                }
                *node = Value::String(text.clone());
                TreeEdit::Value(name, Value::String(text))
            }
        }
        Value::Bool(b) => {
            if rng.random_bool(0.5) {
                *node = Value::String("yes".into());
                TreeEdit::WrongType(name)
            } else {
                *node = Value::Bool(!*b);
                TreeEdit::Neutral
            }
        }
        Value::Null => TreeEdit::Neutral,
    }
}

/// A mutated TOML text: byte edits half the time, else one tree edit (with what it was).
fn mutate_toml(rng: &mut ChaCha8Rng, text: &str) -> (String, TreeEdit) {
    if rng.random_bool(0.5) {
        let bytes = mutate_bytes(rng, text.as_bytes());
        return (
            String::from_utf8_lossy(&bytes).into_owned(),
            TreeEdit::Neutral,
        );
    }
    let table: toml::Table = toml::from_str(text).unwrap();
    let mut tree = serde_json::to_value(&table).unwrap();
    let edit = mutate_tree(rng, &mut tree);
    match toml::to_string(&tree) {
        Ok(text) => (text, edit),
        // A shape TOML cannot write (an array of mixed tables): send the unedited text.
        Err(_) => (text.to_string(), TreeEdit::Neutral),
    }
}

/// `known_bad(field, value)` says whether a value edit is one the target must refuse.
fn judge_config<T, E: std::fmt::Display>(
    result: Result<T, E>,
    edit: TreeEdit,
    known_bad: fn(&str, &Value) -> bool,
) -> Outcome {
    match (result, edit) {
        (Err(_), _) => Outcome::Refused,
        (Ok(_), TreeEdit::UnknownKey(at)) => Outcome::Silent(format!("unknown key under {at:?}")),
        (Ok(_), TreeEdit::WrongType(at)) => Outcome::Silent(format!("wrong type at {at:?}")),
        (Ok(_), TreeEdit::Value(at, v)) if known_bad(&at, &v) => {
            Outcome::Silent(format!("{at} = {v} accepted"))
        }
        (Ok(_), _) => Outcome::Accepted,
    }
}

/// Preset values that made runs panic, hang or write outside `--out` (issue 25): a zero size
/// or count, a negative β, a run name that is empty or a path.
fn bad_preset_value(field: &str, v: &Value) -> bool {
    const COUNTS: [&str; 18] = [
        "skills.horizon",
        "skills.z_dim",
        "skills.lstm_embed",
        "skills.lstm_hidden",
        "skills.encoder_out",
        "skills.hidden",
        "skills.decoder_layers",
        "skills.prior_layers",
        "skills.batch",
        "skills.steps",
        "skills.validate_every",
        "skills.checkpoint_every",
        "meta.epochs",
        "meta.checkpoint_every",
        "target.episodes",
        "kitchen_data.shard_size",
        "kitchen_data.episodes",
        "kitchen_data.max_attempts",
    ];
    let number = v.as_f64();
    match field {
        f if COUNTS.contains(&f) => number.is_some_and(|n| n < 1.0),
        "skills.beta" => number.is_some_and(|n| n < 0.0),
        "name" => v
            .as_str()
            .is_some_and(|s| s.is_empty() || s.contains('/') || s == "." || s == ".."),
        _ => false,
    }
}

fn bad_kitchen_value(field: &str, v: &Value) -> bool {
    let number = v.as_f64();
    match field {
        "episodes" | "shard_size" | "max_attempts" | "env.horizon" => {
            number.is_some_and(|n| n < 1.0)
        }
        "env.noise_ratio" => number.is_some_and(|n| n < 0.0),
        _ => false,
    }
}

// ---------------------------------------------------------------------------------------------
// The targets

#[test]
fn mjcf_loader() {
    let base = std::fs::read_to_string("mjcf/pointmaze/pointmaze.xml").unwrap();
    assert!(
        Model::from_xml_str(&base).is_ok(),
        "the seed model compiles"
    );
    fuzz("mjcf", 1500, |rng| {
        let xml = String::from_utf8_lossy(&mutate_bytes(rng, base.as_bytes())).into_owned();
        match Model::from_xml_str(&xml) {
            Err(_) => Outcome::Refused,
            Ok(model) => {
                // A model that compiles must also step, or fail as a value.
                let Ok(mut data) = Data::new(Arc::new(model)) else {
                    return Outcome::Refused;
                };
                for _ in 0..20 {
                    if data.step().is_err() {
                        return Outcome::Refused;
                    }
                }
                Outcome::Accepted
            }
        }
    });
    assert!(
        !Path::new("MUJOCO_LOG.TXT").exists(),
        "MuJoCo wrote its log into the working directory"
    );
}

/// A two-shard maze dataset, built once per test binary.
fn dataset() -> &'static (tempfile::TempDir, Dataset) {
    static BUILT: std::sync::OnceLock<(tempfile::TempDir, Dataset)> = std::sync::OnceLock::new();
    BUILT.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let source = MazeSource::new(MazeDataConfig {
            seed: 5,
            transitions: 1_500,
            ..MazeDataConfig::default()
        })
        .unwrap();
        let target = Target {
            transitions: Some(1_500),
            episodes: None,
            shard_size: 2,
            max_indices: 1_000,
        };
        generate(dir.path(), &source, target).unwrap();
        let data = Dataset::load(dir.path()).unwrap();
        assert!(data.manifest.shards.len() >= 2);
        (dir, data)
    })
}

#[test]
fn mcap_reader() {
    let (dir, data) = dataset();
    let shard = dir.path().join(&data.manifest.shards[0].file);
    let base = std::fs::read(&shard).unwrap();
    let original = read_episodes(&shard).unwrap();
    let work = tempfile::tempdir().unwrap();
    let path = work.path().join("shard.mcap");
    fuzz("mcap", 1500, |rng| {
        std::fs::write(&path, mutate_bytes(rng, &base)).unwrap();
        match read_episodes(&path) {
            Err(_) => Outcome::Refused,
            Ok(read) => {
                let n = read.episodes.len();
                if n > original.episodes.len() || read.episodes[..] != original.episodes[..n] {
                    return Outcome::Silent(format!(
                        "{n} episodes read back, not the written ones"
                    ));
                }
                if n < original.episodes.len() && read.damage.is_none() {
                    return Outcome::Silent("episodes lost without a damage report".into());
                }
                if read.damage.is_some() {
                    // Damage is reported: the metadata read before it may be damaged too.
                    Outcome::Refused
                } else if read.layout != original.layout || read.dataset != original.dataset {
                    Outcome::Silent("the layout or dataset metadata changed".into())
                } else {
                    Outcome::Accepted
                }
            }
        }
    });
}

#[test]
fn dataset_manifest() {
    let (dir, data) = dataset();
    let base = std::fs::read_to_string(dir.path().join("manifest.json")).unwrap();
    let work = tempfile::tempdir().unwrap();
    for shard in &data.manifest.shards {
        std::fs::copy(dir.path().join(&shard.file), work.path().join(&shard.file)).unwrap();
    }
    let manifest = work.path().join("manifest.json");
    fuzz("manifest", 1000, |rng| {
        let text = if rng.random_bool(0.5) {
            String::from_utf8_lossy(&mutate_bytes(rng, base.as_bytes())).into_owned()
        } else {
            let mut tree: Value = serde_json::from_str(&base).unwrap();
            mutate_tree(rng, &mut tree);
            serde_json::to_string_pretty(&tree).unwrap()
        };
        std::fs::write(&manifest, text).unwrap();
        match Dataset::load(work.path()) {
            Err(_) => Outcome::Refused,
            Ok(read) => {
                if read.episodes != data.episodes {
                    Outcome::Silent(format!(
                        "{} episodes loaded, not the {} written",
                        read.episodes.len(),
                        data.episodes.len()
                    ))
                } else if read.manifest.layout != data.manifest.layout
                    || read.manifest.env != data.manifest.env
                    || read.manifest.generator != data.manifest.generator
                    || read.manifest.config != data.manifest.config
                {
                    Outcome::Silent(format!(
                        "layout {:?}, env {:?}, generator {:?}, config {} accepted",
                        read.manifest.layout,
                        read.manifest.env,
                        read.manifest.generator,
                        read.manifest.config
                    ))
                } else {
                    Outcome::Accepted
                }
            }
        }
    });
}

#[test]
fn presets() {
    let dir = PathBuf::from("presets");
    let mut bases: Vec<(PathBuf, String)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            (p, text)
        })
        .collect();
    bases.sort();
    for (path, text) in &bases {
        assert!(
            Preset::parse(text, path).is_ok(),
            "{} parses",
            path.display()
        );
    }
    fuzz("preset", 1000, |rng| {
        let (path, text) = &bases[rng.random_range(0..bases.len())];
        let (mutated, edit) = mutate_toml(rng, text);
        let parsed = Preset::parse(&mutated, path);
        if let Ok(preset) = &parsed {
            // What is accepted round-trips through the preset's own writer.
            let again = preset.to_toml().expect("an accepted preset writes");
            let back = Preset::parse(&again, path).expect("a written preset parses");
            assert_eq!(back.to_toml().unwrap(), again, "round trip");
        }
        judge_config(parsed, edit, bad_preset_value)
    });
}

#[test]
fn kitchen_data_config() {
    let base = toml::to_string(&KitchenDataConfig::default()).unwrap();
    let path = Path::new("kitchen-data.toml");
    assert!(KitchenDataConfig::parse(&base, path).is_ok());
    fuzz("kitchen-config", 500, |rng| {
        let (mutated, edit) = mutate_toml(rng, &base);
        judge_config(
            KitchenDataConfig::parse(&mutated, path),
            edit,
            bad_kitchen_value,
        )
    });
}

#[test]
fn the_mutators_produce_known_bad_edits_and_the_judge_calls_them_silent() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut tree = serde_json::json!({"a": {"b": 1}});
    let kinds: Vec<TreeEdit> = (0..50)
        .map(|_| mutate_tree(&mut rng, &mut tree.clone()))
        .collect();
    assert!(kinds.iter().any(|k| matches!(k, TreeEdit::UnknownKey(_))));
    assert!(kinds.iter().any(|k| matches!(k, TreeEdit::WrongType(_))));
    let accepted: Result<(), String> = Ok(());
    assert!(matches!(
        judge_config(accepted, TreeEdit::UnknownKey("a".into()), bad_preset_value),
        Outcome::Silent(_)
    ));
    tree["a"]["b"] = Value::from(2);
    let mut counts = BTreeMap::new();
    for _ in 0..200 {
        let m = mutate_bytes(&mut rng, b"<mujoco/>");
        *counts.entry(m == b"<mujoco/>").or_insert(0) += 1;
    }
    assert!(counts.get(&false).copied().unwrap_or(0) > 150, "{counts:?}");
}
