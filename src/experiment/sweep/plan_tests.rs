//! Plan expansion: cells, shared units, dotted-path overrides and their errors.

use super::*;

fn parse(text: &str) -> Result<Plan, PlanError> {
    Plan::parse(text, Path::new("plan.toml"), Path::new("runs"))
}

#[test]
fn axes_expand_into_cells_that_share_the_stages_they_do_not_touch() {
    let plan = parse(
        r#"
name = "grid"
preset = "maze-quick"
[axes]
method = ["simpl", "spirl"]
"meta.simpl.post_context" = [1024, 2048]
"target.seeds" = [[0], [1]]
"#,
    )
    .unwrap();
    let cells: Vec<&Unit> = plan.cells().collect();
    // SiMPL: 2 contexts × 2 seeds; SPiRL does not read `[meta]`: one cell per seed.
    assert_eq!(cells.len(), 6);
    let spirl: Vec<&str> = cells
        .iter()
        .filter(|c| c.preset.stages == [Stage::Spirl])
        .map(|c| c.name.as_str())
        .collect();
    assert_eq!(spirl, ["method-spirl_seeds-0", "method-spirl_seeds-1"]);
    let base = Preset::load("maze-quick").unwrap();
    for c in cells.iter().filter(|c| c.preset.stages == [Stage::Spirl]) {
        assert_eq!(c.preset.meta, base.meta, "{}", c.name);
        assert!(c.values.iter().all(|(axis, _)| !axis.starts_with("meta.")));
    }
    let of = |k: UnitKind| plan.units.iter().filter(|u| u.kind == k).count();
    // Nothing touches phase 1; the context size touches phase 2 only.
    assert_eq!((of(UnitKind::Skills), of(UnitKind::Meta)), (1, 2));
    let skills = &plan.units[0];
    assert_eq!(skills.kind, UnitKind::Skills);
    assert_eq!(
        skills.preset.stages,
        [Stage::Expert, Stage::Data, Stage::Skills, Stage::SkillEval]
    );
    for c in &cells {
        assert_eq!(c.skills_from.as_deref(), Some(skills.name.as_str()));
        let simpl = c.preset.stages == [Stage::Simpl];
        assert_eq!(c.meta_from.is_some(), simpl, "{}", c.name);
        assert!(c.preset.stages == [Stage::Simpl] || c.preset.stages == [Stage::Spirl]);
        assert!(c.dir.starts_with("runs/grid/cells"));
    }
    let cell = plan
        .unit_named("method-simpl_post_context-2048_seeds-1")
        .expect("named by its values");
    assert_eq!(cell.preset.meta.simpl.post_context, 2048);
    assert_eq!(cell.preset.target.seeds, vec![1]);
    let meta = plan.unit_named(cell.meta_from.as_ref().unwrap()).unwrap();
    assert_eq!(meta.preset.meta.simpl.post_context, 2048);
    assert_eq!(meta.preset.stages, [Stage::Meta]);
    // Another seed of the same context size shares its meta-training.
    let other = plan
        .unit_named("method-simpl_post_context-2048_seeds-0")
        .unwrap();
    assert_eq!(other.meta_from, cell.meta_from);
    // A change to phase 1 makes its own skills unit.
    let plan = parse(
        r#"
name = "g2"
preset = "maze-quick"
[axes]
"skills.steps" = [100, 200]
"#,
    )
    .unwrap();
    assert_eq!(
        plan.units
            .iter()
            .filter(|u| u.kind == UnitKind::Skills)
            .count(),
        2
    );
}

