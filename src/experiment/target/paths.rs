//! The maze agent's paths on chosen target episodes, for the paper's qualitative figure
//! (trajectories on one target task at episodes 0, 20 and 100 for each method): episodes 0,
//! 20, 100 and the run's last are kept in `paths.csv` beside the run's `metrics.csv` (episode,
//! x, y in qpos coordinates, one row per state the learner saw). The file is rewritten whole at
//! every recorded episode, keeping the earlier episodes only, so a run killed and resumed writes
//! the same file as one run through.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::rollout::HlEpisode;

/// The file in a target run's directory.
pub const PATHS_FILE: &str = "paths.csv";

/// Why `paths.csv` cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum PathsError {
    /// The file cannot be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A line is not `episode,x,y`.
    #[error("{path}, line {line}: not `episode,x,y`")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// The line number (1 = the header).
        line: usize,
    },
}

/// Whether episode `episode` of a run of `episodes` is one whose path is kept.
pub fn recorded(episode: usize, episodes: usize) -> bool {
    matches!(episode, 0 | 20 | 100) || episode + 1 == episodes
}

/// The (x, y) of every state of the episode: each transition's start, then the last one's end.
pub fn path_of(ep: &HlEpisode) -> Vec<(f64, f64)> {
    let xy = |s: &[f32]| (f64::from(s[0]), f64::from(s[1]));
    let mut path: Vec<(f64, f64)> = ep.transitions.iter().map(|t| xy(&t.s)).collect();
    path.extend(ep.transitions.last().map(|t| xy(&t.s2)));
    path
}

/// Writes `path` as episode `episode`'s rows of `dir/paths.csv`, after the rows of the episodes
/// before it (any later ones are dropped: they will be recorded again), atomically.
pub fn record(dir: &Path, episode: usize, path: &[(f64, f64)]) -> Result<(), PathsError> {
    let mut kept = read_paths(dir)?;
    kept.retain(|e, _| *e < episode);
    kept.insert(episode, path.to_vec());
    let mut text = String::from("episode,x,y\n");
    for (e, points) in &kept {
        for (x, y) in points {
            writeln!(text, "{e},{x},{y}").expect("String write");
        }
    }
    let file = dir.join(PATHS_FILE);
    let tmp = dir.join(format!("{PATHS_FILE}.tmp"));
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| PathsError::Io { path, source }
    };
    std::fs::write(&tmp, text).map_err(io(&tmp))?;
    std::fs::rename(&tmp, &file).map_err(io(&file))
}

/// The recorded paths of the run in `dir` by episode (none if it has no `paths.csv`).
pub fn read_paths(dir: &Path) -> Result<BTreeMap<usize, Vec<(f64, f64)>>, PathsError> {
    let file = dir.join(PATHS_FILE);
    let text = match std::fs::read_to_string(&file) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(BTreeMap::new()),
        Err(source) => return Err(PathsError::Io { path: file, source }),
    };
    let mut paths: BTreeMap<usize, Vec<(f64, f64)>> = BTreeMap::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let malformed = || PathsError::Malformed {
            path: file.clone(),
            line: i + 1,
        };
        let mut cells = line.split(',');
        let (Some(e), Some(x), Some(y), None) =
            (cells.next(), cells.next(), cells.next(), cells.next())
        else {
            return Err(malformed());
        };
        let e: usize = e.parse().map_err(|_| malformed())?;
        let (x, y): (f64, f64) = (
            x.parse().map_err(|_| malformed())?,
            y.parse().map_err(|_| malformed())?,
        );
        paths.entry(e).or_default().push((x, y));
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_recorded_episode_replaces_itself_and_what_came_after() {
        let dir = tempfile::tempdir().unwrap();
        assert!(read_paths(dir.path()).unwrap().is_empty());
        record(dir.path(), 0, &[(1.0, 2.0), (1.5, 2.5)]).unwrap();
        record(dir.path(), 20, &[(3.0, 4.0)]).unwrap();
        let once = std::fs::read(dir.path().join(PATHS_FILE)).unwrap();
        // A resumed run records episode 20 again, and the file is the same.
        record(dir.path(), 20, &[(3.0, 4.0)]).unwrap();
        assert_eq!(std::fs::read(dir.path().join(PATHS_FILE)).unwrap(), once);
        record(dir.path(), 10, &[(5.0, 6.0)]).unwrap();
        let paths = read_paths(dir.path()).unwrap();
        assert_eq!(paths.keys().copied().collect::<Vec<_>>(), [0, 10]);
        assert_eq!(paths[&0], [(1.0, 2.0), (1.5, 2.5)]);
        assert!(
            (
                recorded(0, 61),
                recorded(20, 61),
                recorded(60, 61),
                recorded(30, 61)
            ) == (true, true, true, false)
        );
        std::fs::write(dir.path().join(PATHS_FILE), "episode,x,y\n1,2\n").unwrap();
        let err = read_paths(dir.path()).unwrap_err().to_string();
        assert!(err.contains("line 2"), "{err}");
    }
}
