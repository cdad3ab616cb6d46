//! The kitchen fidelity report: `report.md`, `pairs.json`, `divergence.csv` and the
//! divergence figure.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use super::super::report::{ReportError, write};
use super::{Geometry, KitchenFidelityReport, Loop, Pair, TOUCH_DEPTH, arm_bodies, channels};
use crate::env::kitchen::Subtask;
use crate::plot::{Series, line_chart};

/// Per loop mode, of the subtasks the recording scene credited, how many the other scene
/// credited too, overall and per subtask.
pub fn agreement(
    pairs: &[Pair],
    mode: Loop,
) -> (usize, usize, BTreeMap<&'static str, (usize, usize)>) {
    let mut per = BTreeMap::new();
    let (mut credited, mut kept) = (0, 0);
    for p in pairs.iter().filter(|p| p.mode == mode) {
        for s in &p.recorded_scene {
            let e = per.entry(*s).or_insert((0, 0));
            e.0 += 1;
            credited += 1;
            if p.other_scene.contains(s) {
                e.1 += 1;
                kept += 1;
            }
        }
    }
    (credited, kept, per)
}

/// Per step, the mean over trajectories (those still running) of each channel's divergence.
pub fn mean_divergence(pairs: &[Pair], mode: Loop) -> Vec<[f64; 8]> {
    mean_over(
        pairs
            .iter()
            .filter(|p| p.mode == mode)
            .map(|p| p.divergence.as_slice()),
    )
}

