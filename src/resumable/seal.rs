//! Sealed checkpoints: a finished run's checkpoint reduced to its metadata.
//!
//! A finished stage's checkpoint still holds everything it needs to go on (networks, optimiser
//! moments, replay and encoder buffers: 75 MB for kitchen meta-training, 20k transitions per
//! target run), although reading the finished run back needs only its rows, its
//! metadata and the artefacts it wrote beside the checkpoint. Sealing keeps the metadata (kind,
//! fingerprint, seed, rows and the stage's own entries) with no tensor, so a finished run moves
//! between machines in kilobytes (`simpl carry`). A sealed run reads back exactly as before; it
//! cannot be extended or resumed part-way, and says so.

use std::path::Path;

use super::{Restored, Resumable, ResumeError};
use crate::nn::checkpoint::{load_tensors, save_tensors};

/// The metadata key of a sealed checkpoint (value `true`).
pub const SEALED: &str = "sealed";

/// A checkpoint's size before and after sealing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sealing {
    /// Bytes before.
    pub before: u64,
    /// Bytes after.
    pub after: u64,
}

/// Rewrites the checkpoint at `path` without its tensors (but a one-byte marker) and marked
/// sealed (atomically: the old file stays whole until the new one is in place), if its rows
/// reach `length` (a run left short keeps its state: `None`). Sealing a sealed checkpoint
/// changes nothing.
pub fn seal_checkpoint(path: &Path, length: usize) -> Result<Option<Sealing>, ResumeError> {
    let size = |path: &Path| {
        std::fs::metadata(path)
            .map(|m| m.len())
            .map_err(|source| ResumeError::Io {
                path: path.to_path_buf(),
                source,
            })
    };
    let before = size(path)?;
    let (_, mut meta) = load_tensors(path)?;
    let rows = meta
        .get("rows")
        .and_then(|r| serde_json::from_str::<Vec<serde_json::Value>>(r).ok())
        .map_or(0, |r| r.len());
    if rows < length {
        return Ok(None);
    }
    if meta.get(SEALED).is_none_or(|v| v != "true") {
        meta.insert(SEALED.into(), "true".into());
        // One marker tensor: safetensors 0.3 writes a header it cannot parse for none.
        let marker = tch::Tensor::from_slice(&[1u8]);
        save_tensors(path, &[(SEALED.to_string(), marker)], &meta)?;
    }
    Ok(Some(Sealing {
        before,
        after: size(path)?,
    }))
}

impl<R> Restored<R> {
    /// Whether the checkpoint was sealed ([`seal_checkpoint`]): rows and metadata, no state.
    pub fn is_sealed(&self) -> bool {
        self.meta.get(SEALED).is_some_and(|v| v == "true")
    }
}

impl Resumable {
    /// The rows of a sealed checkpoint, if they reach `wanted` (episodes, epochs or steps as the
    /// stage counts its rows); a sealed run asked to go further is an error naming the file.
    pub fn sealed_rows<R>(
        &self,
        restored: Restored<R>,
        wanted: usize,
    ) -> Result<Vec<R>, ResumeError> {
        let rows = restored.rows.unwrap_or_default();
        if rows.len() < wanted {
            return Err(ResumeError::Sealed {
                path: self.checkpoint_path(),
                done: rows.len(),
                wanted,
            });
        }
        Ok(rows)
    }

    /// Checks that a sealed run's artefact is where the finished run wrote it: sealing dropped
    /// the state it was written from.
    pub fn sealed_artefact(&self, artefact: &Path) -> Result<(), ResumeError> {
        if artefact.is_file() {
            Ok(())
        } else {
            Err(ResumeError::SealedArtefact {
                path: self.checkpoint_path(),
                artefact: artefact.to_path_buf(),
            })
        }
    }
}
