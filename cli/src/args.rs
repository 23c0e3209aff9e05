//! Hand-written argument parsing (no dependencies): `mechgen [list | run MODEL [options] |
//! work-precision MODEL [options] | bench | paper | stress | check | help]`.

use super::study_args::StressArgs;
use super::study_args::{Reference, WorkPrecisionArgs};
use super::{suggest, CliError};
use mechgen_runtime::{Method, ProjectionOptions, Stabilization};
use std::path::PathBuf;

/// The model run by `mechgen` without arguments.
pub const DEFAULT_MODEL: &str = "sphere_skew_lines";
/// Integrators the `--method` option accepts (the names of `Method::ALL`).
pub const METHODS: &[&str] = &["rk4", "dopri5", "dop853", "radau5"];
/// Backends the `--backend` option accepts.
pub const BACKENDS: &[&str] = &["generated", "interpreted"];
/// Gain `α = β` of `--stabilization baumgarte` without `--baumgarte`, 1/time: the residuals then
/// decay like `e^(−10 t)`, faster than the motion of the unit-sized models (pendulum period ≈ 2)
/// while the eigenvalue −10 stays far inside the stability region of the explicit methods at
/// their usual step sizes.
pub const DEFAULT_BAUMGARTE_GAIN: f64 = 10.0;

/// Every option of `mechgen run`, for error messages and did-you-mean.
const RUN_OPTIONS: &[&str] = &[
    "--mode",
    "--t-end",
    "--method",
    "--rtol",
    "--atol",
    "--dt",
    "--stabilization",
    "--baumgarte",
    "--set",
    "--backend",
    "--no-switch",
    "--csv",
    "--sample",
    "--json",
    "--help",
];

/// What to do.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    Help(HelpTopic),
    Version,
    List,
    Run(RunArgs),
    Check(String),
    /// `mechgen paper [--out DIR]`.
    Paper(std::path::PathBuf),
    /// `mechgen bench MODEL [--mode NAME] [--json] [--seconds S]`.
    Bench(super::study_args::BenchArgs),
    /// `mechgen work-precision MODEL [options]`.
    WorkPrecision(WorkPrecisionArgs),
    /// `mechgen stress [--out DIR] [--quick]`.
    Stress(StressArgs),
}

/// Which usage text to print.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HelpTopic {
    General,
    Run,
    List,
    Bench,
    WorkPrecision,
    Stress,
    Check,
    Paper,
}

/// The topics of `mechgen help TOPIC`, with the command names they document.
const HELP_TOPICS: &[(&str, HelpTopic)] = &[
    ("run", HelpTopic::Run),
    ("list", HelpTopic::List),
    ("bench", HelpTopic::Bench),
    ("work-precision", HelpTopic::WorkPrecision),
    ("stress", HelpTopic::Stress),
    ("check", HelpTopic::Check),
    ("paper", HelpTopic::Paper),
];

/// The commands, for did-you-mean.
const COMMANDS: &[&str] =
    &["list", "run", "work-precision", "paper", "check", "bench", "stress", "help"];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    Generated,
    Interpreted,
}

/// The options of `mechgen run`, parsed and checked for form (not yet against the model).
#[derive(Clone, Debug, PartialEq)]
pub struct RunArgs {
    pub model: String,
    /// `None`: the model's default mode.
    pub mode: Option<String>,
    pub t_end: f64,
    pub method: Method,
    pub rtol: f64,
    pub atol: f64,
    /// Initial step of the adaptive methods, the fixed step of RK4 (which requires it).
    pub dt: Option<f64>,
    pub stabilization: Stabilization,
    /// `--set NAME=VALUE`, in command-line order (a later one wins).
    pub sets: Vec<(String, f64)>,
    pub backend: Backend,
    pub no_switch: bool,
    pub csv: Option<PathBuf>,
    pub sample: Option<f64>,
    pub json: bool,
}

