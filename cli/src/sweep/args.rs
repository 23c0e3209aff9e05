//! The options of `mechgen sweep` and `mechgen sweep merge`, as clap parses them
//! ([`SweepCli`]) and as the sweep takes them ([`SweepArgs`]).

use super::cases::{self, Dist, GridAxis};
use super::merge::MergeArgs;
use crate::run::args::{RunArgs, SimCli};
use crate::values::{csv_path, value};
use clap::{Args, Subcommand};
use mechgen_driver::CliError;
use std::path::PathBuf;

/// What `mechgen sweep …` asks for: a sweep, or the merge of its shards' tables.
#[derive(Clone, Debug, PartialEq)]
pub enum SweepCommand {
    Sweep(Box<SweepArgs>),
    Merge(MergeArgs),
}

/// Where the cases come from, as the command line gives it.
#[derive(Clone, Debug, PartialEq)]
pub enum CaseSpec {
    Grid(Vec<GridAxis>),
    Random {
        count: usize,
        seed: u64,
        dists: Vec<cases::Dist>,
    },
    /// `--cases FILE.csv`, read when the sweep starts.
    File(PathBuf),
}

/// The options of `mechgen sweep`, checked for form.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepArgs {
    /// The model and the settings of every run (its `csv`, `sample` and `json` unused).
    pub run: RunArgs,
    pub cases: CaseSpec,
    /// Worker threads; 0: one per core.
    pub jobs: usize,
    /// `(K, N)`: the K-th of N slices of the case list; `(1, 1)`, all of it.
    pub shard: (usize, usize),
    /// `None` or `-`: standard output.
    pub out: Option<PathBuf>,
    /// Events with their own columns.
    pub events: usize,
    /// `--plot COLUMN`: a heat map of the column over the two grid axes.
    pub plot: Option<String>,
    pub json: bool,
}

pub(crate) const SWEEP_LONG_ABOUT: &str = "\
Runs one model many times, on every core: over a grid of values (the Cartesian product of the
--grid axes), over random draws (--random N with a --dist per varied name), or over the rows of a
table (--cases FILE.csv). A varied NAME is a parameter, an initial coordinate q.X (prescribed:
held fixed by the consistent initialization) or an initial velocity u.vX (which the constraints
must allow: a case whose projection moves it fails). Every run has the settings of 'mechgen run'.

Writes one row per run, in case order whatever --jobs: the case index, the varied values, status
(ok, or the class of failure) and message, the start and final modes, t_final, steps, rhs_evals,
the number of events and the first K events (time, kind, contact, q), the final q, u and
outputs, the largest constraint residuals and wall_s. A failing run is a row, never the end of
the sweep. 'mechgen sweep merge OUT SHARDS...' joins the tables of --shard K/N runs.";

const SWEEP_AFTER_HELP: &str = "\
The table is CSV, written under a temporary name and renamed when the sweep ends (--out, or
standard output); its first lines are comments (# model, options, cases, sweep id, shard) that
'mechgen sweep merge' checks: read it with pandas.read_csv(f, comment='#'). A progress bar goes
to standard error when it is a terminal, the summary (or --json) to standard output (standard
error when the table is on standard output).

Exit codes: 0 every run ended ok, 1 some did not (the whole table is written; their rows say
why) or the table could not be written, 2 bad input.";

/// `mechgen sweep`, as clap parses it.
#[derive(Args, Debug)]
#[command(
    after_help = SWEEP_AFTER_HELP,
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
pub(crate) struct SweepCli {
    #[command(subcommand)]
    merge: Option<SweepCmd>,
    /// A compiled model's name (see 'mechgen list') or the path of a .toml model file
    #[arg(required = true)]
    model: Option<String>,
    #[command(flatten)]
    sim: SimCli,
    /// A grid axis: NAME=START:STOP:COUNT (COUNT values, both ends included) or NAME=V1,V2,...;
    /// repeatable: the Cartesian product, the first axis varying slowest
    #[arg(long, value_name = "NAME=START:STOP:COUNT|NAME=V1,V2,..", value_parser = grid_axis,
          allow_hyphen_values = true)]
    grid: Vec<GridAxis>,
    /// N random cases, each varied NAME drawn by its --dist
    #[arg(long, value_name = "N", value_parser = case_count)]
    random: Option<usize>,
    /// The seed of --random: case i draws from stream i of ChaCha8 seeded with S
    #[arg(long, value_name = "S", default_value_t = 0, requires = "random")]
    seed: u64,
    /// The law of a varied NAME of --random: NAME=uniform(A,B) or NAME=normal(MU,SIGMA); repeatable
    #[arg(long, value_name = "NAME=uniform(A,B)|NAME=normal(MU,SIGMA)", value_parser = dist,
          allow_hyphen_values = true, requires = "random")]
    dist: Vec<Dist>,
    /// One case per row of a CSV file: a header of varied names, then numbers
    #[arg(long, value_name = "FILE.csv", value_parser = csv_path)]
    cases: Option<PathBuf>,
    /// Worker threads, >= 1 [default: one per core]
    #[arg(long, value_name = "N", value_parser = jobs)]
    jobs: Option<usize>,
    /// Run the K-th of N contiguous slices of the case list (a job array over machines)
    #[arg(long, value_name = "K/N", value_parser = shard)]
    shard: Option<(usize, usize)>,
    /// The table, CSV (- : standard output) [default: standard output]
    #[arg(long, value_name = "FILE.csv", value_parser = csv_path, allow_hyphen_values = true)]
    out: Option<PathBuf>,
    /// Events with their own columns (event1.t, event1.kind, ...)
    #[arg(long, value_name = "K", default_value_t = 4, value_parser = event_count)]
    events: usize,
    /// A heat map of a numeric COLUMN over the two --grid axes, beside --out (OUT-COLUMN.svg
    /// and .png)
    #[arg(long, value_name = "COLUMN", value_parser = value)]
    plot: Option<String>,
    /// Print the summary as one JSON object
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand, Debug)]
enum SweepCmd {
    /// Join the tables of the shards of one sweep (--shard K/N) into the sweep's table
    #[command(after_help = "Exit codes: 0 success, 1 the table could not be written, 2 bad \
                            input (files that are not the shards of one sweep, or not all of \
                            them).")]
    Merge(MergeCli),
}

