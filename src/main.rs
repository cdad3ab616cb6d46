//! The `simpl` command line: parses, then hands each subcommand to its module in `cli/`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cli;

use cli::Common;

#[derive(Parser)]
#[command(
    name = "simpl",
    version,
    about = "Skill-based meta-RL (SiMPL) on MuJoCo physics"
)]
struct Cli {
    #[command(flatten)]
    common: Common,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Run(cli::run::RunArgs),
    Ablation(cli::run::AblationArgs),
    Expert(cli::expert::ExpertArgs),
    /// Train and evaluate the ant maze's goal-reaching controller.
    AntController {
        #[command(subcommand)]
        command: cli::ant_controller::AntControllerCommand,
    },
    Fidelity(cli::expert::FidelityArgs),
    /// Phase 1: train the skill model, or evaluate a trained one.
    Skills {
        #[command(subcommand)]
        command: cli::skills::SkillsCommand,
    },
    Train(cli::target::TrainArgs),
    MetaTrain(cli::meta::MetaTrainArgs),
    PearlMetaTrain(cli::meta::PearlMetaTrainArgs),
    BcMamlMetaTrain(cli::meta::BcMamlMetaTrainArgs),
    Adapt(cli::target::AdaptArgs),
    Eval(cli::artefacts::EvalArgs),
    OutcomeFidelity(cli::artefacts::OutcomeFidelityArgs),
    FewEpisode(cli::artefacts::FewEpisodeArgs),
    Publish(cli::artefacts::PublishArgs),
    Carry(cli::artefacts::CarryArgs),
    Render(cli::render::RenderArgs),
    /// Run a plan's grid of cells locally or on Slurm; its status; collect its report.
    Sweep(cli::sweep::SweepArgs),
    /// Generate, inspect or export offline datasets.
    Data {
        #[command(subcommand)]
        command: cli::data::DataCommand,
    },
    Profile(cli::info::ProfileArgs),
    Info(cli::info::InfoArgs),
}

