//! A headless OpenGL context for offscreen rendering: EGL on Mesa's surfaceless platform, which
//! needs neither a display nor a GPU (llvmpipe renders on the CPU), so rendering runs in CI.

use std::ffi::CStr;
use std::os::raw::{c_char, c_void};
use std::ptr;

use super::error::MujocoError;

type EglDisplay = *mut c_void;
type EglConfig = *mut c_void;
type EglContext = *mut c_void;
type EglSurface = *mut c_void;
type EglInt = i32;
type EglBoolean = u32;
type EglEnum = u32;

const EGL_SUCCESS: EglInt = 0x3000;
const EGL_VENDOR: EglInt = 0x3053;
const EGL_NONE: EglInt = 0x3038;
const EGL_RED_SIZE: EglInt = 0x3024;
const EGL_GREEN_SIZE: EglInt = 0x3023;
const EGL_BLUE_SIZE: EglInt = 0x3022;
const EGL_ALPHA_SIZE: EglInt = 0x3021;
const EGL_DEPTH_SIZE: EglInt = 0x3025;
const EGL_STENCIL_SIZE: EglInt = 0x3026;
const EGL_SURFACE_TYPE: EglInt = 0x3033;
const EGL_PBUFFER_BIT: EglInt = 0x0001;
const EGL_RENDERABLE_TYPE: EglInt = 0x3040;
const EGL_OPENGL_BIT: EglInt = 0x0008;
const EGL_OPENGL_API: EglEnum = 0x30A2;
const EGL_PLATFORM_SURFACELESS_MESA: EglEnum = 0x31DD;

#[link(name = "EGL")]
unsafe extern "C" {
    fn eglGetPlatformDisplay(
        platform: EglEnum,
        native: *mut c_void,
        attributes: *const isize,
    ) -> EglDisplay;
    fn eglInitialize(display: EglDisplay, major: *mut EglInt, minor: *mut EglInt) -> EglBoolean;
    fn eglChooseConfig(
        display: EglDisplay,
        attributes: *const EglInt,
        configs: *mut EglConfig,
        size: EglInt,
        count: *mut EglInt,
    ) -> EglBoolean;
    fn eglBindAPI(api: EglEnum) -> EglBoolean;
    fn eglCreateContext(
        display: EglDisplay,
        config: EglConfig,
        share: EglContext,
        attributes: *const EglInt,
    ) -> EglContext;
    fn eglMakeCurrent(
        display: EglDisplay,
        draw: EglSurface,
        read: EglSurface,
        context: EglContext,
    ) -> EglBoolean;
    fn eglDestroyContext(display: EglDisplay, context: EglContext) -> EglBoolean;
    fn eglGetError() -> EglInt;
    fn eglQueryString(display: EglDisplay, name: EglInt) -> *const c_char;
}

/// An OpenGL context of its own. It is current on a thread only while a [`Current`] guard
/// lives (made by [`GlContext::current`] through `&mut self`), so it can move between threads.
pub(super) struct GlContext {
    display: EglDisplay,
    context: EglContext,
}

// SAFETY: the context is bound to a thread only inside `current`'s guard, which borrows the
// context mutably and unbinds it when dropped, so no other thread can hold it current when it
// moves; EGL allows a context not current anywhere to be made current on any thread.
unsafe impl Send for GlContext {}

/// The context made current on this thread; dropping it releases the context.
pub(super) struct Current<'a> {
    gl: &'a mut GlContext,
}

impl Drop for Current<'_> {
    fn drop(&mut self) {
        self.gl.release();
    }
}

fn failure(step: &str) -> MujocoError {
    // SAFETY: no arguments; reads the calling thread's last EGL error.
    let code = unsafe { eglGetError() };
    let hint = if code == EGL_SUCCESS {
        String::new()
    } else {
        format!(" (EGL error {code:#x})")
    };
    MujocoError::Render(format!(
        "{step} failed{hint}: offscreen rendering needs Mesa's EGL (apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri, as scripts/setup does)"
    ))
}

impl GlContext {
    /// A compatibility-profile OpenGL context on the surfaceless platform, current on this
    /// thread. EGL displays are shared by the process, so the display is never terminated.
    pub(super) fn headless() -> Result<Self, MujocoError> {
        // SAFETY: plain EGL calls with NUL-terminated attribute lists; every returned handle
        // is checked before use.
        unsafe {
            let display =
                eglGetPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, ptr::null_mut(), ptr::null());
            if display.is_null() {
                return Err(failure("eglGetPlatformDisplay(surfaceless)"));
            }
            let (mut major, mut minor) = (0, 0);
            if eglInitialize(display, &mut major, &mut minor) == 0 {
                return Err(failure("eglInitialize"));
            }
            let attributes = [
                EGL_RED_SIZE,
                8,
                EGL_GREEN_SIZE,
                8,
                EGL_BLUE_SIZE,
                8,
                EGL_ALPHA_SIZE,
                8,
                EGL_DEPTH_SIZE,
                24,
                EGL_STENCIL_SIZE,
                8,
                EGL_SURFACE_TYPE,
                EGL_PBUFFER_BIT,
                EGL_RENDERABLE_TYPE,
                EGL_OPENGL_BIT,
                EGL_NONE,
            ];
            let mut config: EglConfig = ptr::null_mut();
            let mut count = 0;
            if eglChooseConfig(display, attributes.as_ptr(), &mut config, 1, &mut count) == 0
                || count < 1
            {
                return Err(failure("eglChooseConfig (RGBA8, depth 24, OpenGL)"));
            }
            if eglBindAPI(EGL_OPENGL_API) == 0 {
                return Err(failure("eglBindAPI(OpenGL)"));
            }
            let context = eglCreateContext(display, config, ptr::null_mut(), [EGL_NONE].as_ptr());
            if context.is_null() {
                return Err(failure("eglCreateContext"));
            }
            Ok(GlContext { display, context })
        }
    }

    /// Makes the context current on the calling thread until the guard is dropped (MuJoCo's
    /// `mjr_` calls draw into the current context).
    pub(super) fn current(&mut self) -> Result<Current<'_>, MujocoError> {
        // SAFETY: display and context are valid handles owned by self; no surface is needed
        // on the surfaceless platform (MuJoCo draws into its own framebuffer object).
        let ok =
            unsafe { eglMakeCurrent(self.display, ptr::null_mut(), ptr::null_mut(), self.context) };
        if ok == 0 {
            return Err(failure("eglMakeCurrent"));
        }
        Ok(Current { gl: self })
    }

    fn release(&self) {
        // SAFETY: unbinding whatever context is current on this thread from a valid display.
        unsafe {
            eglMakeCurrent(
                self.display,
                ptr::null_mut(),
                ptr::null_mut(),
                ptr::null_mut(),
            );
        }
    }

    /// The EGL implementation's vendor string ("Mesa Project").
    pub(super) fn vendor(&self) -> String {
        // SAFETY: the display is initialised; EGL returns a static NUL-terminated string or NULL.
        let s = unsafe { eglQueryString(self.display, EGL_VENDOR) };
        if s.is_null() {
            return String::from("unknown");
        }
        // SAFETY: checked non-null above.
        unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned()
    }
}

impl Drop for GlContext {
    fn drop(&mut self) {
        // SAFETY: the context was created by eglCreateContext on this display, is current
        // nowhere (guards release it) and is destroyed once.
        unsafe {
            eglDestroyContext(self.display, self.context);
        }
    }
}
