//! The pipeline's data stage honours `data_threads` (what `simpl run --threads` sets) and the
//! dataset does not depend on it.

use std::collections::BTreeMap;
use std::path::Path;

use simpl::experiment::Preset;
use simpl::experiment::pipeline::run_pipeline;
use tch::Device;

fn data_preset(threads: usize) -> Preset {
    let text = format!(
        "name = \"data-only\"\nstages = [\"data\"]\ndata_threads = {threads}\n\n[data]\nseed = 4\ntransitions = 6000\n"
    );
    Preset::parse(&text, Path::new("data-only.toml")).unwrap()
}

/// Every file of a dataset directory and its bytes.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect()
}

#[test]
fn the_data_stage_gives_the_same_dataset_on_one_thread_and_on_two() {
    let preset = data_preset(1);
    assert_eq!(preset.data_threads, 1);
    assert_eq!(data_preset(0).data_threads, 0);
    let mut datasets = Vec::new();
    for threads in [1, 2] {
        let tmp = tempfile::tempdir().unwrap();
        // The dataset goes to `datasets/generated/` under the working directory.
        std::env::set_current_dir(tmp.path()).unwrap();
        run_pipeline(&data_preset(threads), &tmp.path().join("runs"), Device::Cpu).unwrap();
        let generated = tmp.path().join("datasets/generated");
        let dirs: Vec<_> = std::fs::read_dir(&generated)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_dir())
            .collect();
        assert_eq!(dirs.len(), 1, "one dataset in {}", generated.display());
        let mut shards = files(&dirs[0]);
        // The manifest and stats may record timings; the shards are the data.
        shards.retain(|name, _| name.ends_with(".mcap"));
        assert!(!shards.is_empty());
        datasets.push(shards);
        std::env::set_current_dir("/").unwrap();
    }
    assert_eq!(datasets[0], datasets[1]);
}

#[test]
fn a_preset_without_data_threads_uses_every_core() {
    let text = "name = \"x\"\nstages = [\"data\"]\n";
    assert_eq!(
        Preset::parse(text, Path::new("x.toml"))
            .unwrap()
            .data_threads,
        0
    );
}