/// Per step, the mean over runs (those still running) of each channel's divergence.
fn mean_over<'a>(runs: impl Iterator<Item = &'a [[f64; 8]]>) -> Vec<[f64; 8]> {
    let mut sums: Vec<([f64; 8], usize)> = Vec::new();
    for run in runs {
        if sums.len() < run.len() {
            sums.resize(run.len(), ([0.0; 8], 0));
        }
        for (t, d) in run.iter().enumerate() {
            for (s, v) in sums[t].0.iter_mut().zip(d) {
                *s += v;
            }
            sums[t].1 += 1;
        }
    }
    sums.into_iter()
        .map(|(s, n)| s.map(|v| v / n as f64))
        .collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn pct(num: usize, den: usize) -> String {
    if den == 0 {
        "–".into()
    } else {
        format!("{:.1} %", 100.0 * num as f64 / den as f64)
    }
}

/// Writes the report's files into `dir` and returns the markdown.
pub fn write_kitchen_report(dir: &Path, r: &KitchenFidelityReport) -> Result<String, ReportError> {
    crate::files::create_dir_all(dir).map_err(|source| ReportError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let (rec, oth) = (r.config.recorded_in, r.config.other_scene());
    let trajectories = r.pairs.iter().filter(|p| p.mode == Loop::Open).count();
    let mut md = String::new();
    writeln!(
        md,
        "# Kitchen fidelity: {rec} scene vs {oth} scene\n\n{trajectories} trajectories of `{}` (recorded in the {rec} scene), each replayed in both scenes open loop (the recorded servo targets) and closed loop (the recorded actions through D4RL's velocity law on each scene's own state, with the recording's observation noise).{} {:.0} s in all.\n",
        r.config.dataset.display(),
        if r.config.hold_steps > 0 {
            format!(" After each recording's last step both scenes hold its servo targets for {} more env steps, during which subtasks can still be credited (the recording stops on the step its last subtask is credited, often within millimetres of the threshold).", r.config.hold_steps)
        } else {
            String::new()
        },
        r.seconds
    )
    .expect("String write");
    let replay_error = r.pairs.iter().map(|p| p.replay_error).fold(0.0, f64::max);
    writeln!(
        md,
        "Replayed in the {rec} scene, the recording is reproduced to {replay_error:.1e} (largest |qpos| difference over every step of every trajectory).{}\n",
        match (&r.physics.0, replay_error > 0.0) {
            (Some(d), _) if *d != r.physics.1 => format!(
                " **The dataset was recorded under other physics** (digest {d}; the {rec} scene compiles to {} today): the comparison below is of today's two scenes on the old actions; regenerate the dataset to compare on trajectories the {rec} scene really produces.",
                r.physics.1
            ),
            (_, true) => format!(
                " **The dataset was not recorded in this version of the {rec} scene** (its physics changed since): the comparison below is of today's two scenes on the old actions; regenerate the dataset to compare on trajectories the {rec} scene really produces."
            ),
            (Some(d), false) => format!(" The dataset records physics {d}, the {rec} scene's digest today."),
            (None, false) => String::new(),
        }
    )
    .expect("String write");

    md.push_str("## Subtasks credited\n\nOf the subtasks the recording scene credits on replay (ordered crediting), the share the other scene credits too.\n\n| loop | credited in the ");
    writeln!(
        md,
        "{rec} scene | also in the {oth} scene | share |\n|---|---|---|---|"
    )
    .expect("String write");
    for mode in Loop::ALL {
        let (c, k, _) = agreement(&r.pairs, mode);
        writeln!(md, "| {} | {c} | {k} | {} |", mode.name(), pct(k, c)).expect("String write");
    }
    md.push_str("\nPer subtask (credited in the recording scene → also credited in the other):\n\n| subtask | open loop | closed loop |\n|---|---|---|\n");
    let (open, closed) = (
        agreement(&r.pairs, Loop::Open).2,
        agreement(&r.pairs, Loop::Closed).2,
    );
    for s in Subtask::ALL {
        let cell = |m: &BTreeMap<&str, (usize, usize)>| {
            m.get(s.name())
                .map_or("–".into(), |&(c, k)| format!("{k}/{c} ({})", pct(k, c)))
        };
        writeln!(md, "| {} | {} | {} |", s.name(), cell(&open), cell(&closed))
            .expect("String write");
    }

    md.push_str(&self_agreement_markdown(r));

    md.push_str("\n## How far each subtask's object moves\n\nPer subtask, over the trajectories that contain it: the mean extreme excursion of its object from the init state (main joint in rad or m; the kettle's distance in m) in each scene, and their ratio. The burners' rows are the knob angle per twist.\n\n");
    writeln!(md, "| subtask | loop | trajectories | {rec} | {oth} | {oth} / {rec} |\n|---|---|---|---|---|---|").expect("String write");
    for s in Subtask::ALL {
        for mode in Loop::ALL {
            let (a, b): (Vec<f64>, Vec<f64>) = r
                .pairs
                .iter()
                .filter(|p| p.mode == mode)
                .flat_map(|p| p.excursion.iter().filter(|e| e.0 == s.name()))
                .map(|e| (e.1, e.2))
                .unzip();
            if a.is_empty() {
                continue;
            }
            writeln!(
                md,
                "| {} | {} | {} | {:.3} | {:.3} | {:.2} |",
                s.name(),
                mode.name(),
                a.len(),
                mean(&a),
                mean(&b),
                mean(&b) / mean(&a)
            )
            .expect("String write");
        }
    }
    let brushed: Vec<(f64, f64)> = r
        .pairs
        .iter()
        .filter(|p| p.mode == Loop::Open)
        .filter_map(|p| p.brushed_kettle)
        .collect();
    if !brushed.is_empty() {
        let (a, b): (Vec<f64>, Vec<f64>) = brushed.iter().cloned().unzip();
        let max = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
        writeln!(
            md,
            "\nThe kettle when it is not a subtask (brushed at most), open loop, {} trajectories: mean largest displacement {:.4} m in the {rec} scene and {:.4} m in the {oth} scene (largest {:.4} m and {:.4} m).\n",
            a.len(),
            mean(&a),
            mean(&b),
            max(&a),
            max(&b)
        )
        .expect("String write");
    }

    writeln!(md, "## Divergence over time\n\nMean over trajectories of the largest arm-joint difference (rad) and of each object's difference between the two scenes; `random`: {} random action sequences of {} steps (smooth random actions from the init state, each scene on its own state).\n\n![divergence](divergence.png)\n", r.random.len(), r.config.random_steps).expect("String write");
    md.push_str("| loop | step | ");
    md.push_str(&channels().join(" | "));
    md.push_str(" |\n|---|---|");
    md.push_str(&"---|".repeat(channels().len()));
    md.push('\n');
    let mut rows = Vec::new();
    let mut series = Vec::new();
    let random = mean_over(r.random.iter().map(|run| run.divergence.as_slice()));
    let runs = [
        (Loop::Open.name(), mean_divergence(&r.pairs, Loop::Open)),
        (Loop::Closed.name(), mean_divergence(&r.pairs, Loop::Closed)),
        ("random", random),
    ];
    for (mode, d) in &runs {
        for &t in &[10usize, 50, 100, 200, 300] {
            if let Some(v) = d.get(t - 1) {
                let cells: Vec<String> = v.iter().map(|x| format!("{x:.4}")).collect();
                writeln!(md, "| {mode} | {t} | {} |", cells.join(" | ")).expect("String write");
            }
        }
        for (t, v) in d.iter().enumerate() {
            rows.push(DivergenceRow::new(mode, t + 1, v));
        }
        for (c, name) in channels()
            .iter()
            .enumerate()
            .filter(|(c, _)| [0, 1, 6, 7].contains(c))
        {
            series.push(Series {
                name: format!("{name} ({mode})"),
                points: d
                    .iter()
                    .enumerate()
                    .map(|(t, v)| ((t + 1) as f64, v[c]))
                    .collect(),
            });
        }
    }
    crate::table::write_csv(&dir.join("divergence.csv"), &rows)?;
    line_chart(
        &dir.join("divergence"),
        &format!("{rec} vs {oth} kitchen"),
        "env step (0.08 s)",
        "mean divergence (rad or m)",
        &series,
    )?;

    md.push_str(&geometry_markdown(&r.geometry, r.config.pair_samples));
    write(
        dir.join("geometry.json"),
        &serde_json::to_string_pretty(&r.geometry)?,
    )?;

    let steps: usize = r.pairs.iter().map(|p| p.steps).sum();
    let (sa, sb): (f64, f64) = r
        .pairs
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p.seconds.0, b + p.seconds.1));
    writeln!(
        md,
        "\n## Speed\n\nIn this run, on the same replays ({steps} env steps of 40 physics steps per scene): the {rec} scene {:.0} env steps/s per core, the {oth} scene {:.0}; the {rec} scene is {:.2}× as fast.",
        steps as f64 / sa,
        steps as f64 / sb,
        sb / sa
    )
    .expect("String write");

    write(dir.join("pairs.json"), &serde_json::to_string_pretty(r)?)?;
    write(dir.join("report.md"), &md)?;
    Ok(md)
}