impl RunArgs {
    /// The defaults of SPEC §8 for `model`.
    pub fn new(model: &str) -> Self {
        Self {
            model: model.to_string(),
            mode: None,
            t_end: 10.0,
            method: Method::Dopri5,
            rtol: 1e-8,
            atol: 1e-10,
            dt: None,
            stabilization: Stabilization::Auto,
            sets: Vec::new(),
            backend: Backend::Generated,
            no_switch: false,
            csv: None,
            sample: None,
            json: false,
        }
    }
}

fn is_help(a: &str) -> bool {
    matches!(a, "-h" | "--help" | "help")
}

/// `--name=value` as `("--name", Some("value"))`, `--name` as `("--name", None)`.
fn split_option(arg: &str) -> (&str, Option<String>) {
    match arg.split_once('=') {
        Some((n, v)) => (n, Some(v.to_string())),
        None => (arg, None),
    }
}

/// The value of option `name`: given inline (`--name=value`), or the next argument, which must
/// not be another option (so `--t-end --json` is a missing value, not `--json` as a number).
fn option_value(
    args: &[String],
    i: &mut usize,
    name: &str,
    inline: &Option<String>,
) -> Result<String, CliError> {
    if let Some(v) = inline {
        return Ok(v.clone());
    }
    match args.get(*i) {
        Some(v) if !v.starts_with("--") => {
            *i += 1;
            Ok(v.clone())
        }
        _ => Err(CliError::usage(format!("option {name} needs a value"))),
    }
}

/// Parses the arguments after the program name.
pub fn parse(args: &[String]) -> Result<Command, CliError> {
    let Some(first) = args.first() else {
        return Ok(Command::Run(RunArgs::new(DEFAULT_MODEL)));
    };
    // `mechgen CMD --help` (or `-h` anywhere after CMD) prints the command's help.
    let asks_help = || args[1..].iter().any(|a| a == "-h" || a == "--help");
    match first.as_str() {
        "-h" | "--help" => Ok(Command::Help(HelpTopic::General)),
        "help" => match args.get(1).map(String::as_str) {
            None => Ok(Command::Help(HelpTopic::General)),
            Some(topic) => HELP_TOPICS.iter().find(|(name, _)| *name == topic).map(|&(_, t)| Command::Help(t)).ok_or_else(|| {
                CliError::usage(format!(
                    "no help on '{topic}'{}; topics: {}",
                    suggest(topic, HELP_TOPICS.iter().map(|(name, _)| *name)),
                    HELP_TOPICS.iter().map(|(name, _)| *name).collect::<Vec<_>>().join(", ")
                ))
            }),
        },
        "-V" | "--version" => Ok(Command::Version),
        "list" => {
            if args[1..].iter().any(|a| is_help(a)) {
                return Ok(Command::Help(HelpTopic::List));
            }
            match args.get(1) {
                None => Ok(Command::List),
                Some(a) => Err(CliError::usage(format!("'mechgen list' takes no arguments, got '{a}'"))),
            }
        }
        "run" => {
            if asks_help() {
                return Ok(Command::Help(HelpTopic::Run));
            }
            parse_run(&args[1..]).map(Command::Run)
        }
        "work-precision" => {
            if asks_help() {
                return Ok(Command::Help(HelpTopic::WorkPrecision));
            }
            parse_work_precision(&args[1..]).map(Command::WorkPrecision)
        }
        "paper" if asks_help() => Ok(Command::Help(HelpTopic::Paper)),
        "paper" => {
            let dir: PathBuf = match &args[1..] {
                [] => "out/paper".into(),
                [o, dir] if o == "--out" => dir.into(),
                [o] if o.starts_with("--out=") => o["--out=".len()..].into(),
                _ => return Err(CliError::usage("usage: mechgen paper [--out DIR]")),
            };
            not_a_file("--out", &dir)?;
            Ok(Command::Paper(dir))
        }
        "stress" => {
            if asks_help() {
                return Ok(Command::Help(HelpTopic::Stress));
            }
            parse_stress(&args[1..]).map(Command::Stress)
        }
        "bench" => {
            if asks_help() {
                return Ok(Command::Help(HelpTopic::Bench));
            }
            parse_bench(&args[1..]).map(Command::Bench)
        }
        "check" if asks_help() => Ok(Command::Help(HelpTopic::Check)),
        "check" => match args.get(1) {
            Some(f) => Ok(Command::Check(f.clone())),
            None => Err(CliError::usage("'mechgen check' needs a model file")),
        },
        other if other.starts_with('-') => Err(CliError::usage(format!(
            "unknown option '{other}' before a command; usage: mechgen [list | run MODEL [options] | help]"
        ))),
        other => Err(CliError::usage(format!(
            "unknown command '{other}'{}; commands: {}",
            suggest(other, COMMANDS.iter().copied()),
            COMMANDS.join(", ")
        ))),
    }
}

