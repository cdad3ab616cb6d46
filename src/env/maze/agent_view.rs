//! The agent-centred top-down image of a maze (SPiRL's image maze observes 32 × 32 pixels
//! centred on the agent): drawn by MuJoCo's renderer from the physics scene, or by a pure-Rust
//! rasteriser of the layout, its lightweight counterpart. Both paint walls, floor and agent
//! in the same three colours; `tests/agent_view.rs` compares them pixel by pixel. At the
//! default scale the agent (radius 0.1 m) lies between the four central pixel centres, so
//! neither draws it: the view is centred on it, so its pixels would say nothing anyway.
//!
//! Geometry (the point maze's MJCF): wall cell (r, c) is a box of half-size 0.5 × 0.5 × 0.2
//! centred at world (r + 1, c + 1, 0); the agent is a sphere of radius 0.1 at z = 0; the floor
//! is at z = −0.1. Image right is world +x, image up world +y.

use crate::mujoco::{Camera, Model, ObjKind, RenderSettings};

use super::layout::Layout;
use super::point::WALL_HALF_SIZE;

/// Wall colour (RGB): blue, told apart from the floor and the agent by hue under any light.
pub const WALL_RGB: [u8; 3] = [40, 60, 170];
/// Floor colour (RGB): light grey.
pub const FLOOR_RGB: [u8; 3] = [200, 200, 200];
/// Agent colour (RGB): red.
pub const AGENT_RGB: [u8; 3] = [220, 40, 40];
/// The agent's radius (the point maze's sphere).
pub const AGENT_RADIUS: f64 = 0.1;

/// Height of the camera above the wall tops: far enough that MuJoCo's perspective camera is
/// nearly orthographic (a wall's side shows at most 0.3 · 4.3 / 50 m ≈ 0.14 px at the corners
/// of the default view).
const CAMERA_HEIGHT: f64 = 50.0;

/// What the agent sees: `pixels` × `pixels` RGB, `span` metres a side, centred on the agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentView {
    /// Pixels a side.
    pub pixels: usize,
    /// Metres a side (the maze's cells are 1 m).
    pub span: f64,
}

impl Default for AgentView {
    /// 32 pixels over 6 cells: the agent sees three cells each way, about one skill's reach.
    fn default() -> Self {
        AgentView {
            pixels: 32,
            span: 6.0,
        }
    }
}

/// What a pixel shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shade {
    /// A wall's top.
    Wall,
    /// The floor (also beyond the layout, where the ground plane goes on).
    Floor,
    /// The agent.
    Agent,
}

impl Shade {
    /// Its colour.
    pub fn rgb(self) -> [u8; 3] {
        match self {
            Shade::Wall => WALL_RGB,
            Shade::Floor => FLOOR_RGB,
            Shade::Agent => AGENT_RGB,
        }
    }

    /// The shade of a rendered pixel, by hue: lighting scales the painted colours but keeps
    /// blue walls blue and the red agent red.
    pub fn of_rendered(p: [u8; 3]) -> Shade {
        let [r, g, b] = p.map(i32::from);
        if r > g + 60 && r > b + 60 {
            Shade::Agent
        } else if b > r + 40 && b > g + 40 {
            Shade::Wall
        } else {
            Shade::Floor
        }
    }
}

impl AgentView {
    /// The world point at the centre of pixel (`col`, `row`) when the agent is at `agent`
    /// (world x, y).
    pub fn pixel_centre(&self, agent: [f64; 2], col: usize, row: usize) -> [f64; 2] {
        let n = self.pixels as f64;
        [
            agent[0] + ((col as f64 + 0.5) / n - 0.5) * self.span,
            agent[1] + (0.5 - (row as f64 + 0.5) / n) * self.span,
        ]
    }

    /// What the world point `p` shows from above, the agent at `agent`.
    pub fn shade_at(layout: &Layout, agent: [f64; 2], p: [f64; 2]) -> Shade {
        // Cell (r, c) covers world x in r + 1 ± 0.5 and y in c + 1 ± 0.5; a wall's top
        // (z 0.2) hides the agent (top at z 0.1) should it overlap one.
        let [hx, hy, _] = WALL_HALF_SIZE;
        debug_assert!(hx == 0.5 && hy == 0.5, "wall boxes fill their cells");
        let (r, c) = ((p[0] - 1.0).round(), (p[1] - 1.0).round());
        let inside = r >= 0.0 && c >= 0.0 && r < layout.rows() as f64 && c < layout.cols() as f64;
        if inside && !layout.is_free(r as i64, c as i64) {
            Shade::Wall
        } else if (p[0] - agent[0]).hypot(p[1] - agent[1]) <= AGENT_RADIUS {
            Shade::Agent
        } else {
            Shade::Floor
        }
    }

