//! The crate's layering, checked on its source: each top-level module imports only the modules
//! listed before it in `src/lib.rs`'s layer order, so a lower floor never reaches an upper one.

use std::fs;
use std::path::{Path, PathBuf};

/// Bottom to top, as `src/lib.rs` documents it.
const LAYERS: &[&str] = &[
    "malloc",
    "numerics",
    "startup",
    "files",
    "config",
    "table",
    "rng",
    "mujoco",
    "env",
    "planner",
    "data",
    "plot",
    "video",
    "nn",
    "resumable",
    "skill",
    "rl",
    "rollout",
    "meta",
    "baselines",
    "experiment",
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The source files of one top-level module: `src/<m>.rs` or everything under `src/<m>/`.
fn module_files(module: &str) -> Vec<PathBuf> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    let dir = src.join(module);
    if dir.is_dir() {
        rust_files(&dir, &mut files);
    }
    let file = src.join(format!("{module}.rs"));
    if file.is_file() {
        files.push(file);
    }
    files
}

/// The top-level modules a source text names as `crate::<m>`.
fn crate_references(text: &str) -> Vec<&'static str> {
    LAYERS
        .iter()
        .copied()
        .filter(|m| {
            let needle = format!("crate::{m}");
            text.match_indices(&needle).any(|(i, _)| {
                let next = text[i + needle.len()..].chars().next();
                !next.is_some_and(|c| c.is_alphanumeric() || c == '_')
            })
        })
        .collect()
}

#[test]
fn every_module_imports_only_the_layers_below_it() {
    let mut upward = Vec::new();
    for (level, module) in LAYERS.iter().enumerate() {
        let files = module_files(module);
        assert!(!files.is_empty(), "no source for layer `{module}`");
        for file in files {
            let text = fs::read_to_string(&file).unwrap();
            for used in crate_references(&text) {
                let used_level = LAYERS.iter().position(|m| *m == used).unwrap();
                if used_level > level {
                    upward.push(format!("{} imports `{used}`", file.display()));
                }
            }
        }
    }
    assert!(upward.is_empty(), "upward imports:\n{}", upward.join("\n"));
}

#[test]
fn the_layer_list_names_every_module_of_the_crate() {
    let lib = fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).unwrap();
    let declared: Vec<&str> = lib
        .lines()
        .filter_map(|l| l.strip_prefix("pub mod "))
        .map(|l| l.trim_end_matches(';'))
        .collect();
    let mut sorted_layers: Vec<&str> = LAYERS.to_vec();
    sorted_layers.sort_unstable();
    let mut sorted_declared = declared.clone();
    sorted_declared.sort_unstable();
    assert_eq!(sorted_declared, sorted_layers);
    for module in LAYERS {
        assert!(
            lib.contains(&format!("`{module}`")),
            "src/lib.rs's layer doc omits `{module}`"
        );
    }
}

#[test]
fn the_checker_sees_an_upward_import() {
    assert_eq!(
        crate_references("use crate::experiment::plot::Series;"),
        ["experiment"]
    );
    assert_eq!(
        crate_references("crate::rl::sac and crate::rollout"),
        ["rl", "rollout"]
    );
    assert!(crate_references("crate::rngs").is_empty());
}

#[test]
fn no_error_in_the_library_is_a_bare_string() {
    let mut stringly = Vec::new();
    for module in LAYERS {
        for file in module_files(module) {
            let text = fs::read_to_string(&file).unwrap();
            for (n, line) in text.lines().enumerate() {
                if is_string_result(line) {
                    stringly.push(format!("{}:{}: {}", file.display(), n + 1, line.trim()));
                }
            }
        }
    }
    assert!(
        stringly.is_empty(),
        "errors as strings:\n{}",
        stringly.join("\n")
    );
}

/// A `Result` whose error type is `String` (maps of strings, as in `BTreeMap<String, String>`,
/// are fine).
fn is_string_result(line: &str) -> bool {
    line.match_indices("Result<").any(|(i, _)| {
        let mut depth = 0;
        let rest = &line[i + "Result<".len()..];
        for (j, c) in rest.char_indices() {
            match c {
                '<' | '(' => depth += 1,
                '>' | ')' if depth > 0 => depth -= 1,
                '>' => return false,
                ',' if depth == 0 => {
                    return rest[j + 1..].trim_start().starts_with("String>");
                }
                _ => {}
            }
        }
        false
    })
}

#[test]
fn the_string_checker_tells_a_string_error_from_a_map_of_strings() {
    assert!(is_string_result("fn f() -> Result<(), String> {"));
    assert!(is_string_result(
        "fn f() -> Result<Option<Episode>, String>;"
    ));
    assert!(!is_string_result(
        "-> Result<BTreeMap<String, String>, CheckpointError>"
    ));
    assert!(!is_string_result("-> Result<(String, u8), MetaError>"));
}

#[test]
fn no_source_file_is_over_500_lines() {
    // Small modules that each own one idea: a file past this is two ideas.
    let mut files = Vec::new();
    rust_files(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("src"),
        &mut files,
    );
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let n = fs::read_to_string(f).unwrap().lines().count();
            (n > 500).then(|| format!("{} ({n} lines)", f.display()))
        })
        .collect();
    assert!(long.is_empty(), "files over 500 lines: {long:?}");
}
