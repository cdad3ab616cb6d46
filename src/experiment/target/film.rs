//! `simpl render`: a target run's policy as its last checkpoint holds it, filmed offscreen.
//! The first filmed episode is the one the run would collect next; later ones use the next
//! episode indices' random streams with the learner frozen at the checkpoint (the run itself
//! would have updated in between). Nothing is stored, updated or written in the run.

use std::path::{Path, PathBuf};
use std::time::Instant;

use tch::Device;

use super::config::TargetConfig;
use super::env::make_env;
use super::run::TargetRun;
use super::{Artefacts, EpisodeRow, TargetError};
use crate::env::any::AnyEnv;
use crate::env::maze::{ANT_CELL_SIZE, PARTICLE_OFFSET, PointMassPhysics, maze_paint};
use crate::env::{BoxSpace, Env, EnvError, Info, Step};
use crate::mujoco::{Camera, Frame, Marker, MujocoError, RenderSettings, Renderer};
use crate::nn::one_torch_thread;
use crate::resumable::{Resumable, ResumeError, read_run_config};
use crate::video::{VideoError, VideoWriter};

/// What to film and how.
#[derive(Debug, Clone, PartialEq)]
pub struct FilmSettings {
    /// Episodes to film, one after the other.
    pub episodes: usize,
    /// Frame width in pixels.
    pub width: usize,
    /// Frame height in pixels.
    pub height: usize,
    /// A frame every `every` low-level steps (and of the reset state and the last step).
    pub every: usize,
    /// Playback frames per second.
    pub fps: f64,
    /// The camera; `None` for the environment's ([`default_look`]).
    pub camera: Option<Camera>,
}

/// One filmed episode.
#[derive(Debug, Clone, PartialEq)]
pub struct FilmedEpisode {
    /// Its row, as the run would have logged it (before any update).
    pub row: EpisodeRow,
    /// Frames it contributed.
    pub frames: usize,
}

/// A finished film.
#[derive(Debug, Clone, PartialEq)]
pub struct Film {
    /// The video written.
    pub path: PathBuf,
    /// The filmed episodes, in order.
    pub episodes: Vec<FilmedEpisode>,
    /// Seconds spent rendering frames (MuJoCo's scene update, drawing and read-back).
    pub render_seconds: f64,
}

impl Film {
    /// Frames in the video.
    pub fn frames(&self) -> usize {
        self.episodes.iter().map(|e| e.frames).sum()
    }
}

