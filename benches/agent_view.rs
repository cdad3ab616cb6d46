//! The image maze's views: shading each pixel centre on its own (`AgentView::rasterise`)
//! against the hoisted drawing the image skill model reads (`stacked_frames_into`, one frame),
//! on the same agent positions in a random 20 × 20 maze (one core).

mod common;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use simpl::env::maze::{AgentView, Layout};

const BLOCK: usize = 256;

fn bench(c: &mut Criterion) {
    let layout = Layout::named("random20-s0").unwrap();
    let view = AgentView::default();
    let states: Vec<[f32; 4]> = (0..BLOCK)
        .map(|i| {
            let t = i as f32 / BLOCK as f32;
            [2.0 + 15.0 * t, 17.0 - 14.0 * t, 0.5, -0.5]
        })
        .collect();
    let per_pixel = || {
        let mut sum = 0u64;
        for s in &states {
            let agent = [f64::from(s[0]) + 1.2, f64::from(s[1]) + 1.2];
            sum += u64::from(view.rasterise(&layout, agent)[0]);
        }
        std::hint::black_box(sum);
        BLOCK as u64
    };
    let mut out = Vec::with_capacity(3 * view.pixels * view.pixels);
    let mut hoisted = || {
        for s in &states {
            out.clear();
            view.stacked_frames_into(&layout, s, 1, 0.01, &mut out);
            std::hint::black_box(out[0]);
        }
        BLOCK as u64
    };
    common::paired(
        "agent views, 32 × 32 (1 core)",
        "per-pixel shading",
        per_pixel,
        "hoisted drawing",
        &mut hoisted,
    );
    let mut group = c.benchmark_group("agent_view");
    group.throughput(Throughput::Elements(BLOCK as u64));
    group.bench_function("stacked_frames_x256", |b| b.iter(&mut hoisted));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
