//! The frozen skill artefact that phases 2 and 3 build on: the decoder and the prior with
//! their sizes, in one safetensors file, used in inference mode (BatchNorm running statistics,
//! no gradients).
//!
//! A *flat* artefact (header `decoder = identity`, horizon 1, z = the action, no decoder
//! layers) holds a behaviour-cloning policy p(a | s) as its prior: SiMPL's machinery then runs
//! over raw actions regularised toward it (the paper's BC+PEARL). Its decoder passes z through
//! (the environments clip actions to their box).
//!
//! An *image* artefact (header `image_*` sizes, SPiRL's image maze) also holds the
//! convolutional encoders of the decoder and the prior; it sees a state through the stacked
//! views [`ImageInput`] draws from it, so it acts only once it knows the maze
//! ([`FrozenSkills::set_maze`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use tch::nn::{self, ModuleT};
use tch::{Device, Tensor};

use super::image::ImageInput;
use super::model::{MAX_HORIZON, MAX_LAYERS, MAX_WIDTH, MAX_Z_DIM, SkillModel};
use crate::data::MAX_STEP_DIM;
use crate::env::maze::Layout;
use crate::nn::checkpoint::{CheckpointError, load_into_var_store, load_tensors, save_tensors};
use crate::nn::seeding::seeded;
use crate::nn::{DiagGaussian, SpirlConvEncoder, SpirlMlp};

/// The `kind` entry of a skill artefact's header, checked on load.
pub const ARTEFACT_KIND: &str = "simpl-skills/1";

/// The header's `decoder` value of a flat artefact.
const IDENTITY: &str = "identity";

/// Why a skill artefact could not be written or loaded.
#[derive(Debug, thiserror::Error)]
pub enum FrozenError {
    /// The safetensors file could not be written, read, or loaded into the networks.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// An image artefact was given an environment that is not a point maze.
    #[error("an image skill artefact draws its views of a point maze; this environment is not one")]
    NotAMaze,
    /// The file's header has the wrong `kind`, or a size missing or unparsable.
    #[error("{path} is not a skill artefact: {reason}")]
    NotAnArtefact {
        /// The file that was loaded.
        path: PathBuf,
        /// What is wrong with its header.
        reason: String,
    },
}

/// Sizes stored in the artefact's header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SkillSizes {
    /// Skill horizon K (low-level steps per skill).
    pub horizon: usize,
    /// Dimension of the skill latent z.
    pub z_dim: usize,
    /// State (observation) dimension S.
    pub state_dim: usize,
    /// Action dimension A.
    pub action_dim: usize,
    /// Width of the hidden layers of the decoder and the skill prior.
    pub hidden: usize,
    /// Hidden layers of the skill decoder.
    pub decoder_layers: usize,
    /// Hidden layers of the skill prior.
    pub prior_layers: usize,
    /// Whether the decoder is the identity (a flat, behaviour-cloning artefact).
    pub identity_decoder: bool,
}

impl SkillSizes {
    fn to_metadata(self) -> BTreeMap<String, String> {
        let mut meta = BTreeMap::from([
            ("kind".to_string(), ARTEFACT_KIND.to_string()),
            ("horizon".to_string(), self.horizon.to_string()),
            ("z_dim".to_string(), self.z_dim.to_string()),
            ("state_dim".to_string(), self.state_dim.to_string()),
            ("action_dim".to_string(), self.action_dim.to_string()),
            ("hidden".to_string(), self.hidden.to_string()),
            (
                "decoder_layers".to_string(),
                self.decoder_layers.to_string(),
            ),
            ("prior_layers".to_string(), self.prior_layers.to_string()),
        ]);
        if self.identity_decoder {
            meta.insert("decoder".to_string(), IDENTITY.to_string());
        }
        meta
    }