/// Why a run could not be filmed.
#[derive(Debug, thiserror::Error)]
pub enum FilmError {
    /// The run's learner could not be built or an episode failed.
    #[error(transparent)]
    Target(#[from] TargetError),
    /// The directory is not a target run, or its checkpoint cannot be read.
    #[error(transparent)]
    Run(#[from] ResumeError),
    /// Offscreen rendering failed.
    #[error(transparent)]
    Render(#[from] MujocoError),
    /// The video could not be written.
    #[error(transparent)]
    Video(#[from] VideoError),
    /// A setting is unusable.
    #[error("render settings: {0}")]
    Settings(String),
    /// The run has no checkpoint to film (a published report keeps none).
    #[error("{path} does not exist: film a run directory with a checkpoint (reports keep none)")]
    NoCheckpoint {
        /// Where the checkpoint was looked for.
        path: PathBuf,
    },
}

/// How an environment is filmed: its camera, recoloured geoms and markers.
#[derive(Debug, Clone, PartialEq)]
pub struct Look {
    /// Where the picture is taken from.
    pub camera: Camera,
    /// Geoms recoloured for legibility (the physics model is untouched).
    pub paint: Vec<(usize, [f32; 4])>,
    /// Markers drawn into every frame (the maze's goal).
    pub markers: Vec<Marker>,
    /// The geom groups drawn.
    pub geom_groups: [bool; 6],
}

const WALL: [f32; 4] = [0.18, 0.2, 0.26, 1.0];
const FLOOR: [f32; 4] = [0.86, 0.86, 0.82, 1.0];
const AGENT: [f32; 4] = [0.85, 0.15, 0.1, 1.0];
const GOAL: [f32; 4] = [0.1, 0.65, 0.2, 0.8];

/// The environment's look: the maze from straight above (dark walls, light floor, the agent
/// red, its goal a green disk of the success radius), the kitchen in its own colours from
/// D4RL's viewer pose (distance 2.2, azimuth 70°, elevation −35°, looking at (−0.2, 0.5, 2.0)).
/// `None` for the lightweight maze, which has no MuJoCo scene to draw.
pub fn default_look(env: &AnyEnv) -> Option<Look> {
    Some(match env {
        AnyEnv::LightMaze(_) => return None,
        AnyEnv::Maze(maze) => {
            let paint = maze_paint(maze.scene().data().model(), FLOOR, AGENT, WALL);
            let task = maze.task();
            let goal = [
                task.goal[0] + PARTICLE_OFFSET[0],
                task.goal[1] + PARTICLE_OFFSET[1],
                -0.09,
            ];
            // Cell (r, c) is centred at world (r + 1, c + 1); the whole layout fills the
            // frame's height under MuJoCo's default 45° field of view.
            let layout = maze.layout();
            let (rows, cols) = (layout.rows() as f64, layout.cols() as f64);
            let half = rows.max(cols) / 2.0 + 0.3;
            Look {
                camera: Camera::Free {
                    lookat: [(rows + 1.0) / 2.0, (cols + 1.0) / 2.0, 0.0],
                    distance: half / (22.5f64).to_radians().tan(),
                    azimuth: 90.0,
                    elevation: -90.0,
                },
                paint,
                markers: vec![Marker {
                    pos: goal,
                    radius: task.success_radius,
                    rgba: GOAL,
                }],
                geom_groups: [true; 6],
            }
        }
        AnyEnv::Ant(ant) => {
            // Straight down on the middle of the layout, far enough for its longer side.
            let (rows, cols) = ant.shape();
            let frame = ant.frame();
            let [x, y] = frame.point([(rows as f64 - 1.0) / 2.0, (cols as f64 - 1.0) / 2.0]);
            let half = ANT_CELL_SIZE * rows.max(cols) as f64 / 2.0 + 0.5;
            let goal = ant.goal();
            Look {
                camera: Camera::Free {
                    lookat: [x, y, 0.0],
                    distance: half / (22.5f64).to_radians().tan(),
                    azimuth: 90.0,
                    elevation: -90.0,
                },
                paint: Vec::new(),
                markers: vec![Marker {
                    pos: [goal[0], goal[1], 0.05],
                    radius: ant.task().success_radius,
                    rgba: GOAL,
                }],
                geom_groups: [true; 6],
            }
        }
        AnyEnv::Kitchen(kitchen) => Look {
            camera: Camera::Free {
                lookat: [-0.2, 0.5, 2.0],
                distance: 2.2,
                azimuth: 70.0,
                elevation: -35.0,
            },
            paint: Vec::new(),
            markers: Vec::new(),
            // The primitive scene is drawn by its collision shapes (groups 3 and 4), the mesh
            // scene by its visual meshes.
            geom_groups: if kitchen.scene().kind.is_primitive() {
                [true; 6]
            } else {
                [true, true, true, false, false, false]
            },
        },
    })
}

/// Films `settings.episodes` episodes of the run in `dir` (a target-run directory with a
/// checkpoint) into `out` (`.gif` or `.mp4`), from the artefacts its method needs.
pub fn film_target_run(
    dir: &Path,
    artefacts: Artefacts<'_>,
    settings: &FilmSettings,
    out: &Path,
    device: Device,
) -> Result<Film, FilmError> {
    if settings.episodes == 0 || settings.every == 0 {
        return Err(FilmError::Settings(format!(
            "episodes {} and every {} must both be at least 1",
            settings.episodes, settings.every
        )));
    }
    let (config, seed) = read_run_config::<TargetConfig>(dir)?;
    one_torch_thread();
    let mut env = make_env(&config)?;
    let Some(mut look) = default_look(&env) else {
        return Err(FilmError::Settings(
            "the run's maze is the lightweight simulator, which has no MuJoCo scene to render; film a run in MuJoCo physics".into(),
        ));
    };
    let mut run = TargetRun::new(&config, &env, artefacts, device)?;
    let run_dir = Resumable::reader(dir, &config, seed)?;
    let Some(restored) = run_dir.peek::<TargetConfig, EpisodeRow>()? else {
        return Err(FilmError::NoCheckpoint {
            path: run_dir.checkpoint_path(),
        });
    };
    if restored.is_sealed() {
        return Err(ResumeError::SealedState {
            path: run_dir.checkpoint_path(),
        }
        .into());
    }
    run.restore(&run_dir, restored)?;
    if let Some(camera) = &settings.camera {
        look.camera = camera.clone();
    }
    let render = RenderSettings {
        paint: look.paint.clone(),
        geom_groups: look.geom_groups,
        ..RenderSettings::new(settings.width, settings.height)
    };
    let physics = env.physics().expect("a scene with a look is a MuJoCo one");
    let mut renderer = Renderer::new(physics.model(), render)?;
    let mut video = VideoWriter::create(out, settings.fps)?;
    let start = run.rows.len();
    let mut episodes = Vec::with_capacity(settings.episodes);
    let mut render_seconds = 0.0;
    for episode in start..start + settings.episodes {
        let caption = format!(
            "{:?} task {} seed {} ep {episode}",
            config.method, config.task, config.seed
        );
        let mut filming = Filming {
            env: &mut env,
            renderer: &mut renderer,
            look: &look,
            every: settings.every,
            caption,
            steps: 0,
            frames: Vec::new(),
            render_seconds: 0.0,
        };
        let row = run.evaluate(&mut filming, episode)?;
        render_seconds += filming.render_seconds;
        let frames = std::mem::take(&mut filming.frames);
        for frame in &frames {
            video.push(frame)?;
        }
        episodes.push(FilmedEpisode {
            row,
            frames: frames.len(),
        });
    }
    let path = video.finish()?;
    Ok(Film {
        path,
        episodes,
        render_seconds,
    })
}

/// The run's environment, rendering a frame after reset, every `every` steps and at the end.
struct Filming<'a> {
    env: &'a mut AnyEnv,
    renderer: &'a mut Renderer,
    look: &'a Look,
    every: usize,
    caption: String,
    steps: usize,
    frames: Vec<Frame>,
    render_seconds: f64,
}

impl Filming<'_> {
    fn shoot(&mut self, info: &Info, done: bool) -> Result<(), MujocoError> {
        let mut text = format!("{}\nstep {}", self.caption, self.steps);
        if let Some(d) = info.goal_distance {
            text.push_str(&format!(", goal {d:.1} m"));
        }
        if !info.completed.is_empty() {
            let names: Vec<&str> = info.completed.iter().map(|(n, _)| *n).collect();
            text.push_str(&format!("\ndone: {}", names.join(", ")));
        }
        if done {
            text.push_str(if info.success {
                "\nsuccess"
            } else {
                "\nno success"
            });
        }
        // The maze's agent is 2 px wide in an overview: a halo marks where it is.
        let mut markers = self.look.markers.clone();
        if let AnyEnv::Maze(maze) = &*self.env {
            let [x, y] = maze.scene().position();
            markers.push(Marker {
                pos: [x + PARTICLE_OFFSET[0], y + PARTICLE_OFFSET[1], 0.3],
                radius: 0.3,
                rgba: AGENT,
            });
        }
        let t = Instant::now();
        let frame = self.renderer.render(
            self.env.physics().expect("checked when the film started"),
            &self.look.camera,
            &markers,
            Some(&text),
        )?;
        self.render_seconds += t.elapsed().as_secs_f64();
        self.frames.push(frame);
        Ok(())
    }
}

impl Env for Filming<'_> {
    fn observation_space(&self) -> &BoxSpace {
        self.env.observation_space()
    }

    fn action_space(&self) -> &BoxSpace {
        self.env.action_space()
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f64>, Info), EnvError> {
        let (obs, info) = self.env.reset(seed)?;
        self.steps = 0;
        self.shoot(&info, false)?;
        Ok((obs, info))
    }

    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        let step = self.env.step(action)?;
        self.steps += 1;
        if self.steps.is_multiple_of(self.every) || step.done() {
            self.shoot(&step.info, step.done())?;
        }
        Ok(step)
    }
}
