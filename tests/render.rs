//! Offscreen rendering through the FFI (headless EGL, Mesa's software rasteriser), videos, and
//! `simpl render`'s filming of a target run.

use std::path::Path;
use std::sync::Arc;

use simpl::env::any::AnyEnv;
use simpl::env::kitchen::{
    KitchenConfig, KitchenEnv, KitchenScene, KitchenSceneKind, TaskList, kitchen_scene_model,
};
use simpl::env::maze::{
    Layout, MazeTask, PARTICLE_OFFSET, PointMazeEnv, PointMazeScene, point_maze_model,
};
use simpl::env::{Env, EnvKind};
use simpl::experiment::target::{
    FilmSettings, Method, TargetConfig, default_look, film_target_run, run_target,
};
use simpl::mujoco::{Camera, Frame, Marker, MujocoError, RenderSettings, Renderer};
use simpl::video::{VideoError, VideoWriter, read_png, write_png};
use tch::Device;

/// The SiMPL maze from straight above at `size` pixels a side, painted and without
/// multisampling, as `simpl render` draws it.
fn maze_renderer(size: usize) -> (PointMazeEnv, Renderer, Camera) {
    let layout = Arc::new(Layout::simpl());
    let env = PointMazeEnv::new(layout, MazeTask::simpl([10.0, 5.0])).unwrap();
    let look = default_look(&AnyEnv::Maze(Box::new(
        PointMazeEnv::new(Arc::new(Layout::simpl()), MazeTask::simpl([10.0, 5.0])).unwrap(),
    )))
    .expect("a MuJoCo maze has a look");
    let settings = RenderSettings {
        samples: 0,
        paint: look.paint,
        geom_groups: look.geom_groups,
        ..RenderSettings::new(size, size)
    };
    let renderer = Renderer::new(env.scene().data().model(), settings).unwrap();
    (env, renderer, look.camera)
}

fn luminance(p: [u8; 3]) -> f64 {
    (f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])) / 3.0
}

/// The pixel (column, row) the world point (x, y, z) projects to under the maze's top-down
/// free camera (azimuth 90°, MuJoCo's 45° vertical field of view): image right is world +x,
/// image up world +y (`the_camera_maps_world_axes_as_measured` checks it on rendered markers).
fn top_down_pixel(camera: &Camera, size: usize, x: f64, y: f64, z: f64) -> (f64, f64) {
    let Camera::Free {
        lookat, distance, ..
    } = camera
    else {
        panic!("the maze's camera is a free camera");
    };
    let depth = distance - (z - lookat[2]);
    let scale = (size as f64 / 2.0) / (depth * 22.5f64.to_radians().tan());
    let col = size as f64 / 2.0 + (x - lookat[0]) * scale;
    let row = size as f64 / 2.0 - (y - lookat[1]) * scale;
    (col, row)
}

#[test]
fn the_maze_seen_from_above_has_walls_where_the_layout_has_them() {
    let (mut env, mut renderer, camera) = maze_renderer(200);
    let layout = Layout::simpl();
    // The agent at the centre of a free cell: world (r + 1, c + 1) = qpos + offset.
    let (ar, ac) = (5usize..)
        .flat_map(|r| (5usize..15).map(move |c| (r, c)))
        .find(|&(r, c)| layout.is_free(r as i64, c as i64))
        .unwrap();
    let agent = [ar as f64 + 1.0, ac as f64 + 1.0];
    env.reset_to(
        [agent[0] - PARTICLE_OFFSET[0], agent[1] - PARTICLE_OFFSET[1]],
        [0.0, 0.0],
    )
    .unwrap();
    let frame = renderer
        .render(env.scene().data(), &camera, &[], None)
        .unwrap();
    let (px, py) = top_down_pixel(&camera, 200, agent[0], agent[1], 0.1);
    let p = frame.pixel(px.round() as usize, py.round() as usize);
    assert!(
        p[0] > 2 * p[1].max(p[2]),
        "the agent's pixel is {p:?}, not red"
    );
    let (mut right, mut cells) = (0, 0);
    for r in 0..layout.rows() {
        // The agent's cell is red (checked above).
        for c in (0..layout.cols()).filter(|&c| (r, c) != (ar, ac)) {
            // The centre of the cell's top face (walls are 0.2 m tall), world (r + 1, c + 1).
            let wall = !layout.is_free(r as i64, c as i64);
            let z = if wall { 0.2 } else { -0.1 };
            let (px, py) = top_down_pixel(&camera, 200, r as f64 + 1.0, c as f64 + 1.0, z);
            let dark = luminance(frame.pixel(px as usize, py as usize)) < 110.0;
            cells += 1;
            right += usize::from(dark == wall);
        }
    }
    assert_eq!(right, cells, "cells drawn as the layout has them");
    assert_eq!(cells, layout.rows() * layout.cols() - 1);
}