/// `--method NAME`.
fn parse_method(name: &str) -> Result<Method, CliError> {
    Method::from_name(name).ok_or_else(|| {
        CliError::usage(format!(
            "unknown method '{name}'{}; available: {}",
            suggest(name, METHODS.iter().copied()),
            METHODS.join(", ")
        ))
    })
}

/// The hint for a fixed-step method without a step size.
const RK4_NEEDS_DT: &str =
    "--method rk4 takes fixed steps and needs the step size: add --dt H (e.g. --dt 1e-3), \
                            or use an adaptive method (dopri5, dop853, radau5)";

/// `--stabilization NAME` and `--baumgarte ALPHA[,BETA]` as given (in any order); resolved into
/// one [`Stabilization`] once all options are read.
#[derive(Default)]
struct StabilizationChoice {
    /// `--stabilization`, with the default settings of the named method.
    named: Option<Stabilization>,
    /// `--baumgarte`: `(α, β)`.
    gains: Option<(f64, f64)>,
}

impl StabilizationChoice {
    fn set_name(&mut self, v: &str) -> Result<(), CliError> {
        self.named = Some(match v {
            "auto" => Stabilization::Auto,
            "none" => Stabilization::None,
            "baumgarte" => Stabilization::baumgarte(DEFAULT_BAUMGARTE_GAIN),
            "projection" => Stabilization::Projection(ProjectionOptions::default()),
            _ => {
                return Err(CliError::usage(format!(
                    "unknown stabilization '{v}'{}; available: {}",
                    suggest(v, Stabilization::NAMES.iter().copied()),
                    Stabilization::NAMES.join(", ")
                )))
            }
        });
        Ok(())
    }

    /// `ALPHA` or `ALPHA,BETA`: positive finite gains, `BETA = ALPHA` if left out.
    fn set_gains(&mut self, v: &str) -> Result<(), CliError> {
        let gain = |s: &str| -> Result<f64, CliError> {
            let g = number("--baumgarte", s.trim())?;
            if g <= 0.0 {
                return Err(CliError::usage(format!("--baumgarte: gains must be > 0, got {g}")));
            }
            Ok(g)
        };
        self.gains = Some(match v.split_once(',') {
            Some((a, b)) => (gain(a)?, gain(b)?),
            None => {
                let a = gain(v)?;
                (a, a)
            }
        });
        Ok(())
    }

    fn resolve(&self) -> Result<Stabilization, CliError> {
        match (self.named, self.gains) {
            (named, None) => Ok(named.unwrap_or_default()),
            // `--baumgarte` alone implies the method.
            (None | Some(Stabilization::Baumgarte { .. }), Some((alpha, beta))) => Ok(Stabilization::Baumgarte { alpha, beta }),
            (Some(other), Some(_)) => Err(CliError::usage(format!(
                "--baumgarte gives the gains of --stabilization baumgarte, not of '{}'; drop one of the two",
                other.name()
            ))),
        }
    }
}

/// `--set NAME=VALUE`.
fn parse_set(v: &str) -> Result<(String, f64), CliError> {
    let Some((pname, pvalue)) = v.split_once('=') else {
        return Err(CliError::usage(format!("--set needs NAME=VALUE, got '{v}'")));
    };
    let pname = pname.trim();
    if pname.is_empty() {
        return Err(CliError::usage(format!("--set needs NAME=VALUE, got '{v}'")));
    }
    let x = number(&format!("--set {pname}"), pvalue.trim())?;
    Ok((pname.to_string(), x))
}

