//! The agent-centred maze image: MuJoCo's rendering of the physics scene against the pure-Rust
//! rasteriser of the layout, pixel by pixel.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use simpl::env::maze::{
    AgentView, Layout, MazeTask, PARTICLE_OFFSET, PointMazeEnv, RandomLayout, Shade,
};
use simpl::mujoco::Renderer;

/// Where the two images disagree, and how many pixels were compared.
struct Comparison {
    /// Pixels whose shades differ.
    off: usize,
    /// Differing pixels whose centre lies more than 0.6 px from any edge of the scene (a
    /// wall's border or the agent's): rasterisation rules may round an edge pixel either way,
    /// nothing else may differ.
    off_inside: usize,
    /// Pixels of each shade in the rasterised image (wall, floor, agent).
    counts: [usize; 3],
    pixels: usize,
}

/// Renders and rasterises the view with the agent at qpos `pos`.
fn compare(layout: &Arc<Layout>, view: &AgentView, positions: &[[f64; 2]]) -> Vec<Comparison> {
    let mut env = PointMazeEnv::new(layout.clone(), MazeTask::simpl([10.0, 5.0])).unwrap();
    let model = env.scene().data().model().clone();
    let mut renderer = Renderer::new(&model, view.render_settings(&model)).unwrap();
    let px = view.span / view.pixels as f64;
    positions
        .iter()
        .map(|&pos| {
            env.reset_to(pos, [0.0, 0.0]).unwrap();
            let agent = [pos[0] + PARTICLE_OFFSET[0], pos[1] + PARTICLE_OFFSET[1]];
            let frame = renderer
                .render(env.scene().data(), &view.camera(agent), &[], None)
                .unwrap();
            assert_eq!((frame.width, frame.height), (view.pixels, view.pixels));
            let raster = view.rasterise(layout, agent);
            let mut c = Comparison {
                off: 0,
                off_inside: 0,
                counts: [0; 3],
                pixels: view.pixels * view.pixels,
            };
            for row in 0..view.pixels {
                for col in 0..view.pixels {
                    let i = (row * view.pixels + col) * 3;
                    let drawn = Shade::of_rendered(frame.pixel(col, row));
                    let ours = Shade::of_rendered([raster[i], raster[i + 1], raster[i + 2]]);
                    c.counts[ours as usize] += 1;
                    if drawn == ours {
                        continue;
                    }
                    c.off += 1;
                    let p = view.pixel_centre(agent, col, row);
                    let d = 0.6 * px;
                    let near_edge = [[d, 0.0], [-d, 0.0], [0.0, d], [0.0, -d]].iter().any(|o| {
                        AgentView::shade_at(layout, agent, [p[0] + o[0], p[1] + o[1]]) != ours
                    });
                    if !near_edge {
                        c.off_inside += 1;
                        eprintln!(
                            "pos {pos:?}: pixel ({col}, {row}) at world {p:?} drawn {drawn:?}, rasterised {ours:?}, rendered RGB {:?}",
                            frame.pixel(col, row)
                        );
                    }
                }
            }
            c
        })
        .collect()
}

/// `n` agent positions (qpos) drawn uniformly over the layout's free cells.
fn free_positions(layout: &Layout, n: usize, seed: u64) -> Vec<[f64; 2]> {
    let free = layout.free_cells();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let (r, c) = free[rng.random_range(0..free.len())];
            // Cell (r, c) is centred at world (r + 1, c + 1): qpos = world − offset.
            [
                r as f64 + 1.0 - PARTICLE_OFFSET[0] + rng.random_range(-0.35..0.35),
                c as f64 + 1.0 - PARTICLE_OFFSET[1] + rng.random_range(-0.35..0.35),
            ]
        })
        .collect()
}

fn assert_agree(what: &str, comparisons: &[Comparison], must_see_agent: bool) {
    for (k, c) in comparisons.iter().enumerate() {
        assert_eq!(
            c.off_inside, 0,
            "{what} #{k}: pixels away from any edge differ"
        );
        assert!(
            (c.off as f64) <= 0.05 * c.pixels as f64,
            "{what} #{k}: {} of {} pixels differ",
            c.off,
            c.pixels
        );
        if must_see_agent {
            assert!(c.counts[Shade::Agent as usize] > 0, "{what} #{k}: no agent");
        }
    }
    // Views that show only floor (or only wall) would agree vacuously.
    let walls: usize = comparisons.iter().map(|c| c.counts[0]).sum();
    let floor: usize = comparisons.iter().map(|c| c.counts[1]).sum();
    let all: usize = comparisons.iter().map(|c| c.pixels).sum();
    assert!(
        walls > all / 10 && floor > all / 10,
        "{what}: walls {walls}, floor {floor} of {all}"
    );
}

#[test]
fn the_rendered_view_and_the_rasterised_view_agree_pixel_by_pixel() {
    let simpl = Arc::new(Layout::simpl());
    let view = AgentView::default();
    // The agent lies between the central pixel centres: not drawn at this scale.
    let default = compare(&simpl, &view, &free_positions(&simpl, 12, 1));
    assert!(default.iter().all(|c| c.counts[Shade::Agent as usize] == 0));
    assert_agree("SiMPL maze", &default, false);
    // Closer in: the agent's disk spans several pixels.
    let close = AgentView {
        pixels: 32,
        span: 2.0,
    };
    assert_agree(
        "SiMPL maze, 2 m view",
        &compare(&simpl, &close, &free_positions(&simpl, 6, 2)),
        true,
    );
    // A random layout, and a view from its first free cell (row-major), near the corner,
    // that sees past the layout (the floor goes on there).
    let random = Arc::new(RandomLayout::default().sample(7).unwrap());
    let mut positions = free_positions(&random, 6, 3);
    let (r, c) = random.free_cells()[0];
    positions.push([
        r as f64 + 1.0 - PARTICLE_OFFSET[0],
        c as f64 + 1.0 - PARTICLE_OFFSET[1],
    ]);
    assert_agree("random layout", &compare(&random, &view, &positions), false);
}

#[test]
fn the_view_follows_the_agent() {
    // Moving the agent one cell along +x shifts the picture by span / pixels · 1 m to the left.
    let layout = Layout::simpl();
    let view = AgentView {
        pixels: 30,
        span: 6.0,
    };
    let (r, c) = layout.free_cells()[17];
    let at = [r as f64 + 1.0, c as f64 + 1.0];
    let a = view.rasterise(&layout, at);
    let b = view.rasterise(&layout, [at[0] + 1.0, at[1]]);
    let shift = 5; // 1 m at 5 px per metre
    let px = |img: &[u8], col: usize, row: usize| {
        let i = (row * view.pixels + col) * 3;
        [img[i], img[i + 1], img[i + 2]]
    };
    let mut compared = 0;
    for row in 0..view.pixels {
        for col in 0..view.pixels - shift {
            // Away from the agent, which stays in the centre.
            let centre = view.pixels as f64 / 2.0;
            if (col as f64 - centre).abs() < 3.0 && (row as f64 - centre).abs() < 3.0 {
                continue;
            }
            if (col as f64 + shift as f64 - centre).abs() < 3.0 && (row as f64 - centre).abs() < 3.0
            {
                continue;
            }
            assert_eq!(px(&b, col, row), px(&a, col + shift, row), "({col}, {row})");
            compared += 1;
        }
    }
    assert!(compared > 600);
}
