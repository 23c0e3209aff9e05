//! Hand-written argument parsing (no dependencies): `mechgen [list | run MODEL [options] | help]`.

use super::{suggest, CliError};
use std::path::PathBuf;

/// The model run by `mechgen` without arguments.
pub const DEFAULT_MODEL: &str = "sphere_skew_lines";
/// Integrators the `--method` option accepts.
pub const METHODS: &[&str] = &["dopri5"];
/// Backends the `--backend` option accepts.
pub const BACKENDS: &[&str] = &["generated", "interpreted"];

/// Every option of `mechgen run`, for error messages and did-you-mean.
const RUN_OPTIONS: &[&str] = &[
    "--mode",
    "--t-end",
    "--method",
    "--rtol",
    "--atol",
    "--dt",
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
    Bench(super::bench::BenchArgs),
}

/// Which usage text to print.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HelpTopic {
    General,
    Run,
    List,
    Bench,
}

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
    pub method: &'static str,
    pub rtol: f64,
    pub atol: f64,
    pub dt: Option<f64>,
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
            method: METHODS[0],
            rtol: 1e-8,
            atol: 1e-10,
            dt: None,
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
fn option_value(args: &[String], i: &mut usize, name: &str, inline: &Option<String>) -> Result<String, CliError> {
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
    match first.as_str() {
        "-h" | "--help" => Ok(Command::Help(HelpTopic::General)),
        "help" => match args.get(1).map(String::as_str) {
            None => Ok(Command::Help(HelpTopic::General)),
            Some("run") => Ok(Command::Help(HelpTopic::Run)),
            Some("list") => Ok(Command::Help(HelpTopic::List)),
            Some("bench") => Ok(Command::Help(HelpTopic::Bench)),
            Some(other) => Err(CliError::usage(format!("no help on '{other}'; topics: run, list, bench"))),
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
            if args[1..].iter().any(|a| a == "-h" || a == "--help") {
                return Ok(Command::Help(HelpTopic::Run));
            }
            parse_run(&args[1..]).map(Command::Run)
        }
        "paper" => match &args[1..] {
            [] => Ok(Command::Paper("out/paper".into())),
            [o, dir] if o == "--out" => Ok(Command::Paper(dir.into())),
            [o] if o.starts_with("--out=") => Ok(Command::Paper(o["--out=".len()..].into())),
            _ => Err(CliError::usage("usage: mechgen paper [--out DIR]")),
        },
        "bench" => {
            if args[1..].iter().any(|a| a == "-h" || a == "--help") {
                return Ok(Command::Help(HelpTopic::Bench));
            }
            parse_bench(&args[1..]).map(Command::Bench)
        }
        "check" => match args.get(1) {
            Some(f) => Ok(Command::Check(f.clone())),
            None => Err(CliError::usage("'mechgen check' needs a model file")),
        },
        other if other.starts_with('-') => Err(CliError::usage(format!(
            "unknown option '{other}' before a command; usage: mechgen [list | run MODEL [options] | help]"
        ))),
        other => Err(CliError::usage(format!(
            "unknown command '{other}'{}; commands: list, run, paper, check, bench, help",
            suggest(other, ["list", "run", "paper", "check", "bench", "help"])
        ))),
    }
}

fn parse_run(args: &[String]) -> Result<RunArgs, CliError> {
    let mut model: Option<String> = None;
    let mut run = RunArgs::new("");
    let mut i = 0;
    while i < args.len() {
        let arg = &args[i];
        i += 1;
        if !arg.starts_with("--") || arg == "--" {
            if arg.starts_with('-') && arg.len() > 1 {
                return Err(unknown_option(arg));
            }
            if let Some(m) = &model {
                return Err(CliError::usage(format!("more than one model given: '{m}' and '{arg}'")));
            }
            model = Some(arg.clone());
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
                    return Err(CliError::usage(format!("--t-end must be > 0 (the run starts at t = 0), got {v}")));
                }
                run.t_end = v;
            }
            "--method" => {
                let v = value()?;
                run.method = METHODS.iter().copied().find(|m| *m == v).ok_or_else(|| {
                    CliError::usage(format!(
                        "unknown method '{v}'{}; available: {}",
                        suggest(&v, METHODS.iter().copied()),
                        METHODS.join(", ")
                    ))
                })?;
            }
            "--rtol" => {
                let v = number(name, &value()?)?;
                if v <= 0.0 {
                    return Err(CliError::usage(format!("--rtol must be > 0, got {v}")));
                }
                run.rtol = v;
            }
            "--atol" => {
                let v = number(name, &value()?)?;
                if v < 0.0 {
                    return Err(CliError::usage(format!("--atol must be >= 0, got {v}")));
                }
                run.atol = v;
            }
            "--dt" => {
                let v = number(name, &value()?)?;
                if v <= 0.0 {
                    return Err(CliError::usage(format!("--dt must be > 0, got {v}")));
                }
                run.dt = Some(v);
            }
            "--sample" => {
                let v = number(name, &value()?)?;
                if v <= 0.0 {
                    return Err(CliError::usage(format!("--sample must be > 0, got {v}")));
                }
                run.sample = Some(v);
            }
            "--set" => {
                let v = value()?;
                let Some((pname, pvalue)) = v.split_once('=') else {
                    return Err(CliError::usage(format!("--set needs NAME=VALUE, got '{v}'")));
                };
                let pname = pname.trim();
                if pname.is_empty() {
                    return Err(CliError::usage(format!("--set needs NAME=VALUE, got '{v}'")));
                }
                let x = number(&format!("--set {pname}"), pvalue.trim())?;
                run.sets.push((pname.to_string(), x));
            }
            "--backend" => {
                let v = value()?;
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
    run.model = model.ok_or_else(|| CliError::usage("'mechgen run' needs a MODEL (see 'mechgen list')"))?;
    Ok(run)
}

/// Options of `mechgen bench`.
const BENCH_OPTIONS: &[&str] = &["--mode", "--json", "--seconds", "--help"];

fn parse_bench(args: &[String]) -> Result<super::bench::BenchArgs, CliError> {
    let mut model: Option<String> = None;
    let mut bench = super::bench::BenchArgs::new("");
    let mut i = 0;
    while i < args.len() {
        let arg = &args[i];
        i += 1;
        if !arg.starts_with("--") {
            if arg.starts_with('-') && arg.len() > 1 {
                return Err(unknown_bench_option(arg));
            }
            if let Some(m) = &model {
                return Err(CliError::usage(format!("more than one model given: '{m}' and '{arg}'")));
            }
            model = Some(arg.clone());
            continue;
        }
        let (name, inline) = split_option(arg);
        let mut value = || option_value(args, &mut i, name, &inline);
        match name {
            "--mode" => bench.mode = Some(value()?),
            "--seconds" => {
                let v = number(name, &value()?)?;
                if v <= 0.0 {
                    return Err(CliError::usage(format!("--seconds must be > 0, got {v}")));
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
    bench.model = model.ok_or_else(|| CliError::usage("'mechgen bench' needs a MODEL (see 'mechgen list')"))?;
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
        let Command::Run(r) =
            p(&["run", "--t-end=2", "pendulum", "--set", "g=0", "--set", "l=2", "--json", "--dt", "1e-3"]).unwrap()
        else {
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
    }
}