/// A number `> 0` for option `name`.
fn positive(name: &str, v: &str) -> Result<f64, CliError> {
    let x = number(name, v)?;
    if x <= 0.0 {
        return Err(CliError::usage(format!("{name} must be > 0, got {x}")));
    }
    Ok(x)
}

/// The smallest `--rtol` (`--tols`) accepted: ten machine epsilons. Below it no integrator can
/// meet the tolerance in `f64` arithmetic, and a run would only fail at its first step.
pub const MIN_RTOL: f64 = 10.0 * f64::EPSILON;

/// The most CSV rows (`--sample`) and fixed steps (rk4's `--dt`, work-precision's `--steps`) a
/// command takes, refused up front rather than run into: 10 million (a CSV of about 2 GB for the
/// sphere; the runtime's own step cap, `SimOptions::max_steps`, is the same).
pub const MAX_COUNT: f64 = 1e7;

/// The longest `bench --seconds`: an hour per measurement.
pub const MAX_BENCH_SECONDS: f64 = 3600.0;

/// `span / step` within [`MAX_COUNT`], or a usage error naming `what` (`"--sample"`, `"--dt"`).
fn count_within(what: &str, step: f64, span: f64, unit: &str) -> Result<(), CliError> {
    let count = span / step;
    if count > MAX_COUNT {
        return Err(CliError::usage(format!(
            "{what} {step:e} over t = 0 .. {span} means {count:.1e} {unit}; at most {MAX_COUNT:.0e} (raise {what} or shorten the run)"
        )));
    }
    Ok(())
}

/// `rtol` at least [`MIN_RTOL`].
fn reachable_rtol(what: &str, rtol: f64) -> Result<(), CliError> {
    if rtol < MIN_RTOL {
        return Err(CliError::usage(format!(
            "{what} {rtol:e} is below what f64 arithmetic can reach; use at least {MIN_RTOL:.1e} (ten machine epsilons)"
        )));
    }
    Ok(())
}

/// A comma-separated list `a,b,c` of option `name`, each item parsed by `item`; not empty.
fn list<T>(
    name: &str,
    v: &str,
    item: impl Fn(&str) -> Result<T, CliError>,
) -> Result<Vec<T>, CliError> {
    let items: Vec<&str> = v.split(',').map(str::trim).collect();
    if items.iter().any(|s| s.is_empty()) {
        return Err(CliError::usage(format!(
            "{name} needs a comma-separated list without empty items, got '{v}'"
        )));
    }
    items.into_iter().map(item).collect()
}