#[test]
fn the_camera_maps_world_axes_as_measured() {
    // A marker at a known world point lands on the pixel the projection predicts, so the
    // wall test above checks the layout, not a mirrored or transposed image of it.
    let (mut env, mut renderer, camera) = maze_renderer(200);
    env.reset(Some(0)).unwrap();
    for (x, y) in [(4.0, 16.0), (16.0, 4.0), (10.0, 10.0)] {
        let marker = Marker {
            pos: [x, y, 0.5],
            radius: 0.25,
            rgba: [1.0, 0.0, 1.0, 1.0],
        };
        let frame = renderer
            .render(env.scene().data(), &camera, &[marker], None)
            .unwrap();
        let (px, py) = top_down_pixel(&camera, 200, x, y, 0.5);
        let p = frame.pixel(px.round() as usize, py.round() as usize);
        assert!(
            p[0] > 150 && p[1] < 90 && p[2] > 150,
            "marker at world ({x}, {y}) expected at pixel ({px:.0}, {py:.0}), found {p:?} there"
        );
    }
}

/// Channel values of `a` more than 24 levels away from `b`'s.
fn channels_off(a: &Frame, b: &Frame) -> usize {
    assert_eq!((a.width, a.height), (b.width, b.height));
    a.rgb
        .iter()
        .zip(&b.rgb)
        .filter(|(x, y)| x.abs_diff(**y) > 24)
        .count()
}

#[test]
fn a_rendered_frame_of_a_known_state_matches_its_reference_image() {
    // The kitchen at D4RL's init state from `simpl render`'s camera, 80 x 60, no multisampling.
    let model = kitchen_scene_model(KitchenSceneKind::Primitive).unwrap();
    let mut scene = KitchenScene::new(model.clone(), KitchenSceneKind::Primitive).unwrap();
    scene.reset().unwrap();
    let env = KitchenEnv::with_model(
        model.clone(),
        TaskList::Target.tasks()[0].clone(),
        KitchenConfig::default(),
    )
    .unwrap();
    let look = default_look(&AnyEnv::Kitchen(Box::new(env))).expect("the kitchen has a look");
    let settings = RenderSettings {
        samples: 0,
        geom_groups: look.geom_groups,
        ..RenderSettings::new(80, 60)
    };
    let mut renderer = Renderer::new(&model, settings).unwrap();
    let frame = renderer
        .render(&scene.data, &look.camera, &[], None)
        .unwrap();
    let reference =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/render/kitchen-80x60.png");
    if std::env::var_os("SIMPL_BLESS").is_some() {
        write_png(&frame, &reference).unwrap();
    }
    let stored = read_png(&reference).unwrap();
    // Rasterisers may differ by a pixel at edges: at most 1 % of the values.
    let budget = frame.rgb.len() / 100;
    let off = channels_off(&frame, &stored);
    assert!(
        off <= budget,
        "{off} values differ from {}",
        reference.display()
    );
    // The comparison has power: the shoulder turned by 0.2 rad moves the arm off its pixels.
    scene.data.qpos_mut()[0] += 0.2;
    scene.data.forward().unwrap();
    let moved = renderer
        .render(&scene.data, &look.camera, &[], None)
        .unwrap();
    let off = channels_off(&moved, &stored);
    assert!(
        off > 3 * budget,
        "a turned shoulder differs in only {off} values"
    );
}

