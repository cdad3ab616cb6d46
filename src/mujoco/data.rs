//! Simulation state of one worker. Every step is checked: MuJoCo's warning counters are
//! compared with the last values seen, so a warning surfaces as an error value instead of a
//! silently reset or NaN state.

use std::ptr::NonNull;
use std::sync::Arc;

use super::error::{MujocoError, Warning, guarded};
use super::ffi;
use super::model::Model;

/// One simulation state of a shared `Model`.
pub struct Data {
    ptr: NonNull<ffi::mjData>,
    model: Arc<Model>,
    warnings_seen: [i32; ffi::mjNWARNING as usize],
    poisoned: bool,
}

// SAFETY: an mjData is only touched through &mut self (or &self for reads), and MuJoCo keeps
// no thread-local state tied to it, so moving it to another thread is sound.
unsafe impl Send for Data {}

impl Drop for Data {
    fn drop(&mut self) {
        // SAFETY: ptr came from mj_makeData and is freed once.
        unsafe { ffi::mj_deleteData(self.ptr.as_ptr()) }
    }
}

impl Clone for Data {
    fn clone(&self) -> Self {
        let mut copy = Data::new(self.model.clone()).expect("mj_makeData succeeded before");
        // SAFETY: both data were made from the same model.
        unsafe { ffi::mj_copyData(copy.ptr.as_ptr(), self.model.as_ptr(), self.ptr.as_ptr()) };
        copy.warnings_seen = self.warnings_seen;
        copy.poisoned = self.poisoned;
        copy
    }
}

/// One active contact, by geom ids.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// The first geom of the pair.
    pub geom1: usize,
    /// The second geom of the pair.
    pub geom2: usize,
    /// Signed distance between the geoms, in metres (negative: penetration).
    pub dist: f64,
}

impl Data {
    /// A fresh state of `model` at its default configuration.
    pub fn new(model: Arc<Model>) -> Result<Self, MujocoError> {
        // SAFETY: the model is valid; mj_makeData returns NULL only on allocation failure
        // (reported through the error hook, which `guarded` catches).
        let raw = guarded(|| unsafe { ffi::mj_makeData(model.as_ptr()) })?;
        let ptr = NonNull::new(raw)
            .ok_or_else(|| MujocoError::Engine("mj_makeData returned NULL".into()))?;
        Ok(Data {
            ptr,
            model,
            warnings_seen: [0; ffi::mjNWARNING as usize],
            poisoned: false,
        })
    }

