//! A headless OpenGL context for offscreen rendering: EGL on Mesa's surfaceless platform, which
//! needs neither a display nor a GPU (llvmpipe renders on the CPU), so rendering runs in CI.

use std::ffi::CStr;
use std::marker::PhantomData;
use std::os::raw::{c_char, c_void};
use std::ptr;
use std::sync::OnceLock;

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

/// libEGL's entry points, loaded at run time so that nothing but rendering needs libEGL (a
/// training node without it still runs everything else).
struct Egl {
    get_platform_display: unsafe extern "C" fn(EglEnum, *mut c_void, *const isize) -> EglDisplay,
    initialize: unsafe extern "C" fn(EglDisplay, *mut EglInt, *mut EglInt) -> EglBoolean,
    choose_config: unsafe extern "C" fn(
        EglDisplay,
        *const EglInt,
        *mut EglConfig,
        EglInt,
        *mut EglInt,
    ) -> EglBoolean,
    bind_api: unsafe extern "C" fn(EglEnum) -> EglBoolean,
    create_context:
        unsafe extern "C" fn(EglDisplay, EglConfig, EglContext, *const EglInt) -> EglContext,
    make_current:
        unsafe extern "C" fn(EglDisplay, EglSurface, EglSurface, EglContext) -> EglBoolean,
    destroy_context: unsafe extern "C" fn(EglDisplay, EglContext) -> EglBoolean,
    get_error: unsafe extern "C" fn() -> EglInt,
    query_string: unsafe extern "C" fn(EglDisplay, EglInt) -> *const c_char,
    /// Keeps the library mapped for the process's lifetime (the pointers above point into it).
    _library: libloading::Library,
}

const PACKAGES: &str =
    "apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri, as scripts/setup does";

/// Why libEGL could not be loaded.
#[derive(Debug, thiserror::Error)]
enum EglLoad {
    #[error("cannot load libEGL.so.1 ({0})")]
    Library(#[source] libloading::Error),
    #[error("libEGL.so.1 lacks {name} ({source})")]
    Symbol {
        name: &'static str,
        #[source]
        source: libloading::Error,
    },
}

fn egl() -> Result<&'static Egl, MujocoError> {
    static EGL: OnceLock<Result<Egl, EglLoad>> = OnceLock::new();
    EGL.get_or_init(|| {
        // SAFETY: loading the system's libEGL runs its initialisers, which have no
        // preconditions; each symbol is read with the signature of the EGL 1.5 specification.
        unsafe {
            let library = libloading::Library::new("libEGL.so.1").map_err(EglLoad::Library)?;
            macro_rules! symbol {
                ($name:literal) => {
                    *library
                        .get(concat!($name, "\0").as_bytes())
                        .map_err(|source| EglLoad::Symbol {
                            name: $name,
                            source,
                        })?
                };
            }
            Ok(Egl {
                get_platform_display: symbol!("eglGetPlatformDisplay"),
                initialize: symbol!("eglInitialize"),
                choose_config: symbol!("eglChooseConfig"),
                bind_api: symbol!("eglBindAPI"),
                create_context: symbol!("eglCreateContext"),
                make_current: symbol!("eglMakeCurrent"),
                destroy_context: symbol!("eglDestroyContext"),
                get_error: symbol!("eglGetError"),
                query_string: symbol!("eglQueryString"),
                _library: library,
            })
        }
    })
    .as_ref()
    .map_err(|e| {
        MujocoError::Render(format!(
            "{e}: offscreen rendering needs Mesa's EGL ({PACKAGES})"
        ))
    })
}

/// An OpenGL context of its own. It is current on a thread only while a [`Current`] guard
/// lives (made by [`GlContext::current`] through `&mut self`), so it can move between threads.
pub(super) struct GlContext {
    egl: &'static Egl,
    display: EglDisplay,
    context: EglContext,
}

// SAFETY: the context is bound to a thread only inside `current`'s guard, which borrows the
// context mutably and unbinds it when dropped, so no other thread can hold it current when it
// moves; EGL allows a context not current anywhere to be made current on any thread.
unsafe impl Send for GlContext {}

