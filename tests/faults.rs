//! Fault tests through the CLI: an output path that is a file, a read-only output folder and a
//! full disk each end in a clear error (exit 1, never a panic's 101) that names the path, and
//! lose nothing already written. Read-only and full disks are small tmpfs mounts; where the test
//! cannot mount one (not root, no tmpfs) it says so and skips that case.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn simpl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_simpl"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("the simpl binary runs")
}

/// `simpl data maze --out dir --transitions n` (its output, to judge).
fn data_maze(dir: &Path, transitions: usize) -> Output {
    let n = transitions.to_string();
    simpl(&[
        "data",
        "maze",
        "--out",
        dir.to_str().unwrap(),
        "--transitions",
        &n,
    ])
}

/// A maze dataset that must build.
fn made_maze(dir: &Path, transitions: usize) {
    let out = data_maze(dir, transitions);
    assert!(out.status.success(), "{}", stderr(&out));
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A tmpfs mounted over a fresh folder, unmounted on drop.
struct Tmpfs {
    _dir: tempfile::TempDir,
    at: PathBuf,
}

impl Tmpfs {
    fn mount(options: &str) -> Option<Tmpfs> {
        let dir = tempfile::tempdir().unwrap();
        let at = dir.path().join("mnt");
        std::fs::create_dir(&at).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", options, "tmpfs"])
            .arg(&at)
            .output()
            .is_ok_and(|o| o.status.success());
        if !ok {
            eprintln!("skipped: cannot mount a tmpfs ({options}) here (needs root)");
            return None;
        }
        Some(Tmpfs { _dir: dir, at })
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.at).output();
    }
}

fn assert_clean_failure(out: &Output, path: &Path, words: &str) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(1), "exit status, stderr:\n{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains(&path.display().to_string()),
        "the error names {}:\n{err}",
        path.display()
    );
    assert!(
        err.to_lowercase().contains(&words.to_lowercase()),
        "the error says {words:?}:\n{err}"
    );
}

#[test]
fn an_output_path_that_is_a_file_is_a_clear_error_and_the_file_survives() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("taken");
    std::fs::write(&file, "keep me").unwrap();
    let out = data_maze(&file, 2000);
    assert_clean_failure(&out, &file, "is a file, not a folder");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
    // A folder below a file.
    let below = file.join("data");
    let out = data_maze(&below, 2000);
    assert_clean_failure(
        &out,
        &below,
        &format!("{} is a file, not a folder", file.display()),
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
}

#[test]
fn a_read_only_output_folder_is_a_clear_error() {
    let Some(ro) = Tmpfs::mount("ro,size=64k") else {
        return;
    };
    let out_dir = ro.at.join("maze");
    let out = data_maze(&out_dir, 2000);
    assert_clean_failure(&out, &out_dir, "read-only file system");
}

#[test]
fn a_full_disk_says_no_space_left_and_keeps_every_finished_shard() {
    let Some(small) = Tmpfs::mount("size=160k") else {
        return;
    };
    // Through the CLI: the error names the shard and says what is wrong.
    let out_dir = small.at.join("cli");
    let out = data_maze(&out_dir, 200_000);
    assert_clean_failure(&out, &out_dir, "no space left on device");
    std::fs::remove_dir_all(&out_dir).unwrap();
    // Through the library with one-episode shards, so that some finish before the disk fills.
    use simpl::data::maze::{MazeDataConfig, MazeSource};
    use simpl::data::{Manifest, Target, generate, read_episodes};
    let dir = small.at.join("lib");
    let source = MazeSource::new(MazeDataConfig {
        seed: 3,
        transitions: 200_000,
        ..MazeDataConfig::default()
    })
    .unwrap();
    let target = Target {
        transitions: Some(200_000),
        episodes: None,
        shard_size: 1,
        max_indices: 100_000,
    };
    let e = generate(&dir, &source, target).unwrap_err().to_string();
    assert!(e.contains("No space left on device"), "{e}");
    let manifest = Manifest::load(&dir).unwrap();
    assert!(!manifest.complete);
    assert!(!manifest.shards.is_empty(), "some shards finished first");
    for shard in &manifest.shards {
        let read = read_episodes(&dir.join(&shard.file)).unwrap();
        assert!(read.damage.is_none(), "{:?}", read.damage);
        assert_eq!(read.episodes.len(), shard.episodes);
    }
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.ends_with(".tmp"), "{name} left behind");
    }
}

#[test]
fn an_export_onto_a_full_disk_keeps_the_previous_export() {
    let Some(small) = Tmpfs::mount("size=1m") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("maze");
    made_maze(&data, 4000);
    let npz = small.at.join("maze.npz");
    let n = npz.to_str().unwrap();
    let out = simpl(&["data", "export", data.to_str().unwrap(), "--out", n]);
    assert!(out.status.success(), "{}", stderr(&out));
    let first = std::fs::read(&npz).unwrap();
    // Fill the disk, then export a bigger dataset over the first file.
    let filler = small.at.join("filler");
    let free = 1024 * 1024 - first.len() - 64 * 1024;
    std::fs::write(&filler, vec![0u8; free]).unwrap();
    let big = dir.path().join("big");
    made_maze(&big, 40_000);
    let out = simpl(&["data", "export", big.to_str().unwrap(), "--out", n]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out)
            .to_lowercase()
            .contains("no space left on device"),
        "{}",
        stderr(&out)
    );
    assert_eq!(
        std::fs::read(&npz).unwrap(),
        first,
        "the previous export is intact"
    );
}

#[test]
fn an_export_onto_a_folder_fails_and_leaves_no_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("maze");
    made_maze(&data, 2000);
    let folder = dir.path().join("taken.npz");
    std::fs::create_dir(&folder).unwrap();
    let out = simpl(&[
        "data",
        "export",
        data.to_str().unwrap(),
        "--out",
        folder.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(folder.is_dir());
    let left: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}
