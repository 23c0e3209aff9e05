//! The command line, parsed with clap (derive): `mechgen [list | run MODEL [options] | sweep
//! MODEL [options] | check FILE | work-precision MODEL [options] | bench MODEL [options] | paper
//! | stress | completions SHELL | help [COMMAND]]`, into a [`Command`].
//!
//! Each command's options are declared next to the command ([`crate::run::args`],
//! [`crate::sweep::args`], [`crate::check`], [`crate::study`]); what one value must be is checked
//! by its value parser ([`crate::values`]), what options mean together after parsing. Both happen
//! before anything runs, and every refusal is one `error:` line with exit code 2.

use crate::check::{CheckCli, CHECK_LONG_ABOUT};
use crate::run::args::{RunArgs, RunCli, DEFAULT_MODEL, RUN_LONG_ABOUT};
#[cfg(feature = "studies")]
use crate::study::{
    bench::{BenchCli, BENCH_LONG_ABOUT},
    paper::PaperCli,
    stress::StressCli,
    work_precision::{WorkPrecisionCli, WORK_PRECISION_LONG_ABOUT},
};
use crate::sweep::args::{SweepCli, SweepCommand, SWEEP_LONG_ABOUT};
use clap::{Args, CommandFactory, Parser, Subcommand};
use clap_complete::Shell;
use mechgen_driver::CliError;
#[cfg(feature = "studies")]
use mechgen_studies::{bench::BenchArgs, stress::StressArgs, work_precision::WorkPrecisionArgs};
#[cfg(feature = "studies")]
use std::path::PathBuf;

/// What to do.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Text to print on standard output with exit code 0: a help page (`--help`, `-h`,
    /// `help [COMMAND]`), the version (`--version`, `-V`) or a completion script
    /// (`completions SHELL`).
    Print(String),
    List,
    Run(RunArgs),
    /// `mechgen check FILE` (`-`: standard input).
    Check(String),
    /// `mechgen sweep MODEL [options]`, or `mechgen sweep merge OUT SHARD_FILES…`.
    Sweep(SweepCommand),
    /// `mechgen paper [--out DIR]`.
    #[cfg(feature = "studies")]
    Paper(PathBuf),
    /// `mechgen bench MODEL [--mode NAME] [--json] [--seconds S]`.
    #[cfg(feature = "studies")]
    Bench(BenchArgs),
    /// `mechgen work-precision MODEL [options]`.
    #[cfg(feature = "studies")]
    WorkPrecision(WorkPrecisionArgs),
    /// `mechgen stress [--out DIR] [--quick]`.
    #[cfg(feature = "studies")]
    Stress(StressArgs),
}

/// Parses the arguments after the program name. `completions SHELL` is answered here, as a
/// text to print: its script is made from the same parser.
pub fn parse(args: &[String]) -> Result<Command, CliError> {
    let argv = std::iter::once("mechgen").chain(args.iter().map(String::as_str));
    let cli = match Cli::try_parse_from(argv) {
        Ok(cli) => cli,
        // Help and version: clap's text, on standard output, exit 0.
        Err(e) if e.exit_code() == 0 => return Ok(Command::Print(e.render().to_string())),
        Err(e) => return Err(CliError::usage(one_line(&e, args.first()))),
    };
    Ok(match cli.command {
        None => Command::Run(RunArgs::new(DEFAULT_MODEL)),
        Some(Cmd::List) => Command::List,
        Some(Cmd::Run(r)) => Command::Run(r.resolve()?),
        #[cfg(feature = "studies")]
        Some(Cmd::WorkPrecision(w)) => Command::WorkPrecision(w.resolve()?),
        #[cfg(feature = "studies")]
        Some(Cmd::Paper(p)) => Command::Paper(p.out),
        Some(Cmd::Check(c)) => Command::Check(c.file),
        #[cfg(feature = "studies")]
        Some(Cmd::Bench(b)) => Command::Bench(b.resolve()),
        #[cfg(feature = "studies")]
        Some(Cmd::Stress(s)) => Command::Stress(s.resolve()),
        Some(Cmd::Completions(c)) => Command::Print(completions(c.shell)),
        Some(Cmd::Sweep(w)) => Command::Sweep(w.resolve()?),
    })
}