fn parse_run(args: &[String]) -> Result<RunArgs, CliError> {
    let mut model: Option<String> = None;
    let mut run = RunArgs::new("");
    let mut stabilization = StabilizationChoice::default();
    let mut backend_given = false;
    let mut i = 0;
    while i < args.len() {
        let arg = &args[i];
        i += 1;
        if !arg.starts_with("--") || arg == "--" {
            positional_model(arg, &mut model, unknown_option)?;
            continue;
        }
        // `--name=value` or `--name value`.
        let (name, inline) = split_option(arg);
        let flag = |inline: &Option<String>| match inline {
            Some(_) => Err(CliError::usage(format!("option {name} takes no value"))),
            None => Ok(()),
        };
        let mut value = || option_value(args, &mut i, name, &inline);
        match name {
            "--mode" => run.mode = Some(value()?),
            "--t-end" => {
                let v = number(name, &value()?)?;
                if v <= 0.0 {
                    return Err(CliError::usage(format!(
                        "--t-end must be > 0 (the run starts at t = 0), got {v}"
                    )));
                }
                run.t_end = v;
            }
            "--method" => run.method = parse_method(&value()?)?,
            "--rtol" => run.rtol = positive(name, &value()?)?,
            "--atol" => {
                let v = number(name, &value()?)?;
                if v < 0.0 {
                    return Err(CliError::usage(format!("--atol must be >= 0, got {v}")));
                }
                run.atol = v;
            }
            "--dt" => run.dt = Some(positive(name, &value()?)?),
            "--sample" => run.sample = Some(positive(name, &value()?)?),
            "--stabilization" => stabilization.set_name(&value()?)?,
            "--baumgarte" => stabilization.set_gains(&value()?)?,
            "--set" => run.sets.push(parse_set(&value()?)?),
            "--backend" => {
                let v = value()?;
                backend_given = true;
                run.backend = match v.as_str() {
                    "generated" => Backend::Generated,
                    "interpreted" => Backend::Interpreted,
                    _ => {
                        return Err(CliError::usage(format!(
                            "unknown backend '{v}'{}; available: {}",
                            suggest(&v, BACKENDS.iter().copied()),
                            BACKENDS.join(", ")
                        )))
                    }
                };
            }
            "--csv" => {
                let v = value()?;
                if v.is_empty() {
                    return Err(CliError::usage("--csv needs a file name"));
                }
                run.csv = Some(PathBuf::from(v));
            }
            "--no-switch" => {
                flag(&inline)?;
                run.no_switch = true;
            }
            "--json" => {
                flag(&inline)?;
                run.json = true;
            }
            _ => return Err(unknown_option(name)),
        }
    }
    run.model =
        model.ok_or_else(|| CliError::usage("'mechgen run' needs a MODEL (see 'mechgen list')"))?;
    run.stabilization = stabilization.resolve()?;
    if run.method == Method::Rk4 && run.dt.is_none() {
        return Err(CliError::usage(RK4_NEEDS_DT));
    }
    check_run_ranges(&run, backend_given)?;
    Ok(run)
}

/// What the options of `run` mean together, checked before anything runs.
fn check_run_ranges(run: &RunArgs, backend_given: bool) -> Result<(), CliError> {
    reachable_rtol("--rtol", run.rtol)?;
    if let Some(dt) = run.dt.filter(|_| run.method == Method::Rk4) {
        count_within("--dt", dt, run.t_end, "fixed steps")?;
    }
    if let Some(sample) = run.sample {
        if run.csv.is_none() {
            return Err(CliError::usage("--sample sets the rows of the CSV and needs --csv FILE"));
        }
        count_within("--sample", sample, run.t_end, "CSV rows")?;
    }
    if backend_given
        && run.backend == Backend::Generated
        && (run.model.ends_with(".toml") || run.model == super::model_file::STDIN)
    {
        return Err(CliError::usage(format!(
            "--backend generated runs a compiled model by its name; '{}' is a model file, which runs on the interpreted backend \
             (leave out --backend, or give --backend interpreted)",
            run.model
        )));
    }
    Ok(())
}

/// Options of `mechgen work-precision`.
const WORK_PRECISION_OPTIONS: &[&str] = &[
    "--mode",
    "--methods",
    "--tols",
    "--steps",
    "--t-end",
    "--repeats",
    "--reference",
    "--stabilization",
    "--baumgarte",
    "--set",
    "--out",
    "--long",
    "--help",
];