    /// The model this state simulates.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    pub(super) fn as_mut_ptr(&mut self) -> *mut ffi::mjData {
        self.ptr.as_ptr()
    }

    /// Copies `other`'s whole state into this one. The caller guarantees that this state's
    /// model is a copy (`mj_copyModel`) of `other`'s, so every size matches.
    pub(super) fn copy_state_from(&mut self, other: &Data) -> Result<(), MujocoError> {
        // SAFETY: a model copy has every size of the original, so both buffers and stacks
        // have the same layout; MuJoCo's own checks (a stack in use) raise an error, caught.
        guarded(|| unsafe {
            ffi::mj_copyData(self.ptr.as_ptr(), self.model.as_ptr(), other.ptr.as_ptr())
        })?;
        Ok(())
    }

    /// Whether an engine error left this state invalid (it refuses steps until reset).
    pub(super) fn is_poisoned(&self) -> bool {
        self.poisoned
    }

    pub(super) fn raw_timers(&self) -> &[ffi::mjTimerStat] {
        &self.raw().timer
    }

    fn raw(&self) -> &ffi::mjData {
        // SAFETY: valid for the lifetime of self.
        unsafe { self.ptr.as_ref() }
    }

    /// Advances one timestep.
    pub fn step(&mut self) -> Result<(), MujocoError> {
        self.run(ffi::mj_step)
    }

    /// `mj_step` alone, with no warning check: the baseline that benchmarks compare the
    /// checked paths against. Simulation code uses `step`.
    #[doc(hidden)]
    pub fn step_unchecked(&mut self) {
        // SAFETY: model and data match and are valid; an engine error would unwind through
        // the installed hook, which is in place once any Data exists.
        unsafe { ffi::mj_step(self.model.as_ptr(), self.ptr.as_ptr()) }
    }

    /// Computes derived quantities (positions, contacts, sensors) without advancing time.
    pub fn forward(&mut self) -> Result<(), MujocoError> {
        self.run(ffi::mj_forward)
    }

    /// Body, geom and site poses only (`mj_kinematics`).
    pub fn kinematics(&mut self) -> Result<(), MujocoError> {
        self.run(ffi::mj_kinematics)
    }

    /// Poses and contacts only (`mj_kinematics`, then `mj_collision`): no constraint rows, so a
    /// configuration deep in penetration cannot overflow the constraint buffer.
    pub fn collide(&mut self) -> Result<(), MujocoError> {
        self.kinematics()?;
        self.run(ffi::mj_collision)
    }

    fn run(
        &mut self,
        call: unsafe extern "C-unwind" fn(*const ffi::mjModel, *mut ffi::mjData),
    ) -> Result<(), MujocoError> {
        if self.poisoned {
            return Err(MujocoError::Poisoned);
        }
        let (m, d) = (self.model.as_ptr(), self.ptr.as_ptr());
        // SAFETY: model and data match and are valid.
        if let Err(e) = guarded(|| unsafe { call(m, d) }) {
            self.poisoned = true;
            return Err(e);
        }
        self.check_warnings()
    }

    /// The first warning whose counter rose since the last check, if any.
    fn check_warnings(&mut self) -> Result<(), MujocoError> {
        let mut raised = None;
        for (i, stat) in self.raw().warning.iter().enumerate() {
            if stat.number != self.warnings_seen[i] && raised.is_none() {
                raised = Some((Warning::ALL[i], stat.lastinfo));
            }
        }
        let counts = self.raw().warning.map(|w| w.number);
        self.warnings_seen = counts;
        match raised {
            None => Ok(()),
            Some((warning, info)) => Err(MujocoError::Warning {
                warning,
                info,
                time: self.time(),
            }),
        }
    }

    /// Resets to the model's default state (qpos0, zero velocity, time 0).
    pub fn reset(&mut self) {
        // SAFETY: model and data match.
        unsafe { ffi::mj_resetData(self.model.as_ptr(), self.ptr.as_ptr()) };
        self.after_reset();
    }

    /// Resets to keyframe `key`'s state, or `Keyframe` if the model has no such keyframe.
    pub fn reset_keyframe(&mut self, key: usize) -> Result<(), MujocoError> {
        self.model.check_key(key)?;
        // SAFETY: key is in range.
        unsafe { ffi::mj_resetDataKeyframe(self.model.as_ptr(), self.ptr.as_ptr(), key as i32) };
        self.after_reset();
        Ok(())
    }

    fn after_reset(&mut self) {
        self.warnings_seen = [0; ffi::mjNWARNING as usize];
        self.poisoned = false;
    }

    /// Sets positions and velocities together (lengths checked) and recomputes derived
    /// quantities.
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<(), MujocoError> {
        check_len("qpos", self.model.nq(), qpos.len())?;
        check_len("qvel", self.model.nv(), qvel.len())?;
        self.qpos_mut().copy_from_slice(qpos);
        self.qvel_mut().copy_from_slice(qvel);
        self.forward()
    }

    /// Simulation time, in seconds.
    pub fn time(&self) -> f64 {
        self.raw().time
    }
    /// Sets the simulation time, in seconds (restoring a saved state).
    pub fn set_time(&mut self, time: f64) {
        // SAFETY: exclusive access through &mut self.
        unsafe { self.ptr.as_mut().time = time }
    }

    /// Active contacts after the last forward pass or step.
    pub fn ncon(&self) -> usize {
        self.raw().ncon as usize
    }
    /// Active constraint rows after the last forward pass or step.
    pub fn nefc(&self) -> usize {
        self.raw().nefc as usize
    }
    /// Constraint-solver iterations used by the last step.
    pub fn solver_iterations(&self) -> usize {
        self.raw().solver_iter as usize
    }

    /// Active contacts after the last forward pass or step.
    pub fn contacts(&self) -> impl Iterator<Item = Contact> + '_ {
        let raw = self.view(self.raw().contact, self.ncon());
        raw.iter().map(|c| Contact {
            geom1: c.geom1 as usize,
            geom2: c.geom2 as usize,
            dist: c.dist,
        })
    }

    /// Generalised positions (width `nq`).
    pub fn qpos(&self) -> &[f64] {
        self.view(self.raw().qpos, self.model.nq())
    }
    /// Generalised positions, to write; call `forward` before reading derived quantities.
    pub fn qpos_mut(&mut self) -> &mut [f64] {
        let n = self.model.nq();
        self.view_mut(self.raw().qpos, n)
    }
    /// Generalised velocities (width `nv`).
    pub fn qvel(&self) -> &[f64] {
        self.view(self.raw().qvel, self.model.nv())
    }
    /// Generalised velocities, to write.
    pub fn qvel_mut(&mut self) -> &mut [f64] {
        let n = self.model.nv();
        self.view_mut(self.raw().qvel, n)
    }
    /// Generalised accelerations from the last step (width `nv`).
    pub fn qacc(&self) -> &[f64] {
        self.view(self.raw().qacc, self.model.nv())
    }
    /// Actuator controls applied at the next step (width `nu`).
    pub fn ctrl(&self) -> &[f64] {
        self.view(self.raw().ctrl, self.model.nu())
    }
    /// Actuator controls, to set before a step.
    pub fn ctrl_mut(&mut self) -> &mut [f64] {
        let n = self.model.nu();
        self.view_mut(self.raw().ctrl, n)
    }
    /// Actuator activations (width `na`).
    pub fn act(&self) -> &[f64] {
        self.view(self.raw().act, self.model.na())
    }
    /// Actuator activations, to write.
    pub fn act_mut(&mut self) -> &mut [f64] {
        let n = self.model.na();
        self.view_mut(self.raw().act, n)
    }
    /// Per actuator, its scalar force from the last step.
    pub fn actuator_force(&self) -> &[f64] {
        self.view(self.raw().actuator_force, self.model.nu())
    }
    /// Actuator forces in joint space (width `nv`).
    pub fn qfrc_actuator(&self) -> &[f64] {
        self.view(self.raw().qfrc_actuator, self.model.nv())
    }
    /// Sensor outputs from the last step or forward pass (width `nsensordata`).
    pub fn sensordata(&self) -> &[f64] {
        self.view(self.raw().sensordata, self.model.nsensordata())
    }
    /// Per body, its world-frame position, in metres.
    pub fn xpos(&self) -> &[[f64; 3]] {
        self.view(self.raw().xpos as *const [f64; 3], self.model.nbody())
    }
    /// Per body, its world-frame orientation as a unit quaternion (w, x, y, z).
    pub fn xquat(&self) -> &[[f64; 4]] {
        self.view(self.raw().xquat as *const [f64; 4], self.model.nbody())
    }
    /// Per site, its world-frame position, in metres.
    pub fn site_xpos(&self) -> &[[f64; 3]] {
        self.view(self.raw().site_xpos as *const [f64; 3], self.model.nsite())
    }
    /// Per site, its world-frame orientation as a row-major 3×3 rotation matrix.
    pub fn site_xmat(&self) -> &[[f64; 9]] {
        self.view(self.raw().site_xmat as *const [f64; 9], self.model.nsite())
    }
    /// Per geom, its world-frame position, in metres.
    pub fn geom_xpos(&self) -> &[[f64; 3]] {
        self.view(self.raw().geom_xpos as *const [f64; 3], self.model.ngeom())
    }

    fn view<T>(&self, ptr: *const T, len: usize) -> &[T] {
        if len == 0 || ptr.is_null() {
            return &[];
        }
        // SAFETY: MuJoCo sizes each data array from the model dimensions used here; the
        // borrow of self keeps the buffer alive and unaliased by &mut.
        unsafe { std::slice::from_raw_parts(ptr, len) }
    }

    fn view_mut<T>(&mut self, ptr: *mut T, len: usize) -> &mut [T] {
        if len == 0 || ptr.is_null() {
            return &mut [];
        }
        // SAFETY: as `view`, with exclusive access through &mut self.
        unsafe { std::slice::from_raw_parts_mut(ptr, len) }
    }
}

fn check_len(what: &'static str, expected: usize, found: usize) -> Result<(), MujocoError> {
    if expected == found {
        Ok(())
    } else {
        Err(MujocoError::Length {
            what,
            expected,
            found,
        })
    }
}