/// The completion script of `shell` for `mechgen`.
pub fn completions(shell: Shell) -> String {
    let mut script = Vec::new();
    clap_complete::generate(shell, &mut Cli::command(), "mechgen", &mut script);
    String::from_utf8_lossy(&script).into_owned()
}

/// A clap error as one line, without the `error: ` that [`mechgen_driver::exit_code`] puts in front: its
/// message, the list of accepted values and the tip (`a similar argument exists: '--t-end'`), not
/// the usage block; for an unknown or missing argument, the help page of the command (`first`,
/// the first argument, if it names one) to see.
fn one_line(e: &clap::Error, first: Option<&String>) -> String {
    let text = e.render().to_string();
    let text = text.strip_prefix("error: ").unwrap_or(&text);
    let mut line = String::new();
    for part in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
        if part.starts_with("Usage:") || part.starts_with("For more information") {
            break;
        }
        // Clap's "to pass '--frob' as a value, use '-- --frob'" only misleads here: no
        // command takes a value beginning with '-' after `--`.
        if part.starts_with("tip: to pass") {
            continue;
        }
        if part.starts_with("tip:") {
            line.push_str(&format!(" ({part})"));
        } else {
            if !line.is_empty() {
                line.push(' ');
            }
            line.push_str(part);
        }
    }
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::UnknownArgument
            | ErrorKind::MissingRequiredArgument
            | ErrorKind::InvalidSubcommand
    ) {
        let command = first
            .filter(|c| *c != "help" && Cli::command().find_subcommand(c.as_str()).is_some())
            .map_or_else(String::new, |c| format!(" {c}"));
        line.push_str(&format!(" (see 'mechgen{command} --help')"));
    }
    line
}

/// The end of `mechgen --help`; a build without the studies adds a paragraph.
macro_rules! main_after_help {
    () => {
        "\
Without a command, mechgen runs the embedded example: sphere_skew_lines in its default mode (S2)
up to t = 10, and prints a summary. Options take their value as --name VALUE or --name=VALUE.
'mechgen help COMMAND' or 'mechgen COMMAND --help' prints the help of a command.

Exit codes: 0 success, 1 simulation failure (reported with time, mode and state), 2 bad input.
Interrupted by SIGINT, SIGTERM or SIGHUP, mechgen removes the temporary files it was writing and
ends by the signal (status 130, 143, 129 in a shell)."
    };
}

#[cfg(feature = "studies")]
const MAIN_AFTER_HELP: &str = main_after_help!();
#[cfg(not(feature = "studies"))]
const MAIN_AFTER_HELP: &str = concat!(
    main_after_help!(),
    "

This mechgen was built without the studies feature: work-precision, paper, bench and stress
are absent (build with --features studies)."
);

