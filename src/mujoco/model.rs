//! A compiled MuJoCo model: loaded once, shared read-only by every worker.

use std::ffi::{CStr, CString};
use std::os::raw::c_char;
use std::path::Path;
use std::ptr::NonNull;

use super::error::{MujocoError, guarded};
use super::ffi;
use super::vfs::{Vfs, c_string};

pub use super::kinds::{GeomType, Integrator, JointType, ObjKind};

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
        // SAFETY: ptr came from mj_loadXML or mj_copyModel and is dropped exactly once.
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

impl Model {
    /// Compiles an MJCF file. Includes and assets resolve relative to the file.
    pub fn from_xml_path(path: impl AsRef<Path>) -> Result<Self, MujocoError> {
        let path = path.as_ref();
        if path.is_dir() {
            return Err(MujocoError::IsADirectory {
                path: path.to_path_buf(),
            });
        }
        if !path.is_file() {
            return Err(MujocoError::FileNotFound {
                path: path.to_path_buf(),
            });
        }
        if path.metadata().is_ok_and(|m| m.len() == 0) {
            return Err(MujocoError::EmptyInput {
                name: path.display().to_string(),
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
        // MuJoCo 2.2.2 answers an empty buffer by asking for Enter and calling exit(1).
        let empty = std::iter::once((name, xml.as_bytes()))
            .chain(assets.iter().copied())
            .find(|(_, bytes)| bytes.iter().all(u8::is_ascii_whitespace));
        if let Some((empty, _)) = empty {
            return Err(MujocoError::EmptyInput {
                name: empty.to_string(),
            });
        }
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
            Some(ptr) => {
                let model = Model { ptr, source };
                // MuJoCo 2.2.2 compiles a zero, negative or non-finite timestep and then
                // "steps" with it; a model cannot be simulated with one.
                let dt = model.timestep();
                if !(dt.is_finite() && dt > 0.0) {
                    return Err(MujocoError::Compile {
                        source_name: model.source.clone(),
                        message: format!("option timestep must be positive and finite, got {dt}"),
                    });
                }
                Ok(model)
            }
            None => {
                // SAFETY: MuJoCo NUL-terminates the message within the buffer.
                let message = unsafe { CStr::from_ptr(error.as_ptr()) }
                    .to_string_lossy()
                    .trim()
                    // Parse errors come on two lines (the code, then its name and line): one.
                    .replace('\n', " ");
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

    /// A deep copy (`mj_copyModel`), owned by the caller and not yet shared.
    pub(super) fn deep_copy(&self) -> Result<Model, MujocoError> {
        // SAFETY: mj_copyModel with a NULL destination allocates a deep copy of a valid model.
        let raw = guarded(|| unsafe { ffi::mj_copyModel(std::ptr::null_mut(), self.as_ptr()) })?;
        let ptr = NonNull::new(raw)
            .ok_or_else(|| MujocoError::Engine("mj_copyModel returned NULL".into()))?;
        Ok(Model {
            ptr,
            source: self.source.clone(),
        })
    }

    /// The model for changing settings before it is shared (`&mut self`: nobody else holds it).
    pub(super) fn as_mut_ptr(&mut self) -> *mut ffi::mjModel {
        self.ptr.as_ptr()
    }

    /// Where the model came from (a path or a VFS name), for error messages.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The compiled model in MuJoCo's binary format (`mj_saveModel`): every size, option,
    /// parameter and name the engine uses, so two models with equal bytes simulate alike.
    pub fn to_mjb(&self) -> Vec<u8> {
        // SAFETY: the model is valid; mj_sizeModel gives the exact byte count mj_saveModel
        // writes into the buffer (no file: a NULL name).
        let size = unsafe { ffi::mj_sizeModel(self.as_ptr()) }.max(0) as usize;
        let mut buffer = vec![0u8; size];
        unsafe {
            ffi::mj_saveModel(
                self.as_ptr(),
                std::ptr::null(),
                buffer.as_mut_ptr().cast(),
                size as i32,
            )
        };
        buffer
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

    /// Generalised position coordinates (`nq`).
    pub fn nq(&self) -> usize {
        self.raw().nq as usize
    }
    /// Degrees of freedom, the width of qvel and qacc (`nv`).
    pub fn nv(&self) -> usize {
        self.raw().nv as usize
    }
    /// Actuators, the width of ctrl (`nu`).
    pub fn nu(&self) -> usize {
        self.raw().nu as usize
    }
    /// Activation states, the width of act (`na`).
    pub fn na(&self) -> usize {
        self.raw().na as usize
    }
    /// Bodies, the world body included (`nbody`).
    pub fn nbody(&self) -> usize {
        self.raw().nbody as usize
    }
    /// Joints (`njnt`).
    pub fn njnt(&self) -> usize {
        self.raw().njnt as usize
    }
    /// Geoms (`ngeom`).
    pub fn ngeom(&self) -> usize {
        self.raw().ngeom as usize
    }
    /// Sites (`nsite`).
    pub fn nsite(&self) -> usize {
        self.raw().nsite as usize
    }
    /// Equality constraints (`neq`).
    pub fn neq(&self) -> usize {
        self.raw().neq as usize
    }
    /// Keyframes (`nkey`).
    pub fn nkey(&self) -> usize {
        self.raw().nkey as usize
    }
    /// Width of the sensor output vector (`nsensordata`).
    pub fn nsensordata(&self) -> usize {
        self.raw().nsensordata as usize
    }

    /// The simulation timestep, in seconds.
    pub fn timestep(&self) -> f64 {
        self.raw().opt.timestep
    }

    /// The gravity vector, in m/s².
    pub fn gravity(&self) -> [f64; 3] {
        self.raw().opt.gravity
    }

    /// The integrator the model was compiled with.
    pub fn integrator(&self) -> Integrator {
        match self.raw().opt.integrator as u32 {
            ffi::mjINT_RK4 => Integrator::Rk4,
            ffi::mjINT_IMPLICIT => Integrator::Implicit,
            _ => Integrator::Euler,
        }
    }

    /// Per body, its mass in kilograms.
    pub fn body_mass(&self) -> &[f64] {
        self.view(self.raw().body_mass, self.nbody())
    }
    /// Per body, its position in the parent frame, in metres.
    pub fn body_pos(&self) -> &[[f64; 3]] {
        self.view3(self.raw().body_pos, self.nbody())
    }
    /// Per body, its diagonal inertia in the body's principal frame, in kg·m².
    pub fn body_inertia(&self) -> &[[f64; 3]] {
        self.view3(self.raw().body_inertia, self.nbody())
    }

    /// Per body, its centre of mass in the body frame, in metres.
    pub fn body_ipos(&self) -> &[[f64; 3]] {
        self.view3(self.raw().body_ipos, self.nbody())
    }
    /// Per body, the orientation (w x y z) of its principal inertia axes in the body frame.
    pub fn body_iquat(&self) -> &[[f64; 4]] {
        self.view_n(self.raw().body_iquat, self.nbody())
    }
    /// Per body, the id of its parent body (the world is its own parent).
    pub fn body_parentid(&self) -> &[i32] {
        self.view(self.raw().body_parentid, self.nbody())
    }

    /// The type of joint `joint`.
    pub fn jnt_type(&self, joint: usize) -> JointType {
        match self.view(self.raw().jnt_type, self.njnt())[joint] as u32 {
            ffi::mjJNT_FREE => JointType::Free,
            ffi::mjJNT_BALL => JointType::Ball,
            ffi::mjJNT_SLIDE => JointType::Slide,
            _ => JointType::Hinge,
        }
    }
    /// Per joint, the id of the body it moves.
    pub fn jnt_bodyid(&self) -> &[i32] {
        self.view(self.raw().jnt_bodyid, self.njnt())
    }
    /// Per joint, the index of its first coordinate in qpos.
    pub fn jnt_qposadr(&self) -> &[i32] {
        self.view(self.raw().jnt_qposadr, self.njnt())
    }
    /// Per joint, the index of its first dof in qvel.
    pub fn jnt_dofadr(&self) -> &[i32] {
        self.view(self.raw().jnt_dofadr, self.njnt())
    }
    /// Per joint, its (lower, upper) limits, in metres or radians; used only where `jnt_limited`.
    pub fn jnt_range(&self) -> &[[f64; 2]] {
        self.view_n(self.raw().jnt_range, self.njnt())
    }
    /// Per joint, 1 if its range is enforced.
    pub fn jnt_limited(&self) -> &[u8] {
        self.view(self.raw().jnt_limited, self.njnt())
    }
    /// Per dof, its damping coefficient.
    pub fn dof_damping(&self) -> &[f64] {
        self.view(self.raw().dof_damping, self.nv())
    }
    /// Per dof, its armature (rotor inertia added to the diagonal).
    pub fn dof_armature(&self) -> &[f64] {
        self.view(self.raw().dof_armature, self.nv())
    }

    /// The type of geom `geom`.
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
    /// Per geom, its size parameters (meaning by type, see `GeomType`), in metres.
    pub fn geom_size(&self) -> &[[f64; 3]] {
        self.view3(self.raw().geom_size, self.ngeom())
    }
    /// Per geom, its position in its body's frame, in metres.
    pub fn geom_pos(&self) -> &[[f64; 3]] {
        self.view3(self.raw().geom_pos, self.ngeom())
    }
    /// Per geom, its orientation (w x y z) in its body's frame.
    pub fn geom_quat(&self) -> &[[f64; 4]] {
        self.view_n(self.raw().geom_quat, self.ngeom())
    }
    /// Per geom, the mesh it draws or collides with, if it is a mesh geom.
    pub fn geom_mesh(&self, geom: usize) -> Option<usize> {
        let id = self.view(self.raw().geom_dataid, self.ngeom())[geom];
        (self.geom_type(geom) == GeomType::Mesh && id >= 0).then_some(id as usize)
    }
    /// The vertices of mesh `mesh` in the frame MuJoCo compiled it to (the geom's frame), in
    /// metres.
    pub fn mesh_vertices(&self, mesh: usize) -> &[[f32; 3]] {
        let nmesh = self.raw().nmesh as usize;
        assert!(mesh < nmesh, "mesh {mesh} of {nmesh}");
        let adr = self.view(self.raw().mesh_vertadr, nmesh)[mesh] as usize;
        let num = self.view(self.raw().mesh_vertnum, nmesh)[mesh] as usize;
        let all: &[[f32; 3]] = self.view_n(self.raw().mesh_vert, self.raw().nmeshvert as usize);
        &all[adr..adr + num]
    }
    /// Per geom, the id of the body it belongs to.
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
    /// Per geom, its contact type bitmask.
    pub fn geom_contype(&self) -> &[i32] {
        self.view(self.raw().geom_contype, self.ngeom())
    }
    /// Per geom, its contact affinity bitmask; two geoms collide when either's type meets the
    /// other's affinity.
    pub fn geom_conaffinity(&self) -> &[i32] {
        self.view(self.raw().geom_conaffinity, self.ngeom())
    }
    /// Per geom, its contact dimensionality (1, 3, 4 or 6).
    pub fn geom_condim(&self) -> &[i32] {
        self.view(self.raw().geom_condim, self.ngeom())
    }
    /// Per geom, its contact margin, in metres.
    pub fn geom_margin(&self) -> &[f64] {
        self.view(self.raw().geom_margin, self.ngeom())
    }

    /// Per actuator, its gear (transmission scale; the first entry for joint actuators).
    pub fn actuator_gear(&self) -> &[[f64; 6]] {
        self.view_n(self.raw().actuator_gear, self.nu())
    }
    /// Per actuator, its (lower, upper) control range; used only where `actuator_ctrllimited`.
    pub fn actuator_ctrlrange(&self) -> &[[f64; 2]] {
        self.view_n(self.raw().actuator_ctrlrange, self.nu())
    }
    /// Per actuator, 1 if its control is clamped to `actuator_ctrlrange`.
    pub fn actuator_ctrllimited(&self) -> &[u8] {
        self.view(self.raw().actuator_ctrllimited, self.nu())
    }
    /// Per actuator, its (lower, upper) force range; used only where `actuator_forcelimited`.
    pub fn actuator_forcerange(&self) -> &[[f64; 2]] {
        self.view_n(self.raw().actuator_forcerange, self.nu())
    }
    /// Per actuator, 1 if its force is clamped to `actuator_forcerange`.
    pub fn actuator_forcelimited(&self) -> &[u8] {
        self.view(self.raw().actuator_forcelimited, self.nu())
    }
    /// Per actuator, its gain parameters (`gainprm`; the first is the gain of a position or motor
    /// actuator).
    pub fn actuator_gainprm(&self) -> &[[f64; 10]] {
        self.view_n(self.raw().actuator_gainprm, self.nu())
    }
    /// Per actuator, the ids of its transmission target (joint, tendon or site; second id unused
    /// for joints).
    pub fn actuator_trnid(&self) -> &[[i32; 2]] {
        self.view_n(self.raw().actuator_trnid, self.nu())
    }

    /// The qpos of keyframe `key`, or `Keyframe` if the model has no such keyframe.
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