fn parse_work_precision(args: &[String]) -> Result<WorkPrecisionArgs, CliError> {
    let mut model: Option<String> = None;
    let mut wp = WorkPrecisionArgs::new("");
    let mut stabilization = StabilizationChoice::default();
    let unknown = |name: &str| {
        CliError::usage(format!(
            "unknown option '{name}'{} (see 'mechgen work-precision --help')",
            suggest(name, WORK_PRECISION_OPTIONS.iter().copied())
        ))
    };
    let mut i = 0;
    while i < args.len() {
        let arg = &args[i];
        i += 1;
        if !arg.starts_with("--") {
            positional_model(arg, &mut model, unknown)?;
            continue;
        }
        let (name, inline) = split_option(arg);
        let mut value = || option_value(args, &mut i, name, &inline);
        match name {
            "--mode" => wp.mode = Some(value()?),
            "--methods" => {
                let mut methods: Vec<Method> = Vec::new();
                for m in list(name, &value()?, parse_method)? {
                    // A method named twice is run once.
                    if !methods.contains(&m) {
                        methods.push(m);
                    }
                }
                wp.methods = Some(methods);
            }
            "--tols" => wp.tols = Some(list(name, &value()?, |s| positive("--tols", s))?),
            "--steps" => wp.steps = Some(list(name, &value()?, |s| positive("--steps", s))?),
            "--t-end" => wp.t_end = positive(name, &value()?)?,
            "--long" => wp.long = Some(positive(name, &value()?)?),
            "--repeats" => {
                let v = value()?;
                wp.repeats = match v.parse::<usize>() {
                    Ok(n) if n >= 1 => n,
                    _ => {
                        return Err(CliError::usage(format!(
                            "--repeats needs a whole number >= 1, got '{v}'"
                        )))
                    }
                };
            }
            "--reference" => {
                let v = value()?;
                wp.reference = match v.as_str() {
                    "dop853" => Reference::Dop853,
                    "analytic" => Reference::Analytic,
                    _ => {
                        return Err(CliError::usage(format!(
                            "unknown reference '{v}'{}; available: dop853, analytic",
                            suggest(&v, ["dop853", "analytic"])
                        )))
                    }
                };
            }
            "--stabilization" => stabilization.set_name(&value()?)?,
            "--baumgarte" => stabilization.set_gains(&value()?)?,
            "--set" => wp.sets.push(parse_set(&value()?)?),
            "--out" => {
                let v = value()?;
                if v.is_empty() {
                    return Err(CliError::usage("--out needs a directory"));
                }
                wp.out = Some(PathBuf::from(v));
            }
            _ => return Err(unknown(name)),
        }
    }
    wp.model = model.ok_or_else(|| {
        CliError::usage("'mechgen work-precision' needs a MODEL (see 'mechgen list')")
    })?;
    wp.stabilization = stabilization.resolve()?;
    for &tol in wp.tols.iter().flatten() {
        reachable_rtol("--tols", tol)?;
    }
    for &h in wp.steps.iter().flatten() {
        count_within("--steps", h, wp.t_end.max(wp.long.unwrap_or(0.0)), "fixed steps")?;
    }
    if let Some(out) = &wp.out {
        not_a_file("--out", out)?;
    }
    Ok(wp)
}

/// Options of `mechgen stress`.
const STRESS_OPTIONS: &[&str] = &["--out", "--quick", "--help"];

fn parse_stress(args: &[String]) -> Result<StressArgs, CliError> {
    let mut stress = StressArgs { out: PathBuf::from("docs/stress"), quick: false };
    let mut i = 0;
    while i < args.len() {
        let arg = &args[i];
        i += 1;
        let (name, inline) = split_option(arg);
        match name {
            "--out" => {
                let v = option_value(args, &mut i, name, &inline)?;
                if v.is_empty() {
                    return Err(CliError::usage("--out needs a directory"));
                }
                stress.out = PathBuf::from(v);
                not_a_file("--out", &stress.out)?;
            }
            "--quick" if inline.is_none() => stress.quick = true,
            "--quick" => return Err(CliError::usage("option --quick takes no value")),
            _ => {
                return Err(CliError::usage(format!(
                    "unexpected argument '{name}'{} (usage: mechgen stress [--out DIR] [--quick])",
                    suggest(name, STRESS_OPTIONS.iter().copied())
                )))
            }
        }
    }
    Ok(stress)
}

/// An output directory that is not something else already (a file, a FIFO): the command would
/// fail after its work, when it writes.
fn not_a_file(what: &str, dir: &std::path::Path) -> Result<(), CliError> {
    match std::fs::metadata(dir) {
        Ok(m) if !m.is_dir() => Err(CliError::usage(format!(
            "{what} '{}' exists and is not a directory",
            dir.display()
        ))),
        _ => Ok(()),
    }
}