    fn from_metadata(meta: &BTreeMap<String, String>, path: &Path) -> Result<Self, FrozenError> {
        let bad = |reason: String| FrozenError::NotAnArtefact {
            path: path.to_path_buf(),
            reason,
        };
        if meta.get("kind").map(String::as_str) != Some(ARTEFACT_KIND) {
            return Err(bad(format!(
                "header kind is {:?}, expected {ARTEFACT_KIND:?}",
                meta.get("kind")
            )));
        }
        let get = |key: &str| -> Result<usize, FrozenError> {
            meta.get(key)
                .ok_or_else(|| bad(format!("header has no {key}")))?
                .parse()
                .map_err(|e| bad(format!("header {key}: {e}")))
        };
        let sizes = SkillSizes {
            horizon: get("horizon")?,
            z_dim: get("z_dim")?,
            state_dim: get("state_dim")?,
            action_dim: get("action_dim")?,
            hidden: get("hidden")?,
            decoder_layers: get("decoder_layers")?,
            prior_layers: get("prior_layers")?,
            identity_decoder: match meta.get("decoder").map(String::as_str) {
                None => false,
                Some(IDENTITY) => true,
                Some(other) => {
                    return Err(bad(format!(
                        "header decoder = {other:?}, expected {IDENTITY:?} or none"
                    )));
                }
            },
        };
        if sizes.identity_decoder
            && (sizes.horizon != 1 || sizes.z_dim != sizes.action_dim || sizes.decoder_layers != 0)
        {
            return Err(bad(format!(
                "an identity decoder needs horizon 1, z_dim = action_dim and no decoder layers; the header has horizon {}, z_dim {}, action_dim {}, decoder_layers {}",
                sizes.horizon, sizes.z_dim, sizes.action_dim, sizes.decoder_layers
            )));
        }
        // The sizes build the networks before any tensor is checked against them.
        for (key, v, most) in [
            ("horizon", sizes.horizon, MAX_HORIZON),
            ("z_dim", sizes.z_dim, MAX_Z_DIM),
            ("state_dim", sizes.state_dim, MAX_STEP_DIM),
            ("action_dim", sizes.action_dim, MAX_STEP_DIM),
            ("hidden", sizes.hidden, MAX_WIDTH),
            ("decoder_layers", sizes.decoder_layers, MAX_LAYERS),
            ("prior_layers", sizes.prior_layers, MAX_LAYERS),
        ] {
            let none_allowed = key == "decoder_layers" && sizes.identity_decoder;
            if (v == 0 && !none_allowed) || v > most {
                return Err(bad(format!("header {key} = {v}, expected 1..={most}")));
            }
        }
        Ok(sizes)
    }
}

/// Writes the decoder and prior of a trained model as the frozen artefact.
pub fn export_artefact(model: &SkillModel, path: &Path) -> Result<(), FrozenError> {
    let sizes = SkillSizes {
        horizon: model.config.horizon,
        z_dim: model.config.z_dim,
        state_dim: model.state_dim as usize,
        action_dim: model.action_dim as usize,
        hidden: model.config.hidden,
        decoder_layers: model.config.decoder_layers,
        prior_layers: model.config.prior_layers,
        identity_decoder: false,
    };
    let mut tensors: Vec<(String, Tensor)> = model
        .vs
        .variables()
        .into_iter()
        .filter(|(name, _)| name.starts_with("decoder.") || name.starts_with("prior."))
        .collect();
    tensors.sort_by(|a, b| a.0.cmp(&b.0));
    let mut meta = sizes.to_metadata();
    if let Some(i) = model.config.image {
        meta.extend(image_metadata(&i));
    }
    save_tensors(path, &tensors, &meta)?;
    Ok(())
}

fn image_metadata(i: &ImageInput) -> BTreeMap<String, String> {
    BTreeMap::from([
        ("image_pixels".to_string(), i.pixels.to_string()),
        ("image_span".to_string(), i.span.to_string()),
        ("image_frames".to_string(), i.frames.to_string()),
        ("image_filters".to_string(), i.filters.to_string()),
        ("image_features".to_string(), i.features.to_string()),
    ])
}

/// The image input an artefact's header describes, if any; a partial or invalid one is an
/// error.
fn image_from_metadata(
    meta: &BTreeMap<String, String>,
    path: &Path,
) -> Result<Option<ImageInput>, FrozenError> {
    if !meta.keys().any(|k| k.starts_with("image_")) {
        return Ok(None);
    }
    let bad = |reason: String| FrozenError::NotAnArtefact {
        path: path.to_path_buf(),
        reason,
    };
    let get = |key: &str| -> Result<&String, FrozenError> {
        meta.get(key)
            .ok_or_else(|| bad(format!("header has image sizes but no {key}")))
    };
    let int = |key: &str| -> Result<usize, FrozenError> {
        get(key)?
            .parse()
            .map_err(|e| bad(format!("header {key}: {e}")))
    };
    let input = ImageInput {
        pixels: int("image_pixels")?,
        span: get("image_span")?
            .parse()
            .map_err(|e| bad(format!("header image_span: {e}")))?,
        frames: int("image_frames")?,
        filters: int("image_filters")?,
        features: int("image_features")?,
    };
    input.validate().map_err(|e| bad(format!("header {e}")))?;
    Ok(Some(input))
}

