//! Offscreen rendering of a simulation state: MuJoCo's own renderer (`mjv_` scene, `mjr_`
//! OpenGL context) drawing into a headless EGL context ([`super::egl`]), read back as RGB.

use std::ffi::CString;
use std::sync::Arc;

use super::data::Data;
use super::egl::GlContext;
use super::error::{MujocoError, guarded};
use super::ffi;
use super::model::{Model, ObjKind};

/// Where the picture is taken from.
#[derive(Debug, Clone, PartialEq)]
pub enum Camera {
    /// A free camera: looking at `lookat` from `distance` metres, `azimuth` and `elevation`
    /// in degrees (elevation −90 looks straight down, azimuth 90 puts +y up in the image).
    Free {
        /// The point the camera looks at.
        lookat: [f64; 3],
        /// Its distance from that point.
        distance: f64,
        /// Rotation about the vertical axis, degrees.
        azimuth: f64,
        /// Angle above the horizontal, degrees (negative looks down).
        elevation: f64,
    },
    /// The model's default free camera (looking at the centre of its extent), turned to
    /// `azimuth` and `elevation` and moved to `zoom` times its default distance.
    Overview {
        /// Rotation about the vertical axis, degrees.
        azimuth: f64,
        /// Angle above the horizontal, degrees.
        elevation: f64,
        /// Distance as a multiple of MuJoCo's default (1.5 × the model's extent).
        zoom: f64,
    },
    /// A camera defined in the model, by name.
    Fixed(String),
}

/// How a renderer draws.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSettings {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Multisamples of the offscreen buffer (0: none, every pixel one geom's colour).
    pub samples: usize,
    /// Vertical field of view of free cameras, degrees (the model's `visual/global/fovy`
    /// when `None`).
    pub fovy: Option<f64>,
    /// Geoms drawn in another colour than the model gives them: (geom id, RGBA).
    pub paint: Vec<(usize, [f32; 4])>,
    /// Which of the six geom groups are drawn (MuJoCo's default: 0, 1 and 2).
    pub geom_groups: [bool; 6],
    /// Whether sites are drawn (markers of the model's reference points; off by default).
    pub sites: bool,
}

impl RenderSettings {
    /// `width` × `height`, 4 multisamples, the model's field of view.
    pub fn new(width: usize, height: usize) -> Self {
        RenderSettings {
            width,
            height,
            samples: 4,
            fovy: None,
            paint: Vec::new(),
            geom_groups: [true, true, true, false, false, false],
            sites: false,
        }
    }
}

/// A sphere drawn into the scene that is not part of the model (a goal, a visited point).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker {
    /// Its centre, world coordinates.
    pub pos: [f64; 3],
    /// Its radius, metres.
    pub radius: f64,
    /// Its colour.
    pub rgba: [f32; 4],
}

/// An RGB image, rows from top to bottom, 3 bytes a pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `height` rows of `width` RGB pixels, the top row first.
    pub rgb: Vec<u8>,
}

impl Frame {
    /// The pixel at column `x`, row `y` (row 0 at the top).
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }
}

/// MuJoCo's renderer for one model, with an OpenGL context of its own, current only while a
/// call draws (so the renderer can move to another thread between calls).
pub struct Renderer {
    scene: Box<ffi::mjvScene>,
    context: Box<ffi::mjrContext>,
    option: ffi::mjvOption,
    /// A copy of the rendered state: MuJoCo's scene update takes a mutable `mjData`, and the
    /// caller's state is never handed over mutably.
    scratch: Data,
    /// The model with this renderer's offscreen size and field of view.
    model: Arc<Model>,
    /// The model the rendered states belong to: only its states are drawn (the copy's buffers
    /// match its sizes exactly, and its geometry is what the copy shows).
    source: Arc<Model>,
    settings: RenderSettings,
    gl: GlContext,
}

// SAFETY: the scene's and context's buffers are owned by this renderer alone and only touched
// through &mut self, with its GL context current on the calling thread for the call.
unsafe impl Send for Renderer {}

/// Geoms a scene holds at most (the kitchen's visual and collision geoms fit many times).
const MAX_GEOMS: i32 = 10_000;

/// MuJoCo's overlay indexes a 127-entry width table by byte and copies at most 499 bytes of
/// text into a 500-byte buffer: only printable ASCII and newlines go to it, 499 at most.
fn overlay_text(text: &str) -> CString {
    let bytes: Vec<u8> = text
        .bytes()
        .map(|b| {
            if b == b'\n' || (0x20..0x7f).contains(&b) {
                b
            } else {
                b'?'
            }
        })
        .take(499)
        .collect();
    CString::new(bytes).expect("no NUL survives the filter")
}

