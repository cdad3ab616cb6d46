//! File-system calls whose errors say what is in the way.

use std::io;
use std::path::Path;

/// `std::fs::create_dir_all`, except that a file standing where a folder is needed (the path
/// itself or one of its parents) is reported as such, not as the OS's bare "File exists".
pub fn create_dir_all(path: &Path) -> io::Result<()> {
    match std::fs::create_dir_all(path) {
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists || e.raw_os_error() == Some(20) => {
            let blocker = path
                .ancestors()
                .find(|p| p.exists() && !p.is_dir())
                .unwrap_or(path);
            Err(io::Error::new(
                e.kind(),
                format!("{} is a file, not a folder", blocker.display()),
            ))
        }
        other => other,
    }
}

/// Opens (creating it and its folder) the lock file `path` and takes an exclusive lock on it,
/// waiting for any other holder; the lock is released when the file is dropped (or its
/// process ends, however it ends).
pub fn lock_exclusive(path: &Path) -> io::Result<std::fs::File> {
    if let Some(parent) = path.parent() {
        create_dir_all(parent)?;
    }
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path)?;
    file.lock()?;
    Ok(file)
}

/// The sha256 of a file's bytes, lowercase hex, and its size.
pub fn sha256(path: &Path) -> io::Result<(String, u64)> {
    use sha2::{Digest, Sha256};
    let bytes = std::fs::read(path)?;
    let hex = Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    Ok((hex, bytes.len() as u64))
}