/// The context made current on this thread; dropping it releases the context. It stays on
/// the thread that made it current (not `Send`).
pub(super) struct Current<'a> {
    gl: &'a mut GlContext,
    _here: PhantomData<*const ()>,
}

impl Drop for Current<'_> {
    fn drop(&mut self) {
        self.gl.release();
    }
}

fn failure(egl: &Egl, step: &str) -> MujocoError {
    // SAFETY: no arguments; reads the calling thread's last EGL error.
    let code = unsafe { (egl.get_error)() };
    let hint = if code == EGL_SUCCESS {
        String::new()
    } else {
        format!(" (EGL error {code:#x})")
    };
    MujocoError::Render(format!(
        "{step} failed{hint}: offscreen rendering needs Mesa's EGL ({PACKAGES})"
    ))
}

impl GlContext {
    /// A compatibility-profile OpenGL context on the surfaceless platform, current nowhere
    /// until [`GlContext::current`]. EGL displays are shared by the process, so the display
    /// is never terminated.
    pub(super) fn headless() -> Result<Self, MujocoError> {
        let egl = egl()?;
        // SAFETY: plain EGL calls with EGL_NONE-terminated attribute lists; every returned
        // handle is checked before use.
        unsafe {
            let display = (egl.get_platform_display)(
                EGL_PLATFORM_SURFACELESS_MESA,
                ptr::null_mut(),
                ptr::null(),
            );
            if display.is_null() {
                return Err(failure(egl, "eglGetPlatformDisplay(surfaceless)"));
            }
            let (mut major, mut minor) = (0, 0);
            if (egl.initialize)(display, &mut major, &mut minor) == 0 {
                return Err(failure(egl, "eglInitialize"));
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
            if (egl.choose_config)(display, attributes.as_ptr(), &mut config, 1, &mut count) == 0
                || count < 1
            {
                return Err(failure(egl, "eglChooseConfig (RGBA8, depth 24, OpenGL)"));
            }
            if (egl.bind_api)(EGL_OPENGL_API) == 0 {
                return Err(failure(egl, "eglBindAPI(OpenGL)"));
            }
            let context =
                (egl.create_context)(display, config, ptr::null_mut(), [EGL_NONE].as_ptr());
            if context.is_null() {
                return Err(failure(egl, "eglCreateContext"));
            }
            Ok(GlContext {
                egl,
                display,
                context,
            })
        }
    }

    /// Makes the context current on the calling thread until the guard is dropped (MuJoCo's
    /// `mjr_` calls draw into the current context).
    pub(super) fn current(&mut self) -> Result<Current<'_>, MujocoError> {
        // SAFETY: display and context are valid handles owned by self; no surface is needed
        // on the surfaceless platform (MuJoCo draws into its own framebuffer object). The API
        // is bound on every thread that draws (the binding is per thread).
        let ok = unsafe {
            (self.egl.bind_api)(EGL_OPENGL_API) != 0
                && (self.egl.make_current)(
                    self.display,
                    ptr::null_mut(),
                    ptr::null_mut(),
                    self.context,
                ) != 0
        };
        if !ok {
            return Err(failure(self.egl, "eglMakeCurrent"));
        }
        Ok(Current {
            gl: self,
            _here: PhantomData,
        })
    }

    fn release(&self) {
        // SAFETY: unbinding this thread's current OpenGL context from a valid display.
        let ok = unsafe {
            (self.egl.make_current)(
                self.display,
                ptr::null_mut(),
                ptr::null_mut(),
                ptr::null_mut(),
            ) != 0
        };
        // The Send impl relies on the release: a context left current on this thread could
        // not be made current on another.
        assert!(ok, "{}", failure(self.egl, "releasing the EGL context"));
    }

    /// The EGL implementation's vendor string ("Mesa Project").
    pub(super) fn vendor(&self) -> String {
        // SAFETY: the display is initialised; EGL returns a static NUL-terminated string or NULL.
        let s = unsafe { (self.egl.query_string)(self.display, EGL_VENDOR) };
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
            (self.egl.destroy_context)(self.display, self.context);
        }
    }
}