#[test]
fn rendering_refuses_what_it_cannot_draw() {
    let model = point_maze_model(&Layout::simpl()).unwrap();
    let bad = Renderer::new(&model, RenderSettings::new(0, 10));
    assert!(matches!(bad, Err(MujocoError::Render(m)) if m.contains("0x10")));
    let painted = RenderSettings {
        paint: vec![(model.ngeom(), [1.0; 4])],
        ..RenderSettings::new(8, 8)
    };
    assert!(
        matches!(Renderer::new(&model, painted), Err(MujocoError::Render(m)) if m.contains("geom"))
    );

    let mut renderer = Renderer::new(&model, RenderSettings::new(16, 16)).unwrap();
    let other = point_maze_model(&Layout::named("umaze").unwrap()).unwrap();
    let scene = PointMazeScene::new(other).unwrap();
    let camera = Camera::Overview {
        azimuth: 90.0,
        elevation: -90.0,
        zoom: 1.0,
    };
    let err = renderer
        .render(scene.data(), &camera, &[], None)
        .unwrap_err();
    assert!(err.to_string().contains("the renderer draws"), "{err}");
    let own = PointMazeScene::new(model.clone()).unwrap();
    let missing = renderer.render(own.data(), &Camera::Fixed("nope".into()), &[], None);
    assert!(matches!(
        missing,
        Err(MujocoError::UnknownName { kind: "camera", .. })
    ));
    // Text MuJoCo's overlay cannot take as it is (non-ASCII, over its 500-byte buffer) is
    // drawn filtered and cut, not passed through.
    let long = format!("45° — {}", "x".repeat(2000));
    let frame = renderer
        .render(own.data(), &camera, &[], Some(&long))
        .unwrap();
    assert_eq!(frame.rgb.len(), 16 * 16 * 3);
}

#[test]
fn a_renderer_moves_between_threads() {
    let model = point_maze_model(&Layout::simpl()).unwrap();
    let mut renderer = Renderer::new(&model, RenderSettings::new(32, 32)).unwrap();
    let scene = PointMazeScene::new(model.clone()).unwrap();
    let camera = Camera::Overview {
        azimuth: 90.0,
        elevation: -90.0,
        zoom: 1.0,
    };
    let here = renderer.render(scene.data(), &camera, &[], None).unwrap();
    let away = camera.clone();
    let (there, renderer) = std::thread::spawn(move || {
        let frame = renderer.render(scene.data(), &away, &[], None).unwrap();
        (frame, renderer)
    })
    .join()
    .unwrap();
    assert_eq!(here, there);
    let mut renderer = renderer;
    let scene = PointMazeScene::new(model.clone()).unwrap();
    let back = renderer.render(scene.data(), &camera, &[], None).unwrap();
    assert_eq!(back, here, "the context was released by the other thread");
}

fn frame(w: usize, h: usize, shade: u8) -> Frame {
    Frame {
        width: w,
        height: h,
        rgb: (0..w * h * 3)
            .map(|i| shade.wrapping_add(i as u8))
            .collect(),
    }
}