#[derive(Args, Debug)]
struct MergeCli {
    /// The merged table (CSV), written under a temporary name and renamed
    #[arg(value_name = "OUT", value_parser = csv_path)]
    out: PathBuf,
    /// The shards' tables, in any order
    #[arg(value_name = "SHARD_FILES", required = true, num_args = 1..)]
    shards: Vec<PathBuf>,
}

impl SweepCli {
    pub(crate) fn resolve(self) -> Result<SweepCommand, CliError> {
        if let Some(SweepCmd::Merge(m)) = self.merge {
            return Ok(SweepCommand::Merge(MergeArgs { out: m.out, shards: m.shards }));
        }
        let model = self.model.unwrap_or_default();
        let run = self.sim.resolve(&model)?;
        let cases = match (self.grid.is_empty(), self.random, self.cases) {
            (false, None, None) => CaseSpec::Grid(self.grid),
            (true, Some(count), None) => {
                if self.dist.is_empty() {
                    return Err(CliError::usage(
                        "--random N draws each varied name by its law: add --dist \
                         NAME=uniform(A,B) or --dist NAME=normal(MU,SIGMA)",
                    ));
                }
                CaseSpec::Random { count, seed: self.seed, dists: self.dist }
            }
            (true, None, Some(file)) => CaseSpec::File(file),
            (true, None, None) => {
                return Err(CliError::usage(
                    "a sweep needs its cases: --grid NAME=START:STOP:COUNT (repeatable), \
                     --random N with --dist, or --cases FILE.csv",
                ))
            }
            _ => {
                return Err(CliError::usage(
                    "give the cases one way: --grid, --random or --cases, not more than one",
                ))
            }
        };
        Ok(SweepCommand::Sweep(Box::new(SweepArgs {
            run,
            cases,
            jobs: self.jobs.unwrap_or(0),
            shard: self.shard.unwrap_or((1, 1)),
            out: self.out,
            events: self.events,
            plot: self.plot,
            json: self.json,
        })))
    }
}

fn grid_axis(s: &str) -> Result<GridAxis, String> {
    value(s)?;
    cases::parse_grid(s)
}

fn dist(s: &str) -> Result<Dist, String> {
    value(s)?;
    cases::parse_dist(s)
}

fn shard(s: &str) -> Result<(usize, usize), String> {
    value(s)?;
    cases::parse_shard(s)
}

/// `--random N`: from 1 to [`cases::MAX_CASES`].
fn case_count(s: &str) -> Result<usize, String> {
    value(s)?;
    match s.parse::<usize>() {
        Ok(n) if (1..=cases::MAX_CASES).contains(&n) => Ok(n),
        _ => Err(format!("needs a whole number from 1 to {}", cases::MAX_CASES)),
    }
}

/// `--jobs N`: from 1 to 1024.
fn jobs(s: &str) -> Result<usize, String> {
    value(s)?;
    match s.parse::<usize>() {
        Ok(n) if (1..=1024).contains(&n) => Ok(n),
        _ => Err("needs a whole number from 1 to 1024".into()),
    }
}

/// `--events K`: from 0 to 64.
fn event_count(s: &str) -> Result<usize, String> {
    value(s)?;
    match s.parse::<usize>() {
        Ok(n) if n <= 64 => Ok(n),
        _ => Err("needs a whole number from 0 to 64".into()),
    }
}