/// A positional argument of a subcommand: its model, at most one; `-x` is an unknown option.
fn positional_model(
    arg: &str,
    model: &mut Option<String>,
    unknown: impl FnOnce(&str) -> CliError,
) -> Result<(), CliError> {
    if arg.starts_with('-') && arg.len() > 1 {
        return Err(unknown(arg));
    }
    if let Some(m) = model {
        return Err(CliError::usage(format!("more than one model given: '{m}' and '{arg}'")));
    }
    *model = Some(arg.to_string());
    Ok(())
}

/// Options of `mechgen bench`.
const BENCH_OPTIONS: &[&str] = &["--mode", "--json", "--seconds", "--help"];

fn parse_bench(args: &[String]) -> Result<super::study_args::BenchArgs, CliError> {
    let mut model: Option<String> = None;
    let mut bench = super::study_args::BenchArgs::new("");
    let mut i = 0;
    while i < args.len() {
        let arg = &args[i];
        i += 1;
        if !arg.starts_with("--") {
            positional_model(arg, &mut model, unknown_bench_option)?;
            continue;
        }
        let (name, inline) = split_option(arg);
        let mut value = || option_value(args, &mut i, name, &inline);
        match name {
            "--mode" => bench.mode = Some(value()?),
            "--seconds" => {
                let v = number(name, &value()?)?;
                if !(v > 0.0 && v <= MAX_BENCH_SECONDS) {
                    return Err(CliError::usage(format!("--seconds must be > 0 and at most {MAX_BENCH_SECONDS} (an hour), got {v:e}")));
                }
                bench.seconds = v;
            }
            "--json" => {
                if inline.is_some() {
                    return Err(CliError::usage("option --json takes no value"));
                }
                bench.json = true;
            }
            _ => return Err(unknown_bench_option(name)),
        }
    }
    bench.model = model
        .ok_or_else(|| CliError::usage("'mechgen bench' needs a MODEL (see 'mechgen list')"))?;
    Ok(bench)
}

fn unknown_bench_option(name: &str) -> CliError {
    CliError::usage(format!(
        "unknown option '{name}'{} (see 'mechgen bench --help')",
        suggest(name, BENCH_OPTIONS.iter().copied())
    ))
}

fn unknown_option(name: &str) -> CliError {
    CliError::usage(format!(
        "unknown option '{name}'{} (see 'mechgen run --help')",
        suggest(name, RUN_OPTIONS.iter().copied())
    ))
}