    /// The lightweight image: each pixel the shade at its centre (row-major from the top
    /// left, RGB).
    pub fn rasterise(&self, layout: &Layout, agent: [f64; 2]) -> Vec<u8> {
        let mut rgb = Vec::with_capacity(self.pixels * self.pixels * 3);
        for row in 0..self.pixels {
            for col in 0..self.pixels {
                let p = self.pixel_centre(agent, col, row);
                rgb.extend_from_slice(&Self::shade_at(layout, agent, p).rgb());
            }
        }
        rgb
    }

    /// SPiRL's image observation of the point-maze state `[x, y, vx, vy, ..]` (qpos
    /// coordinates, as the environment observes it): `frames` views stacked oldest first on the
    /// channel axis, appended to `out` as `frames · 3 × pixels × pixels` values in [−1, 1]
    /// (channel-major; a channel value v becomes v / 127.5 − 1, SPiRL's `img · 2 − 1`).
    ///
    /// Frame j is taken where the particle was `frames − 1 − j` steps of `dt` before, at
    /// position − (frames − 1 − j) · dt · velocity: for SPiRL's two frames that is exactly the
    /// previous step's position under MuJoCo's Euler integrator (q_t = q_{t−1} + dt · v_t), so
    /// the image is a function of the state and replay buffers keep states, not pixels.
    pub fn stacked_frames_into(
        &self,
        layout: &Layout,
        state: &[f32],
        frames: usize,
        dt: f64,
        out: &mut Vec<f32>,
    ) {
        assert!(state.len() >= 4, "a point-maze state is [x, y, vx, vy]");
        let [x, y, vx, vy] = [0, 1, 2, 3].map(|i| f64::from(state[i]));
        let n = self.pixels;
        let plane = n * n;
        for j in 0..frames {
            let back = (frames - 1 - j) as f64 * dt;
            let agent = [
                x - back * vx + super::point::PARTICLE_OFFSET[0],
                y - back * vy + super::point::PARTICLE_OFFSET[1],
            ];
            let first = out.len();
            out.resize(first + 3 * plane, 0.0);
            let frame = &mut out[first..];
            self.draw_values(layout, agent, frame);
        }
    }

    /// One view as [`AgentView::shade_at`] shades each pixel centre, written channel-major as
    /// values v / 127.5 − 1 into `frame` (3 × pixels²). The same arithmetic, hoisted: a
    /// pixel's x and its cell row depend only on its column, y and the cell column only on its
    /// row, and the agent's disk is tested only within its bounding square.
    fn draw_values(&self, layout: &Layout, agent: [f64; 2], frame: &mut [f32]) {
        let n = self.pixels;
        let plane = n * n;
        let value = |s: Shade| s.rgb().map(|v| f32::from(v) / 127.5 - 1.0);
        let shades = [Shade::Wall, Shade::Floor, Shade::Agent].map(value);
        let (rows, cols) = (layout.rows() as f64, layout.cols() as f64);
        // Per column: the pixel's x and its cell row, if inside the layout.
        let xs: Vec<(f64, Option<i64>)> = (0..n)
            .map(|col| {
                let x = self.pixel_centre(agent, col, 0)[0];
                let r = (x - 1.0).round();
                (x, (r >= 0.0 && r < rows).then_some(r as i64))
            })
            .collect();
        for row in 0..n {
            let y = self.pixel_centre(agent, 0, row)[1];
            let c = (y - 1.0).round();
            let c = (c >= 0.0 && c < cols).then_some(c as i64);
            let dy = y - agent[1];
            for (col, &(x, r)) in xs.iter().enumerate() {
                let wall = matches!((r, c), (Some(r), Some(c)) if !layout.is_free(r, c));
                let dx = x - agent[0];
                let shade = if wall {
                    0
                } else if dx.abs() <= AGENT_RADIUS
                    && dy.abs() <= AGENT_RADIUS
                    && dx.hypot(dy) <= AGENT_RADIUS
                {
                    2
                } else {
                    1
                };
                for (ch, v) in shades[shade].into_iter().enumerate() {
                    frame[ch * plane + row * n + col] = v;
                }
            }
        }
    }

