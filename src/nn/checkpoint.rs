//! Weights as safetensors files with a config header (the safetensors `__metadata__` map).
//!
//! Loading checks the file against the network: a missing, unexpected or mis-shaped tensor is
//! an error that names the tensor (and both shapes), never a silent partial load.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

/// Why a safetensors weight file could not be saved or loaded into a network.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read, written or renamed into place.
    #[error("cannot access {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The bytes are not a valid safetensors file (or the tensors could not be serialised).
    #[error("{path} is not a valid safetensors file: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// The safetensors error.
        message: String,
    },
    #[error(
        "{path}: tensor {tensor} has shape {file:?} in the file but {network:?} in the network"
    )]
    /// A tensor's shape in the file differs from the network's.
    Shape {
        /// The file.
        path: PathBuf,
        /// The tensor's name.
        tensor: String,
        /// Its shape in the file.
        file: Vec<i64>,
        /// Its shape in the network.
        network: Vec<i64>,
    },
    /// A tensor of the network is not in the file.
    #[error("{path}: the network's tensor {tensor} is missing from the file")]
    Missing {
        /// The file.
        path: PathBuf,
        /// The missing tensor's name.
        tensor: String,
    },
    /// The file holds a tensor the network has no variable for.
    #[error("{path}: tensor {tensor} in the file has no place in the network")]
    Unexpected {
        /// The file.
        path: PathBuf,
        /// The extra tensor's name.
        tensor: String,
    },
    /// The contents do not hash to the checksum stored in the file.
    #[error(
        "{path} failed its checksum: stored SHA-256 {stored}, but the contents hash to {found} (the file was changed or damaged after it was written)"
    )]
    Checksum {
        /// The file.
        path: PathBuf,
        /// The SHA-256 stored in the file.
        stored: String,
        /// The SHA-256 of its contents.
        found: String,
    },
    /// A tensor is stored in a dtype other than F32 or F64.
    #[error("{path}: tensor {tensor} has dtype {dtype}, expected F32 or F64")]
    Dtype {
        /// The file.
        path: PathBuf,
        /// The tensor's name.
        tensor: String,
        /// Its dtype as safetensors names it.
        dtype: String,
    },
}

/// A learning state (weights, optimiser moments, buffers, coefficients) that does not fit
/// the object restoring it; the caller adds the checkpoint's path.
#[derive(Debug, thiserror::Error)]
pub enum StateError {
    /// No tensor or metadata entry of this key in the checkpoint.
    #[error("no `{0}` in the checkpoint")]
    Missing(String),
    /// A tensor's shape in the checkpoint differs from the object's.
    #[error("`{key}` has shape {stored:?} in the checkpoint but {expected:?} here")]
    Shape {
        /// The tensor's key.
        key: String,
        /// Its shape in the checkpoint.
        stored: Vec<i64>,
        /// The shape the object needs.
        expected: Vec<i64>,
    },
    /// libtorch could not convert or copy the tensor.
    #[error("`{key}`: {source}")]
    Tensor {
        /// The tensor's key.
        key: String,
        /// libtorch's error.
        #[source]
        source: tch::TchError,
    },
    /// A metadata value is not the JSON the object expects.
    #[error("`{key}` does not parse: {source}")]
    Json {
        /// The metadata key.
        key: String,
        /// The JSON error.
        #[source]
        source: serde_json::Error,
    },
    /// The entries parse but contradict each other (e.g. a replay buffer's arrays and its episode
    /// lengths).
    #[error("`{key}`: {problem}")]
    Inconsistent {
        /// The key at fault.
        key: String,
        /// What is inconsistent.
        problem: String,
    },
}

impl StateError {
    /// The tensor `key` of `tensors`, or the error naming it.
    pub fn get<'t>(tensors: &'t BTreeMap<String, Tensor>, key: &str) -> Result<&'t Tensor, Self> {
        tensors
            .get(key)
            .ok_or_else(|| StateError::Missing(key.to_string()))
    }

    /// The metadata value `key`, parsed as JSON.
    pub fn json<T: serde::de::DeserializeOwned>(
        meta: &BTreeMap<String, String>,
        key: &str,
    ) -> Result<T, Self> {
        let text = meta
            .get(key)
            .ok_or_else(|| StateError::Missing(key.to_string()))?;
        serde_json::from_str(text).map_err(|source| StateError::Json {
            key: key.to_string(),
            source,
        })
    }
}

/// Copies the tensors named `<prefix>/<variable>` into the store's variables; every variable
/// must be present with its shape.
pub fn load_prefixed(
    vs: &VarStore,
    t: &BTreeMap<String, Tensor>,
    prefix: &str,
) -> Result<(), StateError> {
    for (name, mut var) in vs.variables() {
        let key = format!("{prefix}/{name}");
        let v = StateError::get(t, &key)?;
        if v.size() != var.size() {
            return Err(StateError::Shape {
                key,
                stored: v.size(),
                expected: var.size(),
            });
        }
        tch::no_grad(|| var.copy_(&v.to_kind(var.kind()).to_device(var.device())));
    }
    Ok(())
}