/// A finite number, or a usage error naming `what`.
fn number(what: &str, s: &str) -> Result<f64, CliError> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(CliError::usage(format!("{what}: expected a finite number, got '{s}'"))),
        Err(_) => Err(CliError::usage(format!("{what}: expected a number, got '{s}'"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(args: &[&str]) -> Result<Command, CliError> {
        parse(&args.iter().map(|s| s.to_string()).collect::<Vec<_>>())
    }

    #[test]
    fn defaults_and_options() {
        assert_eq!(p(&[]).unwrap(), Command::Run(RunArgs::new(DEFAULT_MODEL)));
        let Command::Run(r) = p(&[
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
        ])
        .unwrap() else {
            panic!()
        };
        assert_eq!(r.model, "pendulum");
        assert_eq!(r.t_end, 2.0);
        assert_eq!(r.sets, vec![("g".into(), 0.0), ("l".into(), 2.0)]);
        assert!(r.json);
        assert_eq!(r.dt, Some(1e-3));
    }

    #[test]
    fn bad_input() {
        for bad in [
            &["run", "pendulum", "--rtol", "abc"][..],
            &["run", "pendulum", "--rtol", "-1"],
            &["run", "pendulum", "--atol", "-1e-3"],
            &["run", "pendulum", "--t-end", "0"],
            &["run", "pendulum", "--t-end"],
            &["run", "pendulum", "--csv", "--json"],
            &["run", "pendulum", "--frobnicate"],
            &["run", "pendulum", "--json=1"],
            &["run", "pendulum", "--set", "g"],
            &["run", "pendulum", "--method", "rk4"],
            &["run", "pendulum", "--method", "rk5", "--dt", "1e-3"],
            &["run", "pendulum", "--stabilization", "projektion"],
            &["run", "pendulum", "--baumgarte", "0"],
            &["run", "pendulum", "--baumgarte", "1,-2"],
            &["run", "pendulum", "--baumgarte", "1,"],
            &["run", "pendulum", "--baumgarte", "5", "--stabilization", "projection"],
            &["work-precision"],
            &["work-precision", "pendulum", "--methods", "dopri5,rk5"],
            &["work-precision", "pendulum", "--tols", "1e-3,0"],
            &["work-precision", "pendulum", "--tols", "1e-3,,1e-4"],
            &["work-precision", "pendulum", "--repeats", "0"],
            &["work-precision", "pendulum", "--reference", "exact"],
            &["work-precision", "pendulum", "--frob"],
            &["stress", "--quik"],
            &["stress", "--quick=1"],
            &["run", "pendulum", "pendulum"],
            &["run"],
            &["frob"],
            &["bench"],
            &["bench", "pendulum", "--seconds", "0"],
            &["bench", "pendulum", "--seconds", "x"],
            &["bench", "pendulum", "--frob"],
            &["bench", "pendulum", "--json=1"],
        ] {
            let e = p(bad).unwrap_err();
            assert_eq!(e.code, 2, "{bad:?}");
        }
        assert!(p(&["run", "x", "--t_end", "1"]).unwrap_err().message.contains("--t-end"));
        assert!(p(&["run", "x", "--method", "rk4"]).unwrap_err().message.contains("--dt"));
        assert!(p(&["run", "x", "--method", "dopri"])
            .unwrap_err()
            .message
            .contains("did you mean 'dopri5'"));
        assert!(p(&["run", "x", "--stabilization", "baumgart"])
            .unwrap_err()
            .message
            .contains("did you mean 'baumgarte'"));
        assert!(p(&["work-precision", "x", "--tol", "1"])
            .unwrap_err()
            .message
            .contains("did you mean '--tols'"));
    }

    #[test]
    fn methods_are_the_runtime_methods() {
        assert_eq!(METHODS, Method::ALL.map(Method::name));
    }

    #[test]
    fn stabilization_options() {
        let run = |args: &[&str]| match p(args).unwrap() {
            Command::Run(r) => r,
            other => panic!("{other:?}"),
        };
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
    }

    #[test]
    fn work_precision_and_stress() {
        let Command::WorkPrecision(w) = p(&[
            "work-precision",
            "pendulum",
            "--methods",
            "dopri5,rk4,dopri5",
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
        assert_eq!(
            p(&["work-precision", "--help"]).unwrap(),
            Command::Help(HelpTopic::WorkPrecision)
        );
        assert_eq!(
            p(&["help", "work-precision"]).unwrap(),
            Command::Help(HelpTopic::WorkPrecision)
        );
        assert_eq!(
            p(&["stress"]).unwrap(),
            Command::Stress(StressArgs { out: "docs/stress".into(), quick: false })
        );
        assert_eq!(
            p(&["stress", "--quick", "--out=x"]).unwrap(),
            Command::Stress(StressArgs { out: "x".into(), quick: true })
        );
        assert_eq!(p(&["help", "stress"]).unwrap(), Command::Help(HelpTopic::Stress));
        assert_eq!(p(&["help", "check"]).unwrap(), Command::Help(HelpTopic::Check));
        assert_eq!(p(&["check", "--help"]).unwrap(), Command::Help(HelpTopic::Check));
        assert_eq!(
            p(&["check", "models/pendulum.toml", "-h"]).unwrap(),
            Command::Help(HelpTopic::Check)
        );
        assert_eq!(p(&["help", "paper"]).unwrap(), Command::Help(HelpTopic::Paper));
        assert_eq!(p(&["paper", "--help"]).unwrap(), Command::Help(HelpTopic::Paper));
    }
}
