//! D4RL-style export: one `.npz` with `observations`, `actions`, `rewards`, `terminals`,
//! `timeouts` (and `infos/qpos`, `infos/qvel`) concatenated over episodes, as D4RL's HDF5
//! files lay them out, readable with `numpy.load`.

use std::io::Write;
use std::path::{Path, PathBuf};

use zip::write::SimpleFileOptions;

use super::dataset::Dataset;

/// The `.npz` file could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {message}")]
pub struct ExportError {
    /// The output file.
    pub path: PathBuf,
    /// What failed.
    pub message: String,
}

/// An array for a `.npy` entry: dtype descriptor, shape and little-endian bytes.
struct Npy {
    descr: &'static str,
    shape: Vec<usize>,
    bytes: Vec<u8>,
}

impl Npy {
    fn f32(shape: Vec<usize>, values: impl Iterator<Item = f64>) -> Self {
        Npy {
            descr: "<f4",
            shape,
            bytes: values.flat_map(|v| (v as f32).to_le_bytes()).collect(),
        }
    }
    fn f64(shape: Vec<usize>, values: impl Iterator<Item = f64>) -> Self {
        Npy {
            descr: "<f8",
            shape,
            bytes: values.flat_map(|v| v.to_le_bytes()).collect(),
        }
    }
    fn bool(values: impl Iterator<Item = bool>) -> Self {
        let bytes: Vec<u8> = values.map(u8::from).collect();
        Npy {
            descr: "|b1",
            shape: vec![bytes.len()],
            bytes,
        }
    }

    /// NPY format 1.0: magic, header length, a Python-literal header padded to 64 bytes.
    fn encode(&self) -> Vec<u8> {
        let shape = match self.shape.as_slice() {
            [n] => format!("({n},)"),
            dims => format!(
                "({})",
                dims.iter()
                    .map(|d| d.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        };
        let mut header = format!(
            "{{'descr': '{}', 'fortran_order': False, 'shape': {shape}, }}",
            self.descr
        );
        let unpadded = 10 + header.len() + 1;
        header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(&self.bytes);
        out
    }
}

/// Writes the dataset as a D4RL-style `.npz`.
pub fn export_npz(dataset: &Dataset, path: &Path) -> Result<(), ExportError> {
    let err = |e: &dyn std::fmt::Display| ExportError {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let l = dataset.manifest.layout;
    let n = dataset.transitions();
    let eps = &dataset.episodes;
    let arrays = [
        (
            "observations",
            Npy::f32(
                vec![n, l.obs_dim],
                eps.iter().flat_map(|e| e.obs.iter().copied()),
            ),
        ),
        (
            "actions",
            Npy::f32(
                vec![n, l.action_dim],
                eps.iter().flat_map(|e| e.actions.iter().copied()),
            ),
        ),
        (
            "rewards",
            Npy::f32(vec![n], eps.iter().flat_map(|e| e.rewards.iter().copied())),
        ),
        (
            "terminals",
            Npy::bool(eps.iter().flat_map(|e| e.terminals.iter().copied())),
        ),
        (
            "timeouts",
            Npy::bool(eps.iter().flat_map(|e| e.timeouts.iter().copied())),
        ),
        (
            "infos/qpos",
            Npy::f64(
                vec![n, l.nq],
                eps.iter().flat_map(|e| e.qpos.iter().copied()),
            ),
        ),
        (
            "infos/qvel",
            Npy::f64(
                vec![n, l.nv],
                eps.iter().flat_map(|e| e.qvel.iter().copied()),
            ),
        ),
    ];
    // A temporary file renamed over `path` at the end: a kill or a full disk leaves the
    // previous export as it was.
    let mut tmp_name = path.as_os_str().to_owned();
    tmp_name.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp_name);
    let file = std::fs::File::create(&tmp).map_err(|e| err(&e))?;
    let mut zip = zip::ZipWriter::new(std::io::BufWriter::new(file));
    let options = SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(true);
    let written = (|| -> Result<(), ExportError> {
        for (name, array) in arrays {
            zip.start_file(format!("{name}.npy"), options)
                .map_err(|e| err(&e))?;
            zip.write_all(&array.encode()).map_err(|e| err(&e))?;
        }
        let file = zip.finish().map_err(|e| err(&e))?;
        file.into_inner()
            .map_err(|e| err(e.error()))?
            .sync_all()
            .map_err(|e| err(&e))
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        err(&e)
    })
}