/// The convolutional side of an image artefact.
struct FrozenImage {
    input: ImageInput,
    /// Each step's views, for the decoder.
    steps: SpirlConvEncoder,
    /// The first step's views, for the prior.
    prior: SpirlConvEncoder,
    /// The maze the views are drawn in and the environment's step.
    maze: Option<(Arc<Layout>, f64)>,
}

/// The frozen decoder and prior.
pub struct FrozenSkills {
    vs: nn::VarStore,
    /// The sizes read from the artefact's header.
    pub sizes: SkillSizes,
    /// `None` for the identity decoder of a flat artefact.
    decoder: Option<SpirlMlp>,
    prior: SpirlMlp,
    image: Option<FrozenImage>,
    device: Device,
}

impl FrozenSkills {
    /// Loads the artefact at `path` onto `device`, with its weights frozen.
    pub fn load(path: &Path, device: Device) -> Result<Self, FrozenError> {
        let (tensors, meta) = load_tensors(path)?;
        let sizes = SkillSizes::from_metadata(&meta, path)?;
        let image = image_from_metadata(&meta, path)?;
        if image.is_some() && sizes.identity_decoder {
            return Err(FrozenError::NotAnArtefact {
                path: path.to_path_buf(),
                reason: "a flat artefact has no image input".into(),
            });
        }
        let mut skills = Self::empty(sizes, image, device);
        load_into_var_store(&skills.vs, &tensors, path)?;
        skills.vs.freeze();
        Ok(skills)
    }

    /// The networks of `sizes` with untrained weights (filled by `load` or `duplicate`).
    ///
    /// Building them draws from libtorch's one process-wide generator. The draws are thrown
    /// away, but made outside the lock of `seeded` they would land between the draws of a
    /// network another thread is initialising under it (a target run loading its skills while
    /// the one beside it builds its critics), and that network's weights would depend on the
    /// scheduling. So they are made under the lock too; the seed is arbitrary.
    fn empty(sizes: SkillSizes, image: Option<ImageInput>, device: Device) -> Self {
        seeded(0, || Self::untrained(sizes, image, device))
    }

    fn untrained(sizes: SkillSizes, image: Option<ImageInput>, device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let root = vs.root();
        let image = image.map(|i| {
            let (c, f, g) = (i.channels(), i.features as i64, i.filters as i64);
            FrozenImage {
                input: i,
                steps: SpirlConvEncoder::new(&(&root / "decoder" / "image"), i.pixels, c, g, f),
                prior: SpirlConvEncoder::new(&(&root / "prior" / "image"), i.pixels, c, g, f),
                maze: None,
            }
        });
        // The decoder and the prior see a state, or its views' features.
        let s = image.as_ref().map_or(sizes.state_dim, |i| i.input.features) as i64;
        let (a, z, h) = (
            sizes.action_dim as i64,
            sizes.z_dim as i64,
            sizes.hidden as i64,
        );
        let decoder = (!sizes.identity_decoder)
            .then(|| SpirlMlp::new(&(&root / "decoder"), s + z, h, sizes.decoder_layers, a));
        let prior = SpirlMlp::new(&(&root / "prior"), s, h, sizes.prior_layers, 2 * z);
        FrozenSkills {
            vs,
            sizes,
            decoder,
            prior,
            image,
            device,
        }
    }

    /// An independent copy with the same weights (and maze): libtorch modules are not shared
    /// between threads, so each rollout worker owns one.
    pub fn duplicate(&self) -> Self {
        let mut copy = Self::empty(self.sizes, self.image_input(), self.device);
        copy.vs.copy(&self.vs).expect("same architecture");
        copy.vs.freeze();
        if let (Some(c), Some(i)) = (&mut copy.image, &self.image) {
            c.maze = i.maze.clone();
        }
        copy
    }