/// `mechgen`: the commands.
#[derive(Parser, Debug)]
#[command(
    name = "mechgen",
    version,
    about = "mechgen: mechanical models compiled into Rust, integrated with the constraint-reaction \
             formula",
    after_help = MAIN_AFTER_HELP,
    // `--t-end 1 --t-end 2`: the later one wins, as for `--set`.
    args_override_self = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// One line per compiled model: name, nq, n, modes (rows), default mode
    #[command(
        long_about = "One line per compiled model: name, nq (coordinates), n (velocities), its \
                      modes with the number of constraint rows of each, and the default mode."
    )]
    List,
    /// Simulate a compiled model or a model file
    #[command(long_about = RUN_LONG_ABOUT)]
    Run(RunCli),
    #[cfg(feature = "studies")]
    /// Error at t_end against run time and rhs evaluations, per method and tolerance
    #[command(long_about = WORK_PRECISION_LONG_ABOUT)]
    WorkPrecision(WorkPrecisionCli),
    #[cfg(feature = "studies")]
    /// The seed paper's example: Figures 1-4 (SVG, PNG) and a table of its key numbers
    #[command(
        long_about = "Reproduces the seed paper's example, the sphere on two skew lines: Figures \
                      1-4 (SVG and PNG) and a table of its key numbers (paper.md), written into \
                      DIR."
    )]
    Paper(PaperCli),
    /// Parse, derive and check a model file: sizes, ranks, sparsity, operation counts
    #[command(long_about = CHECK_LONG_ABOUT)]
    Check(CheckCli),
    #[cfg(feature = "studies")]
    /// Time generated against interpreted (and hand-written) code: medians and ratios
    #[command(long_about = BENCH_LONG_ABOUT)]
    Bench(BenchCli),
    #[cfg(feature = "studies")]
    /// The stiff and extreme cases suite: a report with figures
    #[command(
        long_about = "Runs the suite of stiff and extreme cases and writes its report (REPORT.md) \
                      and figures into DIR."
    )]
    Stress(StressCli),
    /// Many runs of one model (a grid, random draws, a table of cases), one row per run
    #[command(long_about = SWEEP_LONG_ABOUT)]
    Sweep(SweepCli),
    /// Print the shell completion script of mechgen (bash, zsh, fish, elvish, powershell)
    #[command(long_about = COMPLETIONS_LONG_ABOUT)]
    Completions(CompletionsCli),
}
const COMPLETIONS_LONG_ABOUT: &str = "\
Prints the completion script of mechgen for SHELL on standard output, e.g.
  mechgen completions bash > ~/.local/share/bash-completion/completions/mechgen
  mechgen completions zsh > ~/.zfunc/_mechgen     (a directory in $fpath)
  mechgen completions fish > ~/.config/fish/completions/mechgen.fish";

/// `mechgen completions`.
#[derive(Args, Debug)]
struct CompletionsCli {
    /// The shell
    #[arg(value_enum)]
    shell: Shell,
}

// The tests parse the study commands too.
#[cfg(all(test, feature = "studies"))]
mod tests {
    use super::*;
    use crate::run::args::DEFAULT_ATOL;
    use crate::values::{stabilization, MethodName, StabilizationName, DEFAULT_BAUMGARTE_GAIN};
    use clap::ValueEnum;
    use mechgen_driver::models::Backend;
    use mechgen_runtime::{Method, Stabilization};
    use std::path::Path;

    fn p(args: &[&str]) -> Result<Command, CliError> {
        parse(&args.iter().map(|s| s.to_string()).collect::<Vec<_>>())
    }