/// A copy of `model` drawn at another offscreen size and multisampling (`offscreen`: width,
/// height, samples), free-camera field of view, with some geoms recoloured: rendering
/// settings only, it simulates exactly as `model`.
fn render_copy(
    model: &Model,
    offscreen: [i32; 3],
    fovy: Option<f64>,
    paint: &[(usize, [f32; 4])],
) -> Result<Model, MujocoError> {
    if let Some((geom, _)) = paint.iter().find(|(g, _)| *g >= model.ngeom()) {
        return Err(MujocoError::Render(format!(
            "geom {geom} to paint: model {} has {} geoms",
            model.source(),
            model.ngeom()
        )));
    }
    let mut copy = model.deep_copy()?;
    // SAFETY: the copy is owned here and not yet shared; only visual fields change, and every
    // painted geom index was checked against ngeom above.
    unsafe {
        let m = &mut *copy.as_mut_ptr();
        m.vis.global.offwidth = offscreen[0];
        m.vis.global.offheight = offscreen[1];
        m.vis.quality.offsamples = offscreen[2];
        if let Some(f) = fovy {
            m.vis.global.fovy = f as f32;
        }
        for &(geom, rgba) in paint {
            // An rgba only shows on a geom without a material.
            *m.geom_matid.add(geom) = -1;
            std::ptr::copy_nonoverlapping(rgba.as_ptr(), m.geom_rgba.add(4 * geom), 4);
        }
    }
    Ok(copy)
}

impl Renderer {
    /// A renderer of the states of `model` at the given size.
    pub fn new(model: &Arc<Model>, settings: RenderSettings) -> Result<Self, MujocoError> {
        let side = 1..=8192;
        if !side.contains(&settings.width) || !side.contains(&settings.height) {
            return Err(MujocoError::Render(format!(
                "image size {}x{} is outside 1..=8192 pixels a side",
                settings.width, settings.height
            )));
        }
        let gl = GlContext::headless()?;
        let offscreen = [settings.width, settings.height, settings.samples].map(|v| v as i32);
        let copy = Arc::new(render_copy(
            model,
            offscreen,
            settings.fovy,
            &settings.paint,
        )?);
        // Text a tenth of the image's height or less.
        let font = if settings.height >= 480 {
            ffi::mjFONTSCALE_150
        } else {
            ffi::mjFONTSCALE_100
        };
        // SAFETY: the structs are plain C data that MuJoCo's default functions fill in before
        // any use; freeing defaulted ones is a no-op, so `Drop` is right from here on.
        let (scene, context, mut option) = unsafe {
            let mut scene: Box<ffi::mjvScene> = Box::new(std::mem::zeroed());
            let mut context: Box<ffi::mjrContext> = Box::new(std::mem::zeroed());
            let mut option: ffi::mjvOption = std::mem::zeroed();
            ffi::mjv_defaultScene(scene.as_mut());
            ffi::mjr_defaultContext(context.as_mut());
            ffi::mjv_defaultOption(&mut option);
            (scene, context, option)
        };
        for (shown, &on) in option.geomgroup.iter_mut().zip(&settings.geom_groups) {
            *shown = u8::from(on);
        }
        option.sitegroup.fill(u8::from(settings.sites));
        let mut renderer = Renderer {
            scene,
            context,
            option,
            scratch: Data::new(copy.clone())?,
            model: copy,
            source: model.clone(),
            settings,
            gl,
        };
        let r = &mut renderer;
        let m = r.model.as_ptr();
        let (scene, context) = (r.scene.as_mut(), r.context.as_mut());
        let current = r.gl.current()?;
        // SAFETY: the make functions allocate the scene's and context's buffers for this
        // model, the context's GL objects in the GL context current on this thread; on an
        // error, `Drop` frees whatever was made.
        unsafe {
            guarded(|| ffi::mjv_makeScene(m, scene, MAX_GEOMS))?;
            guarded(|| ffi::mjr_makeContext(m, context, font as i32))?;
            guarded(|| ffi::mjr_setBuffer(ffi::mjFB_OFFSCREEN as i32, context))?;
        }
        drop(current);
        let (w, h) = (renderer.settings.width, renderer.settings.height);
        let c = &renderer.context;
        if c.offWidth < w as i32 || c.offHeight < h as i32 {
            return Err(MujocoError::Render(format!(
                "the offscreen buffer is {}x{}, smaller than the {w}x{h} asked for",
                c.offWidth, c.offHeight
            )));
        }
        Ok(renderer)
    }

    /// The OpenGL implementation rendering (EGL's vendor, e.g. "Mesa Project").
    pub fn vendor(&self) -> String {
        self.gl.vendor()
    }