fn bytes_of(t: &Tensor) -> (Dtype, Vec<u8>) {
    let t = t.to_device(Device::Cpu).contiguous();
    match t.kind() {
        Kind::Double => (
            Dtype::F64,
            Vec::<f64>::try_from(t.flatten(0, -1))
                .expect("f64 tensor")
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect(),
        ),
        _ => (
            Dtype::F32,
            Vec::<f32>::try_from(t.to_kind(Kind::Float).flatten(0, -1))
                .expect("f32 tensor")
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect(),
        ),
    }
}

/// Writes named tensors and a metadata map.
pub fn save_tensors(
    path: &Path,
    tensors: &[(String, Tensor)],
    metadata: &BTreeMap<String, String>,
) -> Result<(), CheckpointError> {
    let owned: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = tensors
        .iter()
        .map(|(name, t)| {
            let (dtype, bytes) = bytes_of(t);
            (
                name.clone(),
                dtype,
                t.size().iter().map(|&d| d as usize).collect(),
                bytes,
            )
        })
        .collect();
    let views: Vec<(String, TensorView)> = owned
        .iter()
        .map(|(n, d, s, b)| {
            (
                n.clone(),
                TensorView::new(*d, s.clone(), b).expect("consistent view"),
            )
        })
        .collect();
    let meta: HashMap<String, String> = metadata
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    let bytes = safetensors::tensor::serialize(views, &Some(meta)).map_err(|e| {
        CheckpointError::Format {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    })?;
    let bytes = with_sorted_header_and_checksum(bytes);
    // Temporary file then rename: a kill mid-write never leaves a torn checkpoint.
    let tmp = path.with_extension("safetensors.tmp");
    std::fs::write(&tmp, bytes).map_err(|source| CheckpointError::Io {
        path: tmp.clone(),
        source,
    })?;
    std::fs::rename(&tmp, path).map_err(|source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The metadata key holding the file's SHA-256 (hex) over its header without this key and its
/// data section: a flipped byte anywhere is caught at load, and equal artefacts have equal sums.
pub const CHECKSUM_KEY: &str = "simpl.sha256";

fn sorted(v: serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(map) => {
            let entries: BTreeMap<String, serde_json::Value> =
                map.into_iter().map(|(k, v)| (k, sorted(v))).collect();
            serde_json::Value::Object(entries.into_iter().collect())
        }
        other => other,
    }
}

/// SHA-256 of the sorted header (without the checksum) followed by the data section.
/// An empty metadata map counts as none, so a file whose only metadata is the checksum hashes
/// the same at save and at load.
fn checksum(header: &serde_json::Value, data: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    let mut header = header.clone();
    if let Some(object) = header.as_object_mut()
        && object
            .get("__metadata__")
            .and_then(|m| m.as_object())
            .is_some_and(|m| m.is_empty())
    {
        object.remove("__metadata__");
    }
    let mut h = Sha256::new();
    h.update(serde_json::to_vec(&header).expect("JSON serialises"));
    h.update(data);
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// The same file with its JSON header's keys in sorted order (safetensors writes them in a
/// hash map's random order), so identical runs write byte-identical files, and with the
/// checksum added to its metadata.
fn with_sorted_header_and_checksum(bytes: Vec<u8>) -> Vec<u8> {
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    let header: serde_json::Value =
        serde_json::from_slice(&bytes[8..8 + n]).expect("safetensors writes a JSON header");
    let mut header = sorted(header);
    let data = &bytes[8 + n..];
    let sum = checksum(&header, data);
    let object = header.as_object_mut().expect("the header is an object");
    let meta = object
        .entry("__metadata__")
        .or_insert_with(|| serde_json::Value::Object(Default::default()));
    meta.as_object_mut()
        .expect("metadata is an object")
        .insert(CHECKSUM_KEY.to_string(), serde_json::Value::String(sum));
    let mut json = serde_json::to_vec(&sorted(header)).expect("JSON serialises");
    // The data section stays 8-byte aligned, as safetensors pads it.
    json.resize(json.len().next_multiple_of(8), b' ');
    let mut out = Vec::with_capacity(8 + json.len() + data.len());
    out.extend_from_slice(&(json.len() as u64).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(data);
    out
}

/// Checks the stored checksum of a file's bytes (files written before checksums have none and
/// pass); the header was validated by `SafeTensors::read_metadata` before.
fn verify_checksum(path: &Path, bytes: &[u8]) -> Result<(), CheckpointError> {
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("checked length")) as usize;
    let mut header: serde_json::Value =
        serde_json::from_slice(&bytes[8..8 + n]).map_err(|e| CheckpointError::Format {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    let stored = header
        .get_mut("__metadata__")
        .and_then(|m| m.as_object_mut())
        .and_then(|m| m.remove(CHECKSUM_KEY));
    let Some(stored) = stored else {
        // A file from before checksums has none; a value that looks like one under another
        // key is our checksum with its key damaged.
        let meta = header.get("__metadata__").and_then(|m| m.as_object());
        let orphan = meta.and_then(|m| {
            m.iter().find(|(_, v)| {
                v.as_str()
                    .is_some_and(|s| s.len() == 64 && s.bytes().all(|b| b.is_ascii_hexdigit()))
            })
        });
        if let Some((key, value)) = orphan {
            return Err(CheckpointError::Checksum {
                path: path.to_path_buf(),
                stored: format!(
                    "{} (under the damaged key {key:?})",
                    value.as_str().unwrap_or("")
                ),
                found: String::from("nothing: the checksum key itself is damaged"),
            });
        }
        return Ok(());
    };
    let stored = stored.as_str().unwrap_or_default().to_string();
    let found = checksum(&sorted(header), &bytes[8 + n..]);
    if found == stored {
        Ok(())
    } else {
        Err(CheckpointError::Checksum {
            path: path.to_path_buf(),
            stored,
            found,
        })
    }
}

/// A checkpoint's metadata: string keys to string (often JSON) values.
pub type Metadata = BTreeMap<String, String>;

/// Named tensors and the metadata map of a checkpoint file.
pub type Loaded = (BTreeMap<String, Tensor>, Metadata);

/// Reads every tensor (on the CPU) and the metadata map.
pub fn load_tensors(path: &Path) -> Result<Loaded, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let format = |e: safetensors::SafeTensorError| CheckpointError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let (_, meta) = SafeTensors::read_metadata(&bytes).map_err(format)?;
    verify_checksum(path, &bytes)?;
    let metadata: BTreeMap<String, String> = meta
        .metadata()
        .clone()
        .unwrap_or_default()
        .into_iter()
        .filter(|(k, _)| k != CHECKSUM_KEY)
        .collect();
    let st = SafeTensors::deserialize(&bytes).map_err(format)?;
    let mut tensors = BTreeMap::new();
    for (name, view) in st.tensors() {
        let kind = match view.dtype() {
            Dtype::F32 => Kind::Float,
            Dtype::F64 => Kind::Double,
            other => {
                return Err(CheckpointError::Dtype {
                    path: path.to_path_buf(),
                    tensor: name,
                    dtype: format!("{other:?}"),
                });
            }
        };
        let shape: Vec<i64> = view.shape().iter().map(|&d| d as i64).collect();
        tensors.insert(name, Tensor::from_data_size(view.data(), &shape, kind));
    }
    Ok((tensors, metadata))
}

/// Saves every variable of a store (trainable weights and BatchNorm statistics).
pub fn save_var_store(
    vs: &VarStore,
    path: &Path,
    metadata: &BTreeMap<String, String>,
) -> Result<(), CheckpointError> {
    let mut named: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
    named.sort_by(|a, b| a.0.cmp(&b.0));
    save_tensors(path, &named, metadata)
}

/// Copies `tensors` into the store's variables, checking names and shapes both ways.
pub fn load_into_var_store(
    vs: &VarStore,
    tensors: &BTreeMap<String, Tensor>,
    path: &Path,
) -> Result<(), CheckpointError> {
    let vars = vs.variables();
    let mut names: Vec<&String> = vars.keys().collect();
    names.sort();
    for name in &names {
        let var = &vars[*name];
        let Some(t) = tensors.get(*name) else {
            return Err(CheckpointError::Missing {
                path: path.to_path_buf(),
                tensor: (*name).clone(),
            });
        };
        if t.size() != var.size() {
            return Err(CheckpointError::Shape {
                path: path.to_path_buf(),
                tensor: (*name).clone(),
                file: t.size(),
                network: var.size(),
            });
        }
    }
    if let Some(extra) = tensors.keys().find(|k| !vars.contains_key(*k)) {
        return Err(CheckpointError::Unexpected {
            path: path.to_path_buf(),
            tensor: extra.clone(),
        });
    }
    tch::no_grad(|| {
        for name in names {
            let mut var = vars[name].shallow_clone();
            var.copy_(&tensors[name].to_kind(var.kind()).to_device(var.device()));
        }
    });
    Ok(())
}

/// Loads a file saved by `save_var_store`, returning its metadata.
pub fn load_var_store(vs: &VarStore, path: &Path) -> Result<Metadata, CheckpointError> {
    let (tensors, metadata) = load_tensors(path)?;
    load_into_var_store(vs, &tensors, path)?;
    Ok(metadata)
}

/// Serde for an `f64` that may be NaN ("not measured this epoch"): JSON has no NaN, so it is
/// written as `null` and read back as NaN; a field missing from an older checkpoint reads as
/// NaN too (`#[serde(default = "nan_as_null::nan", with = "nan_as_null")]`).
pub mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    /// The default for a missing field: NaN.
    pub fn nan() -> f64 {
        f64::NAN
    }

    /// Writes NaN as `null`, any other value as a number.
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_nan() {
            s.serialize_none()
        } else {
            s.serialize_f64(*v)
        }
    }

    /// Reads `null` (or a missing value) as NaN.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}