    /// The image input, for an image artefact.
    pub fn image_input(&self) -> Option<ImageInput> {
        self.image.as_ref().map(|i| i.input)
    }

    /// Whether the artefact sees images and has not been told its maze yet.
    pub fn needs_maze(&self) -> bool {
        self.image.as_ref().is_some_and(|i| i.maze.is_none())
    }

    /// The maze an image artefact draws its views in, and the environment's step `dt`
    /// (nothing changes for a state artefact).
    pub fn set_maze(&mut self, layout: Arc<Layout>, dt: f64) {
        if let Some(i) = &mut self.image {
            i.maze = Some((layout, dt));
        }
    }

    /// [`FrozenSkills::set_maze`] with `env`'s maze, for an image artefact; an error if `env`
    /// is not a point maze. A state artefact is left as it is.
    pub fn set_maze_of(&mut self, env: &crate::env::any::AnyEnv) -> Result<(), FrozenError> {
        if self.image.is_none() {
            return Ok(());
        }
        let (layout, dt) = env.maze().ok_or(FrozenError::NotAMaze)?;
        self.set_maze(layout, dt);
        Ok(())
    }

    /// What the decoder (`for_prior` false) or the prior sees of states [N, S].
    fn input(&self, states: &Tensor, for_prior: bool) -> Tensor {
        let Some(image) = &self.image else {
            return states.shallow_clone();
        };
        let (layout, dt) = image.maze.as_ref().expect(
            "an image skill artefact draws views of a maze: call FrozenSkills::set_maze first",
        );
        let s_dim = self.sizes.state_dim;
        let host: Vec<f32> = states
            .to_device(Device::Cpu)
            .to_kind(tch::Kind::Float)
            .flatten(0, -1)
            .try_into()
            .expect("f32 states");
        let views = image
            .input
            .images(&host, s_dim, *dt, |_| layout.as_ref(), self.device);
        let encoder = if for_prior {
            &image.prior
        } else {
            &image.steps
        };
        encoder.forward_t(&views, false)
    }

    /// The device the networks live on.
    pub fn device(&self) -> Device {
        self.device
    }

    /// p(z | s) for states [N, S].
    ///
    /// # Panics
    /// For an image artefact not yet told its maze ([`FrozenSkills::needs_maze`]): every
    /// caller that builds its environments sets it first ([`FrozenSkills::set_maze_of`]).
    pub fn prior(&self, states: &Tensor) -> DiagGaussian {
        tch::no_grad(|| {
            let x = self.input(states, true);
            DiagGaussian::from_params(&self.prior.forward_t(&x, false))
        })
    }

    /// The decoder's action for states [N, S] and skills [N, Z]: deterministic (z itself for
    /// a flat artefact).
    ///
    /// # Panics
    /// As [`FrozenSkills::prior`], for an image artefact with no maze.
    pub fn decode(&self, states: &Tensor, z: &Tensor) -> Tensor {
        match &self.decoder {
            Some(d) => tch::no_grad(|| {
                let x = self.input(states, false);
                d.forward_t(&Tensor::cat(&[&x, z], -1), false)
            }),
            None => z.detach().copy(),
        }
    }

    /// Writes a flat artefact: the behaviour-cloning policy p(a | s) (a `SpirlMlp` built under
    /// `prior` in `vs`, `prior_layers` hidden layers of `hidden`) as the prior, the identity as
    /// the decoder.
    pub fn export_flat(
        vs: &nn::VarStore,
        state_dim: usize,
        action_dim: usize,
        hidden: usize,
        prior_layers: usize,
        path: &Path,
    ) -> Result<(), FrozenError> {
        let sizes = SkillSizes {
            horizon: 1,
            z_dim: action_dim,
            state_dim,
            action_dim,
            hidden,
            decoder_layers: 0,
            prior_layers,
            identity_decoder: true,
        };
        let mut tensors: Vec<(String, Tensor)> = vs
            .variables()
            .into_iter()
            .filter(|(name, _)| name.starts_with("prior."))
            .collect();
        tensors.sort_by(|a, b| a.0.cmp(&b.0));
        save_tensors(path, &tensors, &sizes.to_metadata())?;
        Ok(())
    }
}
