//! BC+MAML's meta-training stage (`bc-maml-meta`, into `bc-maml/`) and its report section.

use std::fmt::Write;

use super::report::shown_rows;
use super::{Ctx, PipelineError};
use crate::baselines::{BcMamlReport, TrainingTasks, run_bc_maml_meta};
use crate::skill::BC_ARTEFACT;

/// Runs (or resumes) BC+MAML's meta-training on `[meta]`'s training tasks over the BC policy;
/// the report's section on it.
pub(super) fn run_bc_maml_meta_stage(ctx: &Ctx<'_>) -> Result<String, PipelineError> {
    let r = run_bc_maml_meta(
        &ctx.bc_maml_dir,
        &TrainingTasks::of_meta(&ctx.preset.meta),
        &ctx.preset.bc_maml,
        &ctx.bc_dir.join(BC_ARTEFACT),
        ctx.preset.seed,
        ctx.device,
        None,
    )
    .map_err(Box::new)?;
    Ok(bc_maml_markdown(&r, ctx.preset.bc_maml.meta_batch))
}

fn bc_maml_markdown(r: &BcMamlReport, meta_batch: usize) -> String {
    let mut s = format!(
        "## BC+MAML meta-training\n\nMAML over the BC policy on SiMPL's training tasks, {meta_batch} tasks per outer step: success before and after each task's REINFORCE step, the KL to the BC policy, how far the inner step moves (KL(π_θ ‖ π_θ')), and the TRPO step (metrics in `bc-maml/metrics.csv`).\n\n| step | env steps | success before / after | return before / after | KL(π ‖ π_BC) | KL(π_θ ‖ π_θ') | surrogate before → after | KL of the step | accepted |\n|---|---|---|---|---|---|---|---|---|\n"
    );
    let n = r.rows.len();
    for i in shown_rows(n) {
        let row = &r.rows[i];
        writeln!(
            s,
            "| {} | {} | {:.3} / {:.3} | {:.3} / {:.3} | {:.4} | {:.4} | {:.4} → {:.4} | {:.4} | {} |",
            row.iteration,
            row.env_steps,
            row.pre_success,
            row.post_success,
            row.pre_return,
            row.post_return,
            row.kl_to_bc,
            row.adaptation_kl,
            row.trpo.loss_before,
            row.trpo.loss_after,
            row.trpo.kl,
            if row.trpo.accepted { "yes" } else { "no" },
        )
        .expect("String write");
    }
    let accepted = r.rows.iter().filter(|r| r.trpo.accepted).count();
    write!(
        s,
        "\n{n} outer steps{}; {accepted} of them accepted by the line search.\n\n![success](bc-maml/success.png)\n\n",
        r.resumed_from
            .map_or(String::new(), |e| format!(" (resumed at step {e})")),
    )
    .expect("String write");
    s
}