#[test]
fn an_axis_must_name_a_field_and_keep_its_type() {
    let axis = |axis: &str, values: &str| {
        let text = format!("name = \"g\"\npreset = \"maze-quick\"\n[axes]\n{axis:?} = {values}\n");
        parse(&text).unwrap_err().to_string()
    };
    let e = axis("meta.simpl.post_contxt", "[1]");
    assert!(
        e.contains("meta.simpl.post_contxt")
            && e.contains("unknown field")
            && e.contains("post_context"),
        "{e}"
    );
    let e = axis("meta.simpl.post_context", "[\"big\"]");
    assert!(
        e.contains("a string given") && e.contains("an integer"),
        "{e}"
    );
    let e = axis("meta.nope.x", "[1]");
    assert!(
        e.contains("meta.nope.x") && e.contains("unknown field `nope`"),
        "{e}"
    );
    let e = axis("meta.simpl.post_context.x", "[1]");
    assert!(
        e.contains("meta.simpl.post_context is an integer, not a section"),
        "{e}"
    );
    // A field the written preset leaves at its default can be swept too.
    let plan = parse(
        "name = \"g\"\npreset = \"maze-quick\"\n[axes]\n\"target.prior_sac.target_kl\" = [1.0, 2.0]\n",
    )
    .unwrap();
    let kls: Vec<f64> = plan
        .cells()
        .map(|c| {
            c.preset
                .target
                .config(crate::experiment::target::Method::Spirl, 0, 0)
                .unwrap()
                .prior_sac
                .target_kl
        })
        .collect();
    assert_eq!(kls, vec![1.0, 2.0]);
    let e = axis("method", "[\"pearl\"]");
    assert!(
        e.contains("pearl") && e.contains("simpl, spirl or sac"),
        "{e}"
    );
    let e = axis("target.seeds", "[]");
    assert!(e.contains("non-empty"), "{e}");
    // A value the preset's own checks refuse names the cell and the field.
    let e = axis("target.episodes", "[0]");
    assert!(
        e.contains("cell episodes-0") && e.contains("episodes"),
        "{e}"
    );
    // An integer where a float is expected is taken as the float.
    let ok = "name = \"g\"\npreset = \"maze-quick\"\n[axes]\n\"meta.reuse_rate\" = [8, 16.5]\n";
    let plan = parse(ok).unwrap();
    let rates: Vec<f64> = plan.cells().map(|c| c.preset.meta.reuse_rate).collect();
    assert_eq!(rates, vec![8.0, 16.5]);
}

#[test]
fn the_task_distribution_plans_expand_into_their_panels() {
    use crate::env::maze::GoalSet;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("plans");
    let load =
        |name: &str| Plan::load(&root.join(format!("{name}.toml")), Path::new("runs")).unwrap();
    let count = |p: &Plan, k: UnitKind| p.units.iter().filter(|u| u.kind == k).count();

    // Sparser: three meta-trainings on one phase 1; SiMPL per distribution, SPiRL once.
    let sparse = load("maze-taskdist-sparse");
    assert_eq!(count(&sparse, UnitKind::Skills), 1);
    assert_eq!(count(&sparse, UnitKind::Meta), 3);
    let mut goals: Vec<String> = sparse
        .cells()
        .filter(|c| c.preset.stages == [Stage::Simpl])
        .map(|c| c.preset.meta.goals.to_string())
        .collect();
    goals.sort();
    assert_eq!(goals, ["train10", "train20", "train40"]);
    assert_eq!(sparse.cells().count(), 4);
    for c in sparse.cells() {
        assert_eq!(c.preset.target.goals, GoalSet::Target, "{}", c.name);
    }
    assert_eq!(GoalSet::Train10.goals().unwrap().len(), 10);
    assert_eq!(GoalSet::Train20.goals().unwrap().len(), 20);

    // Alignment: one meta-training on the narrow top goals; SiMPL and SPiRL on either edge.
    let align = load("maze-taskdist-align");
    assert_eq!(count(&align, UnitKind::Meta), 1);
    assert_eq!(align.cells().count(), 4);
    let targets: std::collections::BTreeSet<String> = align
        .cells()
        .map(|c| c.preset.target.goals.to_string())
        .collect();
    assert_eq!(
        targets.into_iter().collect::<Vec<_>>(),
        ["narrow-bottom-target", "narrow-top-target"]
    );
    // The narrow lists: 10 goals each, training and top targets along the top edge, bottom
    // targets along the bottom one.
    for (set, top) in [
        (GoalSet::NarrowTrain, true),
        (GoalSet::NarrowTopTarget, true),
        (GoalSet::NarrowBottomTarget, false),
    ] {
        let goals = set.goals().unwrap();
        assert_eq!(goals.len(), 10, "{set}");
        assert!(
            goals
                .iter()
                .all(|g| if top { g[1] >= 17.0 } else { g[1] <= 3.0 }),
            "{set}: {goals:?}"
        );
    }
}
