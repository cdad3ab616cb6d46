//! The effect measurements of the fidelity report: each modelling difference that can be
//! switched off (contact margin and softness, the damping's treatment, the velocity clip, the
//! integrator), measured as the error with and without it on the cases where it matters.

use std::sync::Arc;

use super::compare::Drive;
use super::{
    Bench, CaseResult, Effect, FidelityConfig, FidelityError, Job, mean_max, open_plane, open_task,
    run_jobs, sequences,
};
use crate::env::light::LightParams;
use crate::env::maze::{Layout, point_maze_model, point_maze_xml};
use crate::mujoco::Model;

/// A MuJoCo point maze whose XML was changed by `edit` (for the effect measurements).
/// An edit that changes nothing (the model's XML moved on) is an error, not a silent
/// measurement of the unchanged model.
fn variant(
    layout: &Layout,
    what: &str,
    edit: impl Fn(&str) -> String,
) -> Result<Arc<Model>, FidelityError> {
    let original = point_maze_xml(layout);
    let xml = edit(&original);
    if xml == original {
        return Err(FidelityError::EditMatchedNothing(what.to_string()));
    }
    let name = format!("pointmaze[{}, {what}].xml", layout.name());
    Ok(Arc::new(Model::from_xml_str_with_assets(&name, &xml, &[])?))
}

const DEFAULT_GEOM: &str = r#"<geom friction=".5 .1 .1" density="1000" margin="0.002""#;

fn zero_margin(xml: &str) -> String {
    xml.replace(
        DEFAULT_GEOM,
        r#"<geom friction=".5 .1 .1" density="1000" margin="0""#,
    )
}

/// Margin 0 and the stiffest contact MuJoCo allows at this timestep (time constant 2·dt).
fn hard_contacts(xml: &str) -> String {
    xml.replace(
        DEFAULT_GEOM,
        r#"<geom friction=".5 .1 .1" density="1000" margin="0" solref="0.02 1" solimp="0.99 0.99 0.001""#,
    )
}

fn rk4(xml: &str) -> String {
    xml.replace(r#"integrator="Euler""#, r#"integrator="RK4""#)
}

/// Each switchable difference, measured on the cases where it matters.
pub(super) fn measure_effects(
    config: &FidelityConfig,
    bench: &Bench,
    open_jobs: &[Job],
    open: &[CaseResult],
) -> Result<Vec<Effect>, FidelityError> {
    let light = LightParams::default();
    let layout = &bench.layout;
    let pushes: Vec<Job> = open_jobs
        .iter()
        .filter(|j| j.0.contains("push"))
        .cloned()
        .collect();
    let push_base: Vec<CaseResult> = open
        .iter()
        .filter(|c| c.name.contains("push"))
        .cloned()
        .collect();
    let (with_mean, with_max) = mean_max(&push_base);
    let mut effects = Vec::new();
    for (factor, how, edit) in [
        (
            "contact margin",
            "MuJoCo geom margin 0.002 → 0",
            zero_margin as fn(&str) -> String,
        ),
        (
            "soft contacts (and margin)",
            "MuJoCo margin 0, solref (0.02 1), solimp (0.99 0.99 0.001): the stiffest contact at dt 0.01",
            hard_contacts,
        ),
    ] {
        let model = variant(layout, factor, edit)?;
        let (m, x) = mean_max(&run_jobs(bench, &model, &light, &pushes)?);
        effects.push(Effect {
            factor: factor.into(),
            how_switched: how.into(),
            cases: format!("{} wall-push sequences", pushes.len()),
            mean_error_with: with_mean,
            max_error_with: with_max,
            mean_error_without: m,
            max_error_without: x,
        });
    }

    // Open space: a layout without walls, so only the integration differs.
    let plane = Arc::new(open_plane(&config.layout, layout));
    let free_bench = Bench {
        mujoco: point_maze_model(&plane)?,
        layout: plane.clone(),
    };
    let centre = [plane.rows() as f64 / 2.0, plane.cols() as f64 / 2.0];
    let free_jobs: Vec<Job> = sequences(
        config.open_loop_steps,
        config.random_sequences.max(1),
        config.seed,
        999,
    )
    .into_iter()
    .map(|(name, seq)| {
        (
            name,
            open_task(config.open_loop_steps),
            centre,
            Drive::OpenLoop(seq),
        )
    })
    .collect();
    let base = mean_max(&run_jobs(
        &free_bench,
        &free_bench.mujoco,
        &light,
        &free_jobs,
    )?);
    let explicit = LightParams {
        implicit_damping: false,
        ..light.clone()
    };
    let exp = mean_max(&run_jobs(
        &free_bench,
        &free_bench.mujoco,
        &explicit,
        &free_jobs,
    )?);
    effects.push(Effect {
        factor: "damping treatment".into(),
        how_switched: "light simulator damping explicit instead of implicit (MuJoCo's Euler)"
            .into(),
        cases: format!("{} open-space sequences", free_jobs.len()),
        mean_error_with: exp.0,
        max_error_with: exp.1,
        mean_error_without: base.0,
        max_error_without: base.1,
    });
    let no_clip = LightParams {
        clip_velocity: false,
        ..light.clone()
    };
    let clip = mean_max(&run_jobs(
        &free_bench,
        &free_bench.mujoco,
        &no_clip,
        &free_jobs,
    )?);
    effects.push(Effect {
        factor: "velocity clip".into(),
        how_switched: "light simulator without D4RL's ±5 velocity clip".into(),
        cases: format!("{} open-space sequences", free_jobs.len()),
        mean_error_with: clip.0,
        max_error_with: clip.1,
        mean_error_without: base.0,
        max_error_without: base.1,
    });
    let rk = variant(&plane, "rk4", rk4)?;
    let rk_err = mean_max(&run_jobs(&free_bench, &rk, &light, &free_jobs)?);
    effects.push(Effect {
        factor: "integrator".into(),
        how_switched: "MuJoCo RK4 instead of Euler (the light simulator stays semi-implicit Euler)"
            .into(),
        cases: format!("{} open-space sequences", free_jobs.len()),
        mean_error_with: rk_err.0,
        max_error_with: rk_err.1,
        mean_error_without: base.0,
        max_error_without: base.1,
    });
    Ok(effects)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_variant_edit_changes_the_model_and_one_that_matches_nothing_is_refused() {
        let layout = Layout::simpl();
        for (what, edit) in [
            ("margin", zero_margin as fn(&str) -> String),
            ("hard", hard_contacts),
            ("rk4", rk4),
        ] {
            let model = variant(&layout, what, edit).unwrap();
            assert_ne!(point_maze_xml(&layout), edit(&point_maze_xml(&layout)));
            assert_eq!(model.ngeom(), point_maze_model(&layout).unwrap().ngeom());
        }
        assert_eq!(
            variant(&layout, "rk4", rk4).unwrap().integrator(),
            crate::mujoco::Integrator::Rk4
        );
        let stale = variant(&layout, "stale", |x| x.replace("no such attribute", "x"));
        match stale {
            Err(FidelityError::EditMatchedNothing(what)) => assert_eq!(what, "stale"),
            other => panic!("expected a refused edit, got {:?}", other.map(|_| ())),
        }
    }
}