/// The recording scene against itself, beside the other scene's share (empty without
/// perturbations).
fn self_agreement_markdown(r: &KitchenFidelityReport) -> String {
    if r.self_agreement.is_empty() {
        return String::new();
    }
    let (rec, oth) = (r.config.recorded_in, r.config.other_scene());
    let mut md = format!(
        "\n## The recording scene against itself\n\nEvery trajectory replayed again in the {rec} scene with each robot DOF's observed state at the first step offset by ±ε (one servo-target error, nothing else changed). Unperturbed the replay is the recording, so the share of its subtasks a perturbed replay keeps is the most any other simulator's replay can be expected to keep; the {oth} scene's share is beside it.\n\n| ε | loop | credited in the recording | kept | share | the {oth} scene's share | arm divergence at step 50 / 100 / 200 (rad) |\n|---|---|---|---|---|---|---|\n"
    );
    for a in &r.self_agreement {
        let (c, k, _) = agreement(&r.pairs, a.mode);
        let at = |t: usize| {
            a.arm_divergence
                .get(t - 1)
                .map_or("–".into(), |d| format!("{d:.4}"))
        };
        writeln!(
            md,
            "| {:e} | {} | {} | {} | {} | {} | {} / {} / {} |",
            a.epsilon,
            a.mode.name(),
            a.credited,
            a.kept,
            pct(a.kept, a.credited),
            pct(k, c),
            at(50),
            at(100),
            at(200)
        )
        .expect("String write");
    }
    md
}