    /// `data`'s state seen from `camera`, with `markers` added to the scene and optional text
    /// in the top-left corner (one line per `\n`).
    pub fn render(
        &mut self,
        data: &Data,
        camera: &Camera,
        markers: &[Marker],
        overlay: Option<&str>,
    ) -> Result<Frame, MujocoError> {
        if !Arc::ptr_eq(data.model(), &self.source) {
            return Err(MujocoError::Render(format!(
                "the state is of model {}, the renderer draws {}",
                data.model().source(),
                self.source.source()
            )));
        }
        if data.is_poisoned() {
            return Err(MujocoError::Poisoned);
        }
        self.scratch.copy_state_from(data)?;
        let mut cam = self.camera(camera)?;
        let (w, h) = (self.settings.width, self.settings.height);
        let viewport = ffi::mjrRect {
            left: 0,
            bottom: 0,
            width: w as i32,
            height: h as i32,
        };
        let text = overlay.map(overlay_text).unwrap_or_default();
        let mut rgb = vec![0u8; 3 * w * h];
        let (model, scratch) = (self.model.as_ptr(), self.scratch.as_mut_ptr());
        let (scene, context, option) = (self.scene.as_mut(), self.context.as_mut(), &self.option);
        let _current = self.gl.current()?;
        // SAFETY: the scene and context were made for this model, the context is current on
        // this thread, markers go only into the scene's free geom slots, the overlay text is
        // what MuJoCo's overlay can take, and `rgb` holds the viewport's 3·w·h bytes (MuJoCo's
        // context packs rows without padding: GL_PACK_ALIGNMENT 1).
        guarded(|| unsafe {
            ffi::mjv_updateScene(
                model,
                scratch,
                option,
                std::ptr::null(),
                &mut cam,
                ffi::mjCAT_ALL as i32,
                scene,
            );
            for m in markers {
                if scene.ngeom >= scene.maxgeom {
                    break;
                }
                let geom = scene.geoms.add(scene.ngeom as usize);
                let size = [m.radius, m.radius, m.radius];
                ffi::mjv_initGeom(
                    geom,
                    ffi::mjGEOM_SPHERE as i32,
                    size.as_ptr(),
                    m.pos.as_ptr(),
                    std::ptr::null(),
                    m.rgba.as_ptr(),
                );
                // Markers stand out whatever the lighting.
                (*geom).emission = 0.5;
                scene.ngeom += 1;
            }
            ffi::mjr_render(viewport, scene, context);
            if overlay.is_some() {
                ffi::mjr_overlay(
                    ffi::mjFONT_NORMAL as i32,
                    ffi::mjGRID_TOPLEFT as i32,
                    viewport,
                    text.as_ptr(),
                    std::ptr::null(),
                    context,
                );
            }
            ffi::mjr_readPixels(rgb.as_mut_ptr(), std::ptr::null_mut(), viewport, context);
        })?;
        // OpenGL's rows run bottom to top.
        let row = 3 * w;
        let flipped = rgb.chunks_exact(row).rev().flatten().copied().collect();
        Ok(Frame {
            width: w,
            height: h,
            rgb: flipped,
        })
    }

    fn camera(&self, camera: &Camera) -> Result<ffi::mjvCamera, MujocoError> {
        // SAFETY: mjv_defaultCamera fills every field of the zeroed struct.
        let mut cam: ffi::mjvCamera = unsafe {
            let mut cam = std::mem::zeroed();
            ffi::mjv_defaultCamera(&mut cam);
            cam
        };
        match camera {
            Camera::Free {
                lookat,
                distance,
                azimuth,
                elevation,
            } => {
                cam.type_ = ffi::mjCAMERA_FREE as i32;
                cam.lookat = *lookat;
                cam.distance = *distance;
                cam.azimuth = *azimuth;
                cam.elevation = *elevation;
            }
            Camera::Overview {
                azimuth,
                elevation,
                zoom,
            } => {
                // SAFETY: the model is valid; the function fills the free camera's fields.
                unsafe { ffi::mjv_defaultFreeCamera(self.model.as_ptr(), &mut cam) };
                cam.azimuth = *azimuth;
                cam.elevation = *elevation;
                cam.distance *= *zoom;
            }
            Camera::Fixed(name) => {
                cam.type_ = ffi::mjCAMERA_FIXED as i32;
                cam.fixedcamid = self.model.id(ObjKind::Camera, name)? as i32;
            }
        }
        Ok(cam)
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        // SAFETY: the context's GL objects belong to this renderer's GL context, made current
        // first; the scene's buffers were allocated by mjv_makeScene. Both are freed once,
        // before the GL context itself is dropped (fields drop after this).
        unsafe {
            if let Ok(_current) = self.gl.current() {
                ffi::mjr_freeContext(self.context.as_mut());
            }
            ffi::mjv_freeScene(self.scene.as_mut());
        }
    }
}