#[test]
fn videos_and_stills_are_written_whole_or_not_at_all() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("a/still.png");
    let f = frame(7, 5, 3);
    write_png(&f, &png).unwrap();
    assert_eq!(read_png(&png).unwrap(), f);

    let gif = dir.path().join("clip.gif");
    let mut video = VideoWriter::create(&gif, 10.0).unwrap();
    for shade in [0, 80, 160] {
        video.push(&frame(12, 9, shade)).unwrap();
    }
    // A frame unchanged but for two pixels is stored as the rectangle spanning them.
    let mut changed = frame(12, 9, 160);
    for (x, y) in [(3, 2), (6, 7)] {
        changed.rgb[3 * (y * 12 + x)] ^= 0xff;
    }
    video.push(&changed).unwrap();
    video.push(&changed).unwrap();
    let err = video.push(&frame(10, 9, 0)).unwrap_err();
    assert!(
        matches!(err, VideoError::FrameSize { index: 5, .. }),
        "{err}"
    );
    assert!(!gif.exists(), "nothing under the final name before finish");
    video.finish().unwrap();
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(std::fs::File::open(&gif).unwrap())
        .unwrap();
    let mut rects = Vec::new();
    while let Some(f) = decoder.read_next_frame().unwrap() {
        assert_eq!(f.delay, 10);
        rects.push((f.left, f.top, f.width, f.height));
    }
    let whole = (0, 0, 12, 9);
    assert_eq!(rects, [whole, whole, whole, (3, 2, 4, 6), (0, 0, 1, 1)]);
    assert!(!dir.path().join("clip.gif.partial").exists());

    let bad = VideoWriter::create(&dir.path().join("clip.avi"), 10.0);
    assert!(matches!(bad, Err(VideoError::Format { found, .. }) if found == "avi"));
    let empty = VideoWriter::create(&dir.path().join("none.gif"), 10.0).unwrap();
    assert!(empty.finish().is_err());
    let mp4 = dir.path().join("clip.mp4");
    let err = VideoWriter::create_with(&mp4, 10.0, "/nonexistent/ffmpeg")
        .err()
        .expect("no ffmpeg there");
    assert!(err.to_string().contains("/nonexistent/ffmpeg"), "{err}");
    assert!(err.to_string().contains("apt-get install ffmpeg"), "{err}");
    // A video dropped before `finish` leaves nothing behind.
    let dropped = dir.path().join("dropped.gif");
    let mut video = VideoWriter::create(&dropped, 10.0).unwrap();
    video.push(&frame(4, 4, 0)).unwrap();
    drop(video);
    assert!(!dropped.exists() && !dir.path().join("dropped.gif.partial").exists());
}

#[test]
fn filming_a_target_run_changes_nothing_in_it() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("sac-task0-seed0");
    let mut config = TargetConfig {
        task: 0,
        episodes: 1,
        horizon: 40,
        ..TargetConfig::paper(Method::Sac, EnvKind::Maze)
    };
    config.sac.batch = 8;
    config.sac.hidden = vec![16];
    run_target(&run, &config, None, Device::Cpu, None).unwrap();
    let before: Vec<(String, Vec<u8>)> = [
        "config.toml",
        "metrics.csv",
        "checkpoints/latest.safetensors",
    ]
    .iter()
    .map(|f| (f.to_string(), std::fs::read(run.join(f)).unwrap()))
    .collect();

    let settings = FilmSettings {
        episodes: 2,
        width: 48,
        height: 48,
        every: 10,
        fps: 10.0,
        camera: None,
    };
    let out = dir.path().join("film.gif");
    let film = film_target_run(&run, Default::default(), &settings, &out, Device::Cpu).unwrap();
    assert_eq!(film.path, out);
    // The episodes after the checkpoint's one, each a frame at reset, every 10 steps and none
    // extra at the 40th (a multiple of 10).
    let episodes: Vec<usize> = film.episodes.iter().map(|e| e.row.episode).collect();
    assert_eq!(episodes, [1, 2]);
    for e in &film.episodes {
        assert_eq!(e.row.steps, 40);
        assert_eq!(e.frames, 1 + 4);
    }
    assert_eq!(film.frames(), 10);
    for (name, bytes) in before {
        assert_eq!(
            std::fs::read(run.join(&name)).unwrap(),
            bytes,
            "{name} changed"
        );
    }
    // Filming is deterministic: the same run films the same episodes.
    let again = film_target_run(
        &run,
        Default::default(),
        &settings,
        &dir.path().join("b.gif"),
        Device::Cpu,
    )
    .unwrap();
    assert_eq!(
        again
            .episodes
            .iter()
            .map(|e| e.row.clone())
            .collect::<Vec<_>>(),
        film.episodes
            .iter()
            .map(|e| e.row.clone())
            .collect::<Vec<_>>()
    );
    let err =
        film_target_run(dir.path(), Default::default(), &settings, &out, Device::Cpu).unwrap_err();
    assert!(err.to_string().contains("config.toml"), "{err}");
}
