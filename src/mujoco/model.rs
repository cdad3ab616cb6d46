//! A compiled MuJoCo model: loaded once, shared read-only by every worker.

use std::ffi::{CStr, CString};
use std::os::raw::c_char;
use std::path::Path;
use std::ptr::NonNull;

use super::error::{MujocoError, guarded};
use super::ffi;

/// The kinds of named element the harness looks up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjKind {
    Body,
    Joint,
    Geom,
    Site,
    Actuator,
    Sensor,
    Equality,
    Key,
}

impl ObjKind {
    fn raw(self) -> ffi::mjtObj {
        match self {
            ObjKind::Body => ffi::mjOBJ_BODY,
            ObjKind::Joint => ffi::mjOBJ_JOINT,
            ObjKind::Geom => ffi::mjOBJ_GEOM,
            ObjKind::Site => ffi::mjOBJ_SITE,
            ObjKind::Actuator => ffi::mjOBJ_ACTUATOR,
            ObjKind::Sensor => ffi::mjOBJ_SENSOR,
            ObjKind::Equality => ffi::mjOBJ_EQUALITY,
            ObjKind::Key => ffi::mjOBJ_KEY,
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            ObjKind::Body => "body",
            ObjKind::Joint => "joint",
            ObjKind::Geom => "geom",
            ObjKind::Site => "site",
            ObjKind::Actuator => "actuator",
            ObjKind::Sensor => "sensor",
            ObjKind::Equality => "equality",
            ObjKind::Key => "keyframe",
        }
    }
}

/// Joint types, as `mjtJoint`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointType {
    Free,
    Ball,
    Slide,
    Hinge,
}

/// Geom types the harness inspects, as `mjtGeom`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GeomType {
    Plane,
    HField,
    Sphere,
    Capsule,
    Ellipsoid,
    Cylinder,
    Box,
    Mesh,
}

/// Integrators, as `mjtIntegrator`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    Euler,
    Rk4,
    Implicit,
}

/// A compiled model. It is immutable after load, so it is shared by reference (or `Arc`)
/// across threads while each worker owns its own `Data`.
pub struct Model {
    ptr: NonNull<ffi::mjModel>,
    source: String,
}

// SAFETY: the harness never mutates an mjModel after compilation, and MuJoCo only reads the
// model during mj_step/mj_forward, so sharing it across threads is sound.
unsafe impl Send for Model {}
unsafe impl Sync for Model {}

impl Drop for Model {
    fn drop(&mut self) {
        // SAFETY: ptr came from mj_loadXML and is dropped exactly once.
        unsafe { ffi::mj_deleteModel(self.ptr.as_ptr()) }
    }
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Model")
            .field("source", &self.source)
            .field("nq", &self.nq())
            .field("nv", &self.nv())
            .field("nu", &self.nu())
            .finish()
    }
}

const ERROR_BUFFER: usize = 1000;

/// Owns an `mjVFS` (several MiB, so it lives on the heap) and frees its files on drop.
struct Vfs(Box<ffi::mjVFS>);

impl Vfs {
    fn new() -> Self {
        // SAFETY: mjVFS is plain data for which all-zero is a valid value; mj_defaultVFS
        // then initialises it as MuJoCo expects.
        let mut vfs: Box<ffi::mjVFS> = unsafe { Box::new_zeroed().assume_init() };
        unsafe { ffi::mj_defaultVFS(vfs.as_mut()) };
        Vfs(vfs)
    }