    fn run(args: &[&str]) -> RunArgs {
        match p(args).unwrap() {
            Command::Run(r) => r,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_command_line_is_well_formed() {
        Cli::command().debug_assert();
    }

    #[test]
    fn defaults_and_options() {
        assert_eq!(p(&[]).unwrap(), Command::Run(RunArgs::new(DEFAULT_MODEL)));
        assert_eq!(run(&["run", "pendulum"]), RunArgs::new("pendulum"));
        let r = run(&[
            "run",
            "--t-end=2",
            "pendulum",
            "--set",
            "g=0",
            "--set",
            "l=2",
            "--json",
            "--dt",
            "1e-3",
        ]);
        assert_eq!(r.model, "pendulum");
        assert_eq!(r.t_end, 2.0);
        assert_eq!(r.sets, vec![("g".into(), 0.0), ("l".into(), 2.0)]);
        assert!(r.json);
        assert_eq!(r.dt, Some(1e-3));
        // A later occurrence wins, as before.
        assert_eq!(run(&["run", "x", "--t-end", "1", "--t-end", "3"]).t_end, 3.0);
        assert!(run(&["run", "x", "--json", "--json"]).json);
        let r = run(&["run", "-", "--csv", "-", "--sample", "0.5", "--rtol", "1e-6"]);
        assert_eq!((r.model.as_str(), r.csv.as_deref()), ("-", Some(Path::new("-"))));
        assert_eq!((r.sample, r.rtol, r.atol), (Some(0.5), 1e-6, DEFAULT_ATOL));
        assert_eq!(p(&["check", "-"]).unwrap(), Command::Check("-".into()));
        // A value may begin with one '-'.
        let r = run(&["run", "x", "--csv", "-x.csv", "--mode", "-m", "--set=g=-1"]);
        assert_eq!(r.csv.as_deref(), Some(Path::new("-x.csv")));
        assert_eq!((r.mode.as_deref(), r.sets), (Some("-m"), vec![("g".into(), -1.0)]));
        assert_eq!(p(&["paper"]).unwrap(), Command::Paper("out/paper".into()));
        assert!(
            matches!(p(&["completions", "zsh"]).unwrap(), Command::Print(s) if s.contains("#compdef mechgen"))
        );
    }

    #[test]
    fn bad_input() {
        for bad in [
            &["run", "pendulum", "--rtol", "abc"][..],
            &["run", "pendulum", "--rtol", "-1"],
            &["run", "pendulum", "--rtol", "1e-16"],
            &["run", "pendulum", "--atol", "-1e-3"],
            &["run", "pendulum", "--t-end", "0"],
            &["run", "pendulum", "--t-end", "nan"],
            &["run", "pendulum", "--t-end"],
            &["run", "pendulum", "--csv", "--json"],
            &["run", "pendulum", "--csv", ""],
            &["run", "pendulum", "--frobnicate"],
            &["run", "pendulum", "--json=1"],
            &["run", "pendulum", "--set", "g"],
            &["run", "pendulum", "--set", "=1"],
            &["run", "pendulum", "--method", "rk4"],
            &["run", "pendulum", "--method", "rk4", "--dt", "1e-9"],
            &["run", "pendulum", "--method", "rk5", "--dt", "1e-3"],
            &["run", "pendulum", "--stabilization", "projektion"],
            &["run", "pendulum", "--baumgarte", "0"],
            &["run", "pendulum", "--baumgarte", "1,-2"],
            &["run", "pendulum", "--baumgarte", "1,"],
            &["run", "pendulum", "--baumgarte", "5", "--stabilization", "projection"],
            &["run", "pendulum", "--sample", "0.1"],
            &["run", "pendulum", "--sample", "1e-9", "--csv", "x.csv"],
            &["run", "models/pendulum.toml", "--backend", "generated"],
            &["run", "pendulum", "--backend", "jit"],
            &["work-precision"],
            &["work-precision", "pendulum", "--methods", "dopri5,rk5"],
            &["work-precision", "pendulum", "--tols", "1e-3,0"],
            &["work-precision", "pendulum", "--tols", "1e-3,,1e-4"],
            &["work-precision", "pendulum", "--tols", "1e-300"],
            &["work-precision", "pendulum", "--steps", "1e-9"],
            &["work-precision", "pendulum", "--repeats", "0"],
            &["work-precision", "pendulum", "--reference", "exact"],
            &["work-precision", "pendulum", "--out", ""],
            &["work-precision", "pendulum", "--frob"],
            &["stress", "--quik"],
            &["stress", "--quick=1"],
            &["stress", "--out", "Cargo.toml"],
            &["paper", "--out", "Cargo.toml"],
            &["paper", "x"],
            &["run", "pendulum", "pendulum"],
            &["run"],
            &["frob"],
            &["--json"],
            &["list", "x"],
            &["check"],
            &["help", "frob"],
            &["completions"],
            &["completions", "tcsh"],
            &["bench"],
            &["bench", "pendulum", "--seconds", "0"],
            &["bench", "pendulum", "--seconds", "3601"],
            &["bench", "pendulum", "--seconds", "x"],
            &["bench", "pendulum", "--frob"],
            &["bench", "pendulum", "--json=1"],
        ] {
            let e = p(bad).unwrap_err();
            assert_eq!(e.code, 2, "{bad:?}");
            assert!(!e.message.is_empty() && !e.message.contains('\n'), "{bad:?}: {e}");
            assert!(!e.message.starts_with("error:"), "{bad:?}: {e}");
        }
        let says = |args: &[&str], what: &str| {
            let e = p(args).unwrap_err();
            assert!(e.message.contains(what), "{args:?}: {e}");
        };
        says(
            &["run", "x", "--t_end", "1"],
            "unexpected argument '--t_end' found (tip: a similar argument exists: '--t-end') \
             (see 'mechgen run --help')",
        );
        says(
            &["bench", "x", "--frob"],
            "unexpected argument '--frob' found (see 'mechgen bench --help')",
        );
        says(&["frob"], "unrecognized subcommand 'frob' (see 'mechgen --help')");
        says(&["--frob"], "unexpected argument '--frob' found (see 'mechgen --help')");
        says(&["run", "x", "--method", "rk4"], "--dt");
        says(&["run", "x", "--method", "dopri"], "a similar value exists: 'dopri5'");
        says(&["run", "x", "--method", "dopri"], "[possible values: rk4, dopri5, dop853, radau5]");
        says(&["run", "x", "--stabilization", "baumgart"], "a similar value exists: 'baumgarte'");
        says(&["run", "x", "--rtol", "-1"], "invalid value '-1' for '--rtol <R>': must be > 0");
        says(
            &["run", "x", "--atol", "-1e-9"],
            "invalid value '-1e-9' for '--atol <A>': must be >= 0",
        );
        says(&["work-precision", "x", "--tol", "1"], "a similar argument exists: '--tols'");
        says(
            &["run"],
            "the following required arguments were not provided: <MODEL> (see 'mechgen run \
             --help')",
        );
        for option in ["--t-end", "--mode", "--csv", "--set", "--baumgarte", "--rtol"] {
            says(
                &["run", "x", option, "--json"],
                &format!("invalid value '--json' for '{option} <"),
            );
            says(&["run", "x", option, "--json"], "expected a value, not an option");
        }
        says(&["run", "x", "--method", "--json"], "a value is required for '--method <NAME>'");
    }

    #[test]
    fn names_are_the_runtimes() {
        let names = |values: &[_]| -> Vec<String> {
            values
                .iter()
                .filter_map(|v: &MethodName| v.to_possible_value())
                .map(|v| v.get_name().to_string())
                .collect()
        };
        assert_eq!(names(MethodName::value_variants()), Method::ALL.map(Method::name));
        for m in MethodName::value_variants() {
            let name = m.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(Method::from(*m).name(), name);
        }
        let stabilizations: Vec<String> = StabilizationName::value_variants()
            .iter()
            .map(|v| v.to_possible_value().unwrap().get_name().to_string())
            .collect();
        assert_eq!(stabilizations, Stabilization::NAMES);
        for s in StabilizationName::value_variants() {
            let name = s.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(stabilization(Some(*s), None, Stabilization::None).unwrap().name(), name);
        }
    }

    #[test]
    fn stabilization_options() {
        assert_eq!(run(&["run", "x"]).stabilization, Stabilization::Auto);
        assert_eq!(
            run(&["run", "x", "--stabilization", "none"]).stabilization,
            Stabilization::None
        );
        assert!(matches!(
            run(&["run", "x", "--stabilization=projection"]).stabilization,
            Stabilization::Projection(_)
        ));
        assert_eq!(
            run(&["run", "x", "--stabilization", "baumgarte"]).stabilization,
            Stabilization::baumgarte(DEFAULT_BAUMGARTE_GAIN)
        );
        // --baumgarte implies the method; BETA defaults to ALPHA; the order does not matter.
        assert_eq!(
            run(&["run", "x", "--baumgarte", "5"]).stabilization,
            Stabilization::Baumgarte { alpha: 5.0, beta: 5.0 }
        );
        assert_eq!(
            run(&["run", "x", "--baumgarte", "2,3", "--stabilization", "baumgarte"]).stabilization,
            Stabilization::Baumgarte { alpha: 2.0, beta: 3.0 }
        );
        let r = run(&["run", "x", "--method", "rk4", "--dt", "0.01"]);
        assert_eq!((r.method, r.dt), (Method::Rk4, Some(0.01)));
        assert_eq!(run(&["run", "x", "--method=radau5"]).method, Method::Radau5);
        assert_eq!(run(&["run", "x", "--backend", "interpreted"]).backend, Backend::Interpreted);
    }

    #[test]
    fn work_precision_bench_and_stress() {
        let Command::WorkPrecision(w) = p(&[
            "work-precision",
            "pendulum",
            "--methods",
            "dopri5, rk4,dopri5",
            "--tols=1e-4,1e-6",
            "--steps",
            "0.01",
            "--repeats",
            "2",
            "--long",
            "100",
            "--baumgarte",
            "3",
            "--set",
            "g=1",
        ])
        .unwrap() else {
            panic!()
        };
        assert_eq!(w.model, "pendulum");
        assert_eq!(w.methods, Some(vec![Method::Dopri5, Method::Rk4]));
        assert_eq!(w.tols, Some(vec![1e-4, 1e-6]));
        assert_eq!(w.steps, Some(vec![0.01]));
        assert_eq!((w.repeats, w.long), (2, Some(100.0)));
        assert_eq!(w.stabilization, Stabilization::baumgarte(3.0));
        assert_eq!(w.sets, vec![("g".into(), 1.0)]);
        // The defaults; a later list replaces an earlier one.
        assert_eq!(
            p(&["work-precision", "x"]).unwrap(),
            Command::WorkPrecision(WorkPrecisionArgs {
                stabilization: Stabilization::Auto,
                ..WorkPrecisionArgs::new("x")
            })
        );
        let Command::WorkPrecision(w) =
            p(&["work-precision", "x", "--tols", "1e-3,1e-4", "--tols", "1e-5"]).unwrap()
        else {
            panic!()
        };
        assert_eq!(w.tols, Some(vec![1e-5]));
        assert_eq!(
            p(&["bench", "pendulum", "--seconds=0.5", "--json"]).unwrap(),
            Command::Bench(BenchArgs { seconds: 0.5, json: true, ..BenchArgs::new("pendulum") })
        );
        assert_eq!(
            p(&["stress"]).unwrap(),
            Command::Stress(StressArgs { out: "docs/stress".into(), quick: false })
        );
        assert_eq!(
            p(&["stress", "--quick", "--out=x"]).unwrap(),
            Command::Stress(StressArgs { out: "x".into(), quick: true })
        );
    }

    #[test]
    fn help_and_version_are_printed() {
        let printed = |args: &[&str]| match p(args).unwrap() {
            Command::Print(text) => text,
            other => panic!("{args:?}: {other:?}"),
        };
        for command in ["run", "list", "bench", "work-precision", "stress", "check", "paper"] {
            for args in [&["help", command][..], &[command, "--help"], &[command, "-h"]] {
                assert!(
                    printed(args).contains(&format!("Usage: mechgen {command}")),
                    "{args:?}: {}",
                    printed(args)
                );
            }
        }
        assert!(printed(&["check", "models/pendulum.toml", "-h"]).contains("Usage: mechgen check"));
        assert_eq!(printed(&["--version"]), format!("mechgen {}\n", env!("CARGO_PKG_VERSION")));
        assert_eq!(printed(&["-V"]), printed(&["--version"]));
        assert_eq!(printed(&["help"]), printed(&["--help"]));
    }
}
