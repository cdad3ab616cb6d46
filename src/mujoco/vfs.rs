//! MuJoCo's in-memory virtual file system, through which generated MJCF compiles without
//! touching the disk.

use std::ffi::CString;

use super::error::MujocoError;
use super::ffi;

/// Owns an `mjVFS` (several MiB, so it lives on the heap) and frees its files on drop.
pub(super) struct Vfs(pub(super) Box<ffi::mjVFS>);

impl Vfs {
    pub(super) fn new() -> Self {
        // SAFETY: mjVFS is plain data for which all-zero is a valid value; mj_defaultVFS
        // then initialises it as MuJoCo expects.
        let mut vfs: Box<ffi::mjVFS> = unsafe { Box::new_zeroed().assume_init() };
        unsafe { ffi::mj_defaultVFS(vfs.as_mut()) };
        Vfs(vfs)
    }

    pub(super) fn add(&mut self, name: &str, bytes: &[u8]) -> Result<(), MujocoError> {
        let cname = c_string(name, "VFS file name")?;
        let size = i32::try_from(bytes.len())
            .map_err(|_| MujocoError::Vfs(format!("{name} is larger than 2 GiB")))?;
        // SAFETY: vfs is initialised; cname is NUL-terminated.
        let status = unsafe { ffi::mj_makeEmptyFileVFS(self.0.as_mut(), cname.as_ptr(), size) };
        match status {
            0 => {}
            1 => return Err(MujocoError::Vfs(format!("no room for {name}: VFS is full"))),
            _ => return Err(MujocoError::Vfs(format!("{name} was added twice"))),
        }
        // SAFETY: the file was just created, so the lookup succeeds and its buffer has
        // exactly `size` bytes.
        unsafe {
            let index = ffi::mj_findFileVFS(self.0.as_ref(), cname.as_ptr());
            let dest = self.0.filedata[index as usize] as *mut u8;
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), dest, bytes.len());
        }
        Ok(())
    }
}

impl Drop for Vfs {
    fn drop(&mut self) {
        // SAFETY: frees the buffers mj_makeEmptyFileVFS allocated.
        unsafe { ffi::mj_deleteVFS(self.0.as_mut()) }
    }
}

/// `text` as a C string; a NUL byte inside it is a `Vfs` error naming `what`.
pub(super) fn c_string(text: &str, what: &str) -> Result<CString, MujocoError> {
    CString::new(text).map_err(|_| MujocoError::Vfs(format!("{what} {text:?} contains a NUL byte")))
}