    /// The camera MuJoCo draws this view from: straight down onto the agent from high above,
    /// the wall tops (z = 0.2) in focus.
    pub fn camera(&self, agent: [f64; 2]) -> Camera {
        Camera::Free {
            lookat: [agent[0], agent[1], WALL_HALF_SIZE[2]],
            distance: CAMERA_HEIGHT,
            azimuth: 90.0,
            elevation: -90.0,
        }
    }

    /// How MuJoCo draws it for a point maze `model`: the field of view that spans `span` at the
    /// wall tops, the three colours painted, one sample per pixel (as the rasteriser).
    pub fn render_settings(&self, model: &Model) -> RenderSettings {
        let rgba = |c: [u8; 3]| {
            let [r, g, b] = c.map(|v| f32::from(v) / 255.0);
            [r, g, b, 1.0]
        };
        let paint = maze_paint(model, rgba(FLOOR_RGB), rgba(AGENT_RGB), rgba(WALL_RGB));
        let fovy = 2.0 * (self.span / 2.0 / CAMERA_HEIGHT).atan().to_degrees();
        RenderSettings {
            samples: 0,
            fovy: Some(fovy),
            paint,
            ..RenderSettings::new(self.pixels, self.pixels)
        }
    }
}

/// A point maze `model`'s geoms painted by what they are: the ground `floor`, the agent
/// `agent`, every wall box `wall` (RGBA), as [`RenderSettings::paint`] takes them.
pub fn maze_paint(
    model: &Model,
    floor: [f32; 4],
    agent: [f32; 4],
    wall: [f32; 4],
) -> Vec<(usize, [f32; 4])> {
    (0..model.ngeom())
        .filter_map(|g| {
            let rgba = match model.name(ObjKind::Geom, g)?.as_str() {
                "ground" => floor,
                "particle_geom" => agent,
                n if n.starts_with("wall_") => wall,
                _ => return None,
            };
            Some((g, rgba))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The hoisted drawing gives, value for value, what shading every pixel centre on its own
    /// gives: near walls, on the layout's border and outside it, the agent anywhere. At 32
    /// pixels over 6 m no pixel centre falls within the agent's 0.1 m (the nearest are 0.13 m
    /// off), as in MuJoCo's one-sample rendering; an odd size puts one on it.
    #[test]
    fn drawn_views_are_the_per_pixel_shades() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let odd = AgentView {
            pixels: 33,
            span: 6.0,
        };
        for view in [AgentView::default(), odd] {
            let n = view.pixels;
            for name in ["simpl-seed0", "random20-s3"] {
                let layout = Layout::named(name).unwrap();
                for _ in 0..200 {
                    let agent = [
                        rng.random_range(-2.0..layout.rows() as f64 + 2.0),
                        rng.random_range(-2.0..layout.cols() as f64 + 2.0),
                    ];
                    let mut drawn = vec![0.0f32; 3 * n * n];
                    view.draw_values(&layout, agent, &mut drawn);
                    for row in 0..n {
                        for col in 0..n {
                            let p = view.pixel_centre(agent, col, row);
                            let rgb = AgentView::shade_at(&layout, agent, p).rgb();
                            for (ch, v) in rgb.into_iter().enumerate() {
                                let want = f32::from(v) / 127.5 - 1.0;
                                let got = drawn[ch * n * n + row * n + col];
                                assert_eq!(got.to_bits(), want.to_bits(), "{name} {agent:?}");
                            }
                        }
                    }
                }
            }
        }
        // At SiMPL's start the odd view's centre pixel is the agent's colour.
        let layout = Layout::named("simpl-seed0").unwrap();
        let n = odd.pixels;
        let mut drawn = vec![0.0f32; 3 * n * n];
        let start = super::super::SIMPL_START;
        let world = [0, 1].map(|i| start[i] + super::super::point::PARTICLE_OFFSET[i]);
        odd.draw_values(&layout, world, &mut drawn);
        let red = f32::from(AGENT_RGB[0]) / 127.5 - 1.0;
        assert_eq!(drawn[(n / 2) * n + n / 2], red);
    }
}