/// The collision-geometry section: per link the gaps between the two scenes' shapes, and the
/// link pairs that can touch in each scene.
fn geometry_markdown(g: &Geometry, samples: usize) -> String {
    let mut md = String::from(
        "\n## Collision geometry of the arm\n\nPer link (its own frame), the furthest point of the mesh scene's convex hulls outside every primitive shape of the primitive scene, and the furthest point of the primitive shapes outside every hull, in cm, with where it is.\n\n| link | mesh outside primitives | at (cm) | primitives outside mesh | at (cm) |\n|---|---|---|---|---|\n",
    );
    let cm = |p: [f64; 3]| {
        format!(
            "{:.1}, {:.1}, {:.1}",
            100.0 * p[0],
            100.0 * p[1],
            100.0 * p[2]
        )
    };
    for gap in &g.gaps {
        writeln!(
            md,
            "| {} | {:.2} | {} | {:.2} | {} |",
            gap.body.trim_start_matches("panda0_"),
            100.0 * gap.mesh_outside_primitive,
            cm(gap.mesh_worst_at),
            100.0 * gap.primitive_outside_mesh,
            cm(gap.primitive_worst_at)
        )
        .expect("String write");
    }
    writeln!(
        md,
        "\nArm link pairs that can touch: of {samples} arm configurations drawn uniformly within the joint limits, how many make the pair penetrate deeper than {:.0} mm, in each scene (– : never).\n\n| link pair | primitive scene | mesh scene | deepest, primitive / mesh (cm) |\n|---|---|---|---|",
        1000.0 * TOUCH_DEPTH
    )
    .expect("String write");
    let mut pairs: Vec<&(String, String)> = g
        .primitive_pairs
        .iter()
        .chain(&g.mesh_pairs)
        .map(|p| &p.bodies)
        .collect();
    let order = |b: &str| arm_bodies().iter().position(|a| *a == b);
    pairs.sort_by_key(|(a, b)| (order(a), order(b)));
    pairs.dedup();
    let short = |b: &str| b.trim_start_matches("panda0_").to_string();
    for bodies in pairs {
        let find =
            |list: &[super::TouchingPair]| list.iter().find(|p| &p.bodies == bodies).cloned();
        let (p, m) = (find(&g.primitive_pairs), find(&g.mesh_pairs));
        let count = |t: &Option<super::TouchingPair>| {
            t.as_ref().map_or("–".into(), |t| t.count.to_string())
        };
        let deep = |t: &Option<super::TouchingPair>| {
            t.as_ref()
                .map_or("–".into(), |t| format!("{:.1}", 100.0 * t.deepest))
        };
        writeln!(
            md,
            "| {} – {} | {} | {} | {} / {} |",
            short(&bodies.0),
            short(&bodies.1),
            count(&p),
            count(&m),
            deep(&p),
            deep(&m)
        )
        .expect("String write");
    }
    md
}

/// One row of `divergence.csv`.
#[derive(Debug, Default, serde::Serialize)]
struct DivergenceRow {
    #[serde(rename = "loop")]
    mode: String,
    step: usize,
    arm: f64,
    bottom_burner: f64,
    top_burner: f64,
    light_switch: f64,
    slide_cabinet: f64,
    hinge_cabinet: f64,
    microwave: f64,
    kettle: f64,
}

impl DivergenceRow {
    fn new(mode: &str, step: usize, v: &[f64; 8]) -> Self {
        DivergenceRow {
            mode: mode.into(),
            step,
            arm: v[0],
            bottom_burner: v[1],
            top_burner: v[2],
            light_switch: v[3],
            slide_cabinet: v[4],
            hinge_cabinet: v[5],
            microwave: v[6],
            kettle: v[7],
        }
    }
}