    fn add(&mut self, name: &str, bytes: &[u8]) -> Result<(), MujocoError> {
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

fn c_string(text: &str, what: &str) -> Result<CString, MujocoError> {
    CString::new(text).map_err(|_| MujocoError::Vfs(format!("{what} {text:?} contains a NUL byte")))
}

impl Model {
    /// Compiles an MJCF file. Includes and assets resolve relative to the file.
    pub fn from_xml_path(path: impl AsRef<Path>) -> Result<Self, MujocoError> {
        let path = path.as_ref();
        if !path.is_file() {
            return Err(MujocoError::FileNotFound {
                path: path.to_path_buf(),
            });
        }
        let display = path.display().to_string();
        let cpath = c_string(&display, "path")?;
        Self::load(&cpath, None, display)
    }

    /// Compiles MJCF text through MuJoCo's virtual file system, so generated models never
    /// touch the disk.
    pub fn from_xml_str(xml: &str) -> Result<Self, MujocoError> {
        Self::from_xml_str_with_assets("model.xml", xml, &[])
    }

    /// Like `from_xml_str`, with further files (included XML, meshes) the model refers to
    /// by name. `name` is what error messages call the main file.
    pub fn from_xml_str_with_assets(
        name: &str,
        xml: &str,
        assets: &[(&str, &[u8])],
    ) -> Result<Self, MujocoError> {
        let mut vfs = Vfs::new();
        vfs.add(name, xml.as_bytes())?;
        for (asset, bytes) in assets {
            vfs.add(asset, bytes)?;
        }
        let cname = c_string(name, "model name")?;
        Self::load(&cname, Some(&vfs), name.to_string())
    }

    fn load(path: &CStr, vfs: Option<&Vfs>, source: String) -> Result<Self, MujocoError> {
        let mut error = [0 as c_char; ERROR_BUFFER];
        let vfs_ptr = vfs.map_or(std::ptr::null(), |v| v.0.as_ref() as *const ffi::mjVFS);
        // SAFETY: all pointers are valid for the duration of the call; the error buffer
        // length is passed along.
        let raw = guarded(|| unsafe {
            ffi::mj_loadXML(
                path.as_ptr(),
                vfs_ptr,
                error.as_mut_ptr(),
                ERROR_BUFFER as i32,
            )
        })?;
        match NonNull::new(raw) {
            Some(ptr) => Ok(Model { ptr, source }),
            None => {
                // SAFETY: MuJoCo NUL-terminates the message within the buffer.
                let message = unsafe { CStr::from_ptr(error.as_ptr()) }
                    .to_string_lossy()
                    .trim()
                    .to_string();
                Err(MujocoError::Compile {
                    source_name: source,
                    message,
                })
            }
        }
    }

    pub(crate) fn raw(&self) -> &ffi::mjModel {
        // SAFETY: ptr is valid for the lifetime of self.
        unsafe { self.ptr.as_ref() }
    }

    pub(crate) fn as_ptr(&self) -> *const ffi::mjModel {
        self.ptr.as_ptr()
    }

    /// Where the model came from (a path or a VFS name), for error messages.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Resolves a name to its id; callers do this once at load time, never per step.
    pub fn id(&self, kind: ObjKind, name: &str) -> Result<usize, MujocoError> {
        let unknown = || MujocoError::UnknownName {
            kind: kind.label(),
            name: name.to_string(),
            model: self.source.clone(),
        };
        let cname = CString::new(name).map_err(|_| unknown())?;
        // SAFETY: valid model and NUL-terminated name.
        let id = unsafe { ffi::mj_name2id(self.as_ptr(), kind.raw() as i32, cname.as_ptr()) };
        usize::try_from(id).map_err(|_| unknown())
    }

    /// The name of element `id`, if it has one.
    pub fn name(&self, kind: ObjKind, id: usize) -> Option<String> {
        // SAFETY: mj_id2name bounds-checks the id and returns NULL when there is no name.
        let ptr = unsafe { ffi::mj_id2name(self.as_ptr(), kind.raw() as i32, id as i32) };
        (!ptr.is_null()).then(|| {
            unsafe { CStr::from_ptr(ptr) }
                .to_string_lossy()
                .into_owned()
        })
    }

    pub fn nq(&self) -> usize {
        self.raw().nq as usize
    }
    pub fn nv(&self) -> usize {
        self.raw().nv as usize
    }
    pub fn nu(&self) -> usize {
        self.raw().nu as usize
    }
    pub fn na(&self) -> usize {
        self.raw().na as usize
    }
    pub fn nbody(&self) -> usize {
        self.raw().nbody as usize
    }
    pub fn njnt(&self) -> usize {
        self.raw().njnt as usize
    }
    pub fn ngeom(&self) -> usize {
        self.raw().ngeom as usize
    }
    pub fn nsite(&self) -> usize {
        self.raw().nsite as usize
    }
    pub fn neq(&self) -> usize {
        self.raw().neq as usize
    }
    pub fn nkey(&self) -> usize {
        self.raw().nkey as usize
    }
    pub fn nsensordata(&self) -> usize {
        self.raw().nsensordata as usize
    }

    pub fn timestep(&self) -> f64 {
        self.raw().opt.timestep
    }

    pub fn gravity(&self) -> [f64; 3] {
        self.raw().opt.gravity
    }

    pub fn integrator(&self) -> Integrator {
        match self.raw().opt.integrator as u32 {
            ffi::mjINT_RK4 => Integrator::Rk4,
            ffi::mjINT_IMPLICIT => Integrator::Implicit,
            _ => Integrator::Euler,
        }
    }

    pub fn body_mass(&self) -> &[f64] {
        self.view(self.raw().body_mass, self.nbody())
    }
    pub fn body_pos(&self) -> &[[f64; 3]] {
        self.view3(self.raw().body_pos, self.nbody())
    }
    pub fn body_inertia(&self) -> &[[f64; 3]] {
        self.view3(self.raw().body_inertia, self.nbody())
    }

    pub fn jnt_type(&self, joint: usize) -> JointType {
        match self.view(self.raw().jnt_type, self.njnt())[joint] as u32 {
            ffi::mjJNT_FREE => JointType::Free,
            ffi::mjJNT_BALL => JointType::Ball,
            ffi::mjJNT_SLIDE => JointType::Slide,
            _ => JointType::Hinge,
        }
    }
    pub fn jnt_qposadr(&self) -> &[i32] {
        self.view(self.raw().jnt_qposadr, self.njnt())
    }
    pub fn jnt_dofadr(&self) -> &[i32] {
        self.view(self.raw().jnt_dofadr, self.njnt())
    }
    pub fn jnt_range(&self) -> &[[f64; 2]] {
        self.view_n(self.raw().jnt_range, self.njnt())
    }
    pub fn jnt_limited(&self) -> &[u8] {
        self.view(self.raw().jnt_limited, self.njnt())
    }
    pub fn dof_damping(&self) -> &[f64] {
        self.view(self.raw().dof_damping, self.nv())
    }
    pub fn dof_armature(&self) -> &[f64] {
        self.view(self.raw().dof_armature, self.nv())
    }

    pub fn geom_type(&self, geom: usize) -> GeomType {
        match self.view(self.raw().geom_type, self.ngeom())[geom] as u32 {
            ffi::mjGEOM_PLANE => GeomType::Plane,
            ffi::mjGEOM_HFIELD => GeomType::HField,
            ffi::mjGEOM_SPHERE => GeomType::Sphere,
            ffi::mjGEOM_CAPSULE => GeomType::Capsule,
            ffi::mjGEOM_ELLIPSOID => GeomType::Ellipsoid,
            ffi::mjGEOM_CYLINDER => GeomType::Cylinder,
            ffi::mjGEOM_BOX => GeomType::Box,
            _ => GeomType::Mesh,
        }
    }
    pub fn geom_size(&self) -> &[[f64; 3]] {
        self.view3(self.raw().geom_size, self.ngeom())
    }
    pub fn geom_pos(&self) -> &[[f64; 3]] {
        self.view3(self.raw().geom_pos, self.ngeom())
    }
    pub fn geom_bodyid(&self) -> &[i32] {
        self.view(self.raw().geom_bodyid, self.ngeom())
    }
    /// Per body, the id of the body it is welded to (0: welded to the world, i.e. static).
    pub fn body_weldid(&self) -> &[i32] {
        self.view(self.raw().body_weldid, self.nbody())
    }
    /// The `<contact><exclude>` body pairs.
    pub fn excluded_pairs(&self) -> Vec<(usize, usize)> {
        // MuJoCo stores each as (body1 + 1) << 16 + body2 + 1.
        self.view(self.raw().exclude_signature, self.raw().nexclude as usize)
            .iter()
            .map(|&s| (((s >> 16) - 1) as usize, ((s & 0xffff) - 1) as usize))
            .collect()
    }
    pub fn geom_contype(&self) -> &[i32] {
        self.view(self.raw().geom_contype, self.ngeom())
    }
    pub fn geom_conaffinity(&self) -> &[i32] {
        self.view(self.raw().geom_conaffinity, self.ngeom())
    }
    pub fn geom_condim(&self) -> &[i32] {
        self.view(self.raw().geom_condim, self.ngeom())
    }
    pub fn geom_margin(&self) -> &[f64] {
        self.view(self.raw().geom_margin, self.ngeom())
    }

    pub fn actuator_gear(&self) -> &[[f64; 6]] {
        self.view_n(self.raw().actuator_gear, self.nu())
    }
    pub fn actuator_ctrlrange(&self) -> &[[f64; 2]] {
        self.view_n(self.raw().actuator_ctrlrange, self.nu())
    }
    pub fn actuator_ctrllimited(&self) -> &[u8] {
        self.view(self.raw().actuator_ctrllimited, self.nu())
    }
    pub fn actuator_forcerange(&self) -> &[[f64; 2]] {
        self.view_n(self.raw().actuator_forcerange, self.nu())
    }
    pub fn actuator_forcelimited(&self) -> &[u8] {
        self.view(self.raw().actuator_forcelimited, self.nu())
    }
    pub fn actuator_gainprm(&self) -> &[[f64; 10]] {
        self.view_n(self.raw().actuator_gainprm, self.nu())
    }
    pub fn actuator_trnid(&self) -> &[[i32; 2]] {
        self.view_n(self.raw().actuator_trnid, self.nu())
    }

    pub fn key_qpos(&self, key: usize) -> Result<&[f64], MujocoError> {
        self.check_key(key)?;
        let nq = self.nq();
        Ok(&self.view(self.raw().key_qpos, self.nkey() * nq)[key * nq..(key + 1) * nq])
    }

    pub(crate) fn check_key(&self, key: usize) -> Result<(), MujocoError> {
        if key < self.nkey() {
            Ok(())
        } else {
            Err(MujocoError::Keyframe {
                index: key,
                count: self.nkey(),
                model: self.source.clone(),
            })
        }
    }

    fn view<T>(&self, ptr: *const T, len: usize) -> &[T] {
        if len == 0 || ptr.is_null() {
            return &[];
        }
        // SAFETY: MuJoCo allocates each model array with exactly `len` elements, and the
        // model outlives the returned borrow.
        unsafe { std::slice::from_raw_parts(ptr, len) }
    }

    fn view_n<T, const N: usize>(&self, ptr: *const T, rows: usize) -> &[[T; N]] {
        self.view(ptr as *const [T; N], rows)
    }

    fn view3(&self, ptr: *const f64, rows: usize) -> &[[f64; 3]] {
        self.view_n(ptr, rows)
    }
}