fn main() -> ExitCode {
    // Before anything allocates or loads libtorch: glibc, MKL, ATen and oneDNN read their
    // settings only at start-up.
    if let Some(e) = simpl::startup::reexec_with_settings() {
        eprintln!(
            "simpl: going on with glibc's malloc defaults and the machine's own numerics: cannot re-execute itself ({e})"
        );
    }
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", report(&e));
            let trace = e.backtrace();
            if trace.status() == std::backtrace::BacktraceStatus::Captured {
                eprintln!("\n{trace}");
            }
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes, one per line; a cause the lines above already quote (our errors
/// name their source in the message and keep it as `source()`) is not repeated.
fn report(e: &anyhow::Error) -> String {
    let mut out = e.to_string();
    for cause in e.chain().skip(1) {
        let text = cause.to_string();
        if !out.contains(&text) {
            out.push_str("\n  caused by: ");
            out.push_str(&text);
        }
    }
    out
}

fn run() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let Cli { common, command } = Cli::parse();
    match command {
        Command::Run(args) => args.run(&common),
        Command::Expert(args) => args.run(&common),
        Command::AntController { command } => command.run(&common),
        Command::Fidelity(args) => args.run(&common),
        Command::OutcomeFidelity(args) => args.run(&common),
        Command::Skills { command } => command.run(&common),
        Command::Train(args) => args.run(&common),
        Command::MetaTrain(args) => args.run(&common),
        Command::PearlMetaTrain(args) => args.run(&common),
        Command::Ablation(args) => args.run(),
        Command::BcMamlMetaTrain(args) => args.run(&common),
        Command::Adapt(args) => args.run(&common),
        Command::Eval(args) => args.run(&common),
        Command::FewEpisode(args) => args.run(&common),
        Command::Publish(args) => args.run(&common),
        Command::Carry(args) => args.run(&common),
        Command::Render(args) => args.run(&common),
        Command::Sweep(args) => args.run(&common),
        Command::Data { command } => cli::data::run(command, &common),
        Command::Profile(args) => args.run(&common),
        Command::Info(args) => args.run(&common),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn an_error_report_gives_each_cause_once() {
        #[derive(Debug, thiserror::Error)]
        #[error("cannot read {path}: {source}")]
        struct Quoting {
            path: String,
            #[source]
            source: std::io::Error,
        }
        #[derive(Debug, thiserror::Error)]
        #[error("the run failed")]
        struct Terse(#[source] Quoting);
        let io = || std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = anyhow::Error::new(Terse(Quoting {
            path: "goals.csv".into(),
            source: io(),
        }));
        assert_eq!(
            report(&e),
            "the run failed\n  caused by: cannot read goals.csv: no such file"
        );
        let quoted = anyhow::Error::new(Quoting {
            path: "a".into(),
            source: io(),
        });
        assert_eq!(report(&quoted), "cannot read a: no such file");
    }

    #[test]
    fn a_layout_is_one_of_the_bundled_ones_when_the_command_line_parses() {
        let parse = |layout: &str| {
            Cli::try_parse_from(["simpl", "data", "maze", "--out", "x", "--layout", layout])
        };
        assert!(parse("umaze").is_ok());
        let e = parse("mars").err().unwrap().to_string();
        assert!(e.contains("mars") && e.contains("simpl-seed0"), "{e}");
    }

    #[test]
    fn a_negative_noise_parses_and_damaged_datasets_can_be_read_in_part() {
        // The value reaches the config's check, which names it (`action_noise`).
        assert!(
            Cli::try_parse_from(["simpl", "data", "maze", "--out", "x", "--noise", "-1"]).is_ok()
        );
        for cmd in [
            vec!["simpl", "data", "info", "d", "--partial"],
            vec![
                "simpl",
                "data",
                "export",
                "d",
                "--out",
                "d.npz",
                "--partial",
            ],
        ] {
            assert!(Cli::try_parse_from(cmd).is_ok());
        }
    }

    #[test]
    fn the_command_line_is_well_formed() {
        Cli::command().debug_assert();
    }

    #[test]
    fn shared_options_go_before_or_after_the_subcommand() {
        let before =
            Cli::try_parse_from(["simpl", "--seed", "3", "--threads", "1", "info"]).unwrap();
        let after =
            Cli::try_parse_from(["simpl", "info", "--seed", "3", "--threads", "1"]).unwrap();
        for cli in [before, after] {
            assert_eq!((cli.common.seed, cli.common.threads), (Some(3), Some(1)));
        }
    }

    #[test]
    fn a_preset_run_takes_its_task_settings_from_the_preset() {
        let args = |extra: &[&str]| {
            let mut v = vec!["simpl", "train", "--out", "x", "--preset", "maze-quick"];
            v.extend_from_slice(extra);
            Cli::try_parse_from(v)
        };
        assert!(args(&["--task", "3"]).is_ok());
        for extra in [
            ["--env", "kitchen"],
            ["--goals", "train10"],
            ["--horizon", "50"],
        ] {
            let e = args(&extra).err().expect("conflict").to_string();
            assert!(e.contains(extra[0]), "{e}");
        }
    }

    #[test]
    fn artefacts_come_from_a_report_directory_or_from_files_never_both() {
        let parse = |args: &[&str]| {
            let mut v = vec!["simpl"];
            v.extend_from_slice(args);
            Cli::try_parse_from(v)
        };
        let from = ["adapt", "--from", "reports/maze-quick", "--out", "o"];
        assert!(parse(&from).is_ok());
        assert!(parse(&[&from[..], &["--goals", "mine.csv", "--seed", "1"]].concat()).is_ok());
        let e = parse(&[&from[..], &["--skills", "s"]].concat())
            .err()
            .expect("both")
            .to_string();
        assert!(e.contains("--skills"), "{e}");
        for args in [
            vec!["adapt", "--out", "o"],
            vec!["adapt", "--skills", "s", "--out", "o"],
        ] {
            let e = parse(&args).err().expect("no artefacts").to_string();
            assert!(e.contains("--meta") || e.contains("--skills"), "{e}");
        }
        assert!(parse(&["adapt", "--skills", "s", "--meta", "m", "--out", "o"]).is_ok());
        assert!(parse(&["train", "--from", "r", "--out", "o"]).is_ok());
        assert!(parse(&["eval", "--from", "r", "--seeds", "0,1,2"]).is_ok());
        assert!(
            parse(&["eval", "--goals", "target"]).is_err(),
            "--from is required"
        );
        assert!(parse(&["publish", "runs/maze-quick", "--out", "reports/maze-quick"]).is_ok());
    }

    #[test]
    fn an_unknown_layout_is_refused_with_the_known_ones() {
        let e = Cli::try_parse_from(["simpl", "expert", "--layout", "nope"])
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains("nope") && e.contains("simpl-seed0"), "{e}");
    }
}
