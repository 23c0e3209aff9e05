//! `mechgen sweep`: many runs of one model over a case list (docs/sweeps.md) — a grid, random
//! draws or a table of cases — on every core, one row per case in case order, written
//! atomically as CSV; a shard of the list for one machine of many, and `mechgen sweep merge` to
//! put the shards back together.
//!
//! The runs go through [`mechgen_runtime::batch::run_batch`] in chunks of [`CHUNK`] cases, each
//! chunk's rows written before the next starts, so that memory does not grow with the sweep.

pub mod args;
pub mod cases;
pub mod merge;
pub mod table;

use crate::run::args::RunArgs;
use crate::run::csv::is_stdout;
use crate::run::runner::sim_options;
use args::{CaseSpec, SweepArgs};
use cases::{CaseList, Source};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use mechgen_driver::files::{CreateError, OutFile};
use mechgen_driver::heat_map::HeatMap;
use mechgen_driver::models::{model_source, resolve, resolve_mode, resolve_params};
use mechgen_driver::text::{h, stabilization_text};
use mechgen_driver::{emit, emit_stderr, CliError};
use mechgen_runtime::batch::{run_batch, BatchOptions, CaseOutcome, CaseRun, StartMode};
use mechgen_runtime::DynModel;
use serde_json::json;
use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;
use table::{Cell, CsvTable, Header, Kind};

/// Cases run between two writes of the table.
pub const CHUNK: usize = 4096;

/// Draws a heat map into `stem.svg` and `stem.png`, giving the files written: the figures of the
/// studies (`None` in a build without them).
pub type Draw<'a> = &'a dyn Fn(&HeatMap) -> Result<Vec<PathBuf>, CliError>;

/// What a sweep did.
#[derive(Clone, Debug)]
pub struct SweepReport {
    pub model: &'static str,
    pub backend: &'static str,
    pub cases: usize,
    pub shard: (usize, usize),
    pub range: (usize, usize),
    pub jobs: usize,
    /// Rows per status, `ok` first.
    pub status: BTreeMap<String, usize>,
    pub wall_s: f64,
    /// Summed over the runs.
    pub rhs_evals: u64,
    pub run_wall_s: f64,
    pub out: String,
    pub heat_map: Option<HeatMap>,
    pub figures: Vec<PathBuf>,
}

impl SweepReport {
    pub fn failed(&self) -> usize {
        self.status.iter().filter(|(s, _)| *s != "ok").map(|(_, n)| n).sum()
    }
}

/// Runs `mechgen sweep …`: a sweep, with the figures of the studies where this build has them, or
/// the merge of its shards.
pub fn execute_command(command: &args::SweepCommand) -> Result<(), CliError> {
    match command {
        args::SweepCommand::Merge(m) => merge::execute(m),
        #[cfg(feature = "studies")]
        args::SweepCommand::Sweep(s) => {
            execute(s, Some(&mechgen_studies::report::heat_map::write_heat_map))
        }
        #[cfg(not(feature = "studies"))]
        args::SweepCommand::Sweep(s) => execute(s, None),
    }
}

/// Runs the sweep `args` asks for and prints its summary; `draw` makes the heat map (`None`: a
/// build without figures, which refuses `--plot`). Exits 1 (after writing the whole table) when
/// a row's status is not `ok`.
pub fn execute(args: &SweepArgs, draw: Option<Draw<'_>>) -> Result<(), CliError> {
    if args.plot.is_some() && draw.is_none() {
        return Err(CliError::usage(
            "--plot draws with the figures of the studies feature, which this mechgen was built \
             without",
        ));
    }
    let mut report = run(args)?;
    if let (Some(map), Some(draw)) = (&report.heat_map, draw) {
        report.figures = draw(map)?;
    }
    let text = if args.json { format!("{}\n", json_summary(&report)) } else { human(&report) };
    if to_stdout(&args.out) {
        emit_stderr(&text);
    } else {
        emit(&text)?;
    }
    match report.failed() {
        0 => Ok(()),
        n => Err(CliError::failure(format!(
            "{n} of {} runs did not end ok (their rows say why: status, message)",
            report.range.1 - report.range.0
        ))),
    }
}

fn to_stdout(out: &Option<PathBuf>) -> bool {
    out.as_deref().is_none_or(is_stdout)
}

/// Runs the sweep and writes its table.
pub fn run(args: &SweepArgs) -> Result<SweepReport, CliError> {
    let source = match &args.cases {
        CaseSpec::Grid(axes) => Source::Grid(axes.clone()),
        CaseSpec::Random { count, seed, dists } => {
            Source::Random { count: *count, seed: *seed, dists: dists.clone() }
        }
        CaseSpec::File(path) => cases::read_table(path)?,
    };
    if let Some(out) = args.out.as_deref().filter(|o| !is_stdout(o)) {
        if out.extension().is_some_and(|e| e == "parquet") {
            return Err(CliError::usage(format!(
                "--out '{}': this mechgen writes CSV tables only (give FILE.csv)",
                out.display()
            )));
        }
    }
    let run_args = &args.run;
    let resolved = resolve(&run_args.model, run_args.backend)?;
    let info = resolved.info();
    let list = CaseList::new(source, info)?;
    let mode = resolve_mode(info, run_args.mode.as_deref())?;
    let params = resolve_params(info, &run_args.sets)?;
    let columns = table::columns(info, &list.names, args.events);
    let plot = match &args.plot {
        Some(column) => Some(plan_heat_map(args, &list, &columns, column)?),
        None => None,
    };
    let range = cases::shard_range(list.len, args.shard);
    let header = Header {
        model: info.name.to_string(),
        options: options_text(run_args, args.events),
        cases: list.len,
        id: sweep_id(run_args, args.events, &list),
        shard: args.shard,
        range: (range.start, range.end),
    };
    // Created last: an error above leaves no temporary file.
    let out = Out::create(args.out.as_deref(), model_source(&run_args.model).as_deref())?;
    let sweep = Sweep { args, list, mode, params, columns, header, out, plot };
    sweep.run(resolved.model, resolved.backend)
}

/// The settings of every run, as the table's header states them.
fn options_text(a: &RunArgs, events: usize) -> String {
    let sets: Vec<String> = a.sets.iter().map(|(n, v)| format!("{n}={v:?}")).collect();
    format!(
        "mode={} t_end={:?} method={} rtol={:?} atol={:?} dt={} stabilization={} set=[{}] \
         backend={} switch={} capture_velocity={} growth_limit={:?} events={events}",
        a.mode.as_deref().unwrap_or("(default)"),
        a.t_end,
        a.method,
        a.rtol,
        a.atol,
        a.dt.map_or("auto".into(), |d| format!("{d:?}")),
        stabilization_text(&a.stabilization),
        sets.join(","),
        a.backend.name(),
        !a.no_switch,
        a.capture_velocity.map_or("none".into(), |v| format!("{v:?}")),
        a.growth_limit,
    )
}

/// FNV-1a of the model (its name and, where there is one, its file), the options and the case
/// list: the same for every shard of one sweep.
fn sweep_id(a: &RunArgs, events: usize, list: &CaseList) -> String {
    let model_text = model_source(&a.model).and_then(|p| std::fs::read(p).ok()).unwrap_or_default();
    let mut text =
        format!("{}\n{}\n{:?}\n", a.model, mechgen_driver::models::fnv1a(&model_text), a);
    text.push_str(&options_text(a, events));
    text.push('\n');
    text.push_str(&list.source.identity());
    format!("{:016x}", mechgen_driver::models::fnv1a(text.as_bytes()))
}

/// Checks `--plot COLUMN` before the runs: a numeric column, a grid of two axes of at least two
/// values each, the whole sweep, a file to put the figure beside.
fn plan_heat_map(
    args: &SweepArgs,
    list: &CaseList,
    columns: &[(String, Kind)],
    column: &str,
) -> Result<HeatMap, CliError> {
    let Source::Grid(axes) = &list.source else {
        return Err(CliError::usage("--plot draws over a grid: give two --grid axes"));
    };
    let [x, y] = &axes[..] else {
        return Err(CliError::usage(format!(
            "--plot draws over a grid of two axes; this one has {}",
            axes.len()
        )));
    };
    if x.values.len() < 2 || y.values.len() < 2 {
        return Err(CliError::usage("--plot needs at least two values on each grid axis"));
    }
    if args.shard.1 > 1 {
        return Err(CliError::usage(
            "--plot draws the whole grid: not with --shard (merge the shards, then plot)",
        ));
    }
    match columns.iter().find(|c| c.0 == column) {
        Some((_, Kind::Text)) => {
            return Err(CliError::usage(format!("--plot {column}: not a numeric column")))
        }
        None => {
            let names: Vec<&str> = columns
                .iter()
                .filter(|c| c.1 != Kind::Text && c.0 != "case")
                .map(|c| c.0.as_str())
                .collect();
            return Err(CliError::usage(format!(
                "--plot: the table has no column '{column}'{}; numeric columns: {}",
                mechgen_driver::suggest(column, names.iter().copied()),
                names.join(", ")
            )));
        }
        _ => {}
    }
    let Some(out) = args.out.as_deref().filter(|o| !is_stdout(o)) else {
        return Err(CliError::usage(
            "--plot writes its figure beside the table: give --out FILE.csv",
        ));
    };
    let stem = out.with_extension("");
    let stem = PathBuf::from(format!("{}-{column}", stem.display()));
    Ok(HeatMap {
        x: x.name.clone(),
        y: y.name.clone(),
        column: column.to_string(),
        xs: x.values.clone(),
        ys: y.values.clone(),
        values: vec![f64::NAN; list.len],
        stem,
        title: String::new(),
    })
}

/// The table's destination.
enum Out {
    File(OutFile),
    Stdout,
}

impl Out {
    fn create(path: Option<&Path>, model_file: Option<&Path>) -> Result<Out, CliError> {
        let Some(path) = path.filter(|p| !is_stdout(p)) else {
            return Ok(Out::Stdout);
        };
        let shown = path.display();
        match OutFile::create(path, model_file) {
            Ok(f) => Ok(Out::File(f)),
            Err(CreateError::Refused(why)) => {
                Err(CliError::usage(format!("--out '{shown}' {why}")))
            }
            Err(CreateError::Open(e)) => {
                Err(CliError::usage(format!("cannot create the table '{shown}': {e}")))
            }
        }
    }

    fn shown(&self) -> String {
        match self {
            Out::File(f) => f.target().display().to_string(),
            Out::Stdout => "<stdout>".into(),
        }
    }
}

/// The resolved sweep, ready to run.
struct Sweep<'a> {
    args: &'a SweepArgs,
    list: CaseList,
    /// `None`: `auto`, each case's own.
    mode: Option<usize>,
    params: Vec<(usize, f64)>,
    columns: Vec<(String, Kind)>,
    header: Header,
    out: Out,
    plot: Option<HeatMap>,
}

/// What a chunk's row carries besides its cells.
struct RowFigures {
    status: String,
    rhs_evals: u64,
    wall_s: f64,
}

impl Sweep<'_> {
    /// Runs the cases on `model` and writes their rows; `backend` names what evaluates it.
    fn run(
        self,
        mut model: Box<dyn DynModel>,
        backend: &'static str,
    ) -> Result<SweepReport, CliError> {
        let Sweep { args, list, mode, params, columns, header, out, mut plot } = self;
        for &(i, v) in &params {
            model.set_param(i, v);
        }
        let info = model.info();
        let options = BatchOptions {
            sim: sim_options(&args.run, mode.unwrap_or(0)),
            start: if mode.is_some() { StartMode::Given } else { StartMode::Auto },
            jobs: args.jobs,
        };
        let plot_column = plot.as_ref().and_then(|p| columns.iter().position(|c| c.0 == p.column));
        let shown = out.shown();
        let (start, end) = header.range;
        let progress = progress_bar((end - start) as u64);
        let began = Instant::now();
        let mut status: BTreeMap<String, usize> = BTreeMap::new();
        let (mut rhs_evals, mut run_wall_s) = (0u64, 0.0);
        let write_error = |e: std::io::Error| CliError::failure(format!("writing '{shown}': {e}"));

        let (mut file, stdout) = match out {
            Out::File(f) => (Some(f), None),
            Out::Stdout => (None, Some(std::io::stdout())),
        };
        let sink: Box<dyn Write + '_> = match (&mut file, &stdout) {
            (Some(f), _) => Box::new(f.writer().map_err(write_error)?),
            (None, Some(s)) => Box::new(s.lock()),
            (None, None) => unreachable!(),
        };
        let mut table = CsvTable::new(sink, &header, &columns).map_err(write_error)?;
        let mut chunk_start = start;
        while chunk_start < end {
            let chunk_end = (chunk_start + CHUNK).min(end);
            let mut values: Vec<Vec<f64>> = Vec::with_capacity(chunk_end - chunk_start);
            let cases: Vec<_> = (chunk_start..chunk_end)
                .map(|i| {
                    let mut v = Vec::new();
                    let case = list.case(i, &mut v);
                    values.push(v);
                    case
                })
                .collect();
            let rows = run_batch(&*model, &cases, &options, |m, run| {
                let index = run.index;
                let row = row(m, chunk_start + index, &values[index], run, args.events);
                progress.inc(1);
                row
            })
            .map_err(|e| CliError::failure(format!("cannot start the worker threads: {e}")))?;
            for (cells, figures) in rows {
                table.row(&cells).map_err(write_error)?;
                *status.entry(figures.status).or_default() += 1;
                rhs_evals += figures.rhs_evals;
                run_wall_s += figures.wall_s;
                if let (Some(p), Some(col)) = (plot.as_mut(), plot_column) {
                    let case = cells[0].number().map_or(0, |c| c as usize);
                    p.values[case] = cells[col].number().unwrap_or(f64::NAN);
                }
            }
            chunk_start = chunk_end;
        }
        let sink = table.finish().map_err(write_error)?;
        drop(sink);
        if let Some(f) = file {
            f.finish().map_err(write_error)?;
        }
        progress.finish_and_clear();
        if let Some(p) = plot.as_mut() {
            p.title = format!("{}: {} over {} and {}", info.name, p.column, p.x, p.y);
        }
        Ok(SweepReport {
            model: info.name,
            backend,
            cases: list.len,
            shard: args.shard,
            range: header.range,
            jobs: if args.jobs == 0 { rayon_threads() } else { args.jobs },
            status,
            wall_s: began.elapsed().as_secs_f64(),
            rhs_evals,
            run_wall_s,
            out: shown,
            heat_map: plot,
            figures: Vec::new(),
        })
    }
}

fn rayon_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The progress bar on standard error when it is a terminal; nothing otherwise.
fn progress_bar(len: u64) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template(
        // One line of at most 80 columns: a wrapped bar is redrawn as two.
        "{bar:30} {human_pos}/{human_len} runs  {per_sec}  ETA {eta}",
    ) {
        bar.set_style(style);
    }
    bar
}

/// The row of one case.
fn row(
    model: &dyn DynModel,
    case: usize,
    varied: &[f64],
    run: CaseRun<'_>,
    events: usize,
) -> (Vec<Cell>, RowFigures) {
    let info = model.info();
    let text = |s: &str| Cell::Text(s.to_string());
    let mut cells: Vec<Cell> = vec![Cell::Int(case as u64)];
    cells.extend(varied.iter().map(|&v| Cell::Float(v)));
    let nq = info.coordinates.len();
    let empty_tail = |cells: &mut Vec<Cell>| {
        // start_mode … events, the events, the final state, the residuals.
        let n = 6 + events * (3 + nq) + nq + info.velocities.len() + info.outputs.len() + 2;
        cells.extend(std::iter::repeat_n(Cell::Empty, n));
    };
    let (status, figures) = match run.outcome {
        CaseOutcome::Ran { mode, summary } => {
            let f = &summary.figures;
            let (status, message) = status_of(f);
            cells.push(text(&status));
            cells.push(text(&message));
            cells.push(text(info.modes[mode].name));
            cells.push(text(f.final_mode_name));
            cells.push(Cell::Float(f.t));
            cells.push(Cell::Int(f.steps as u64));
            cells.push(Cell::Int(f.rhs_evals as u64));
            cells.push(Cell::Int(f.events.len() as u64));
            for k in 0..events {
                match f.events.get(k) {
                    Some(e) => {
                        cells.push(Cell::Float(e.t));
                        cells.push(text(e.kind.as_str()));
                        cells.push(text(e.name));
                        cells.extend(e.q.iter().map(|&v| Cell::Float(v)));
                    }
                    None => cells.extend(std::iter::repeat_n(Cell::Empty, 3 + nq)),
                }
            }
            cells.extend(summary.q.iter().map(|&v| Cell::Float(v)));
            cells.extend(summary.u.iter().map(|&v| Cell::Float(v)));
            let mut outputs = vec![0.0; info.outputs.len()];
            model.outputs(f.t, &summary.q, &summary.u, &mut outputs);
            cells.extend(outputs.iter().map(|&v| Cell::Float(v)));
            cells.push(Cell::Float(f.max_constraint_residual.position));
            cells.push(Cell::Float(f.max_constraint_residual.velocity));
            (status, f.rhs_evals as u64)
        }
        CaseOutcome::Failed(e) => {
            cells.push(text(e.class()));
            cells.push(Cell::Text(e.to_string()));
            empty_tail(&mut cells);
            (e.class().to_string(), 0)
        }
        CaseOutcome::Panicked(message) => {
            cells.push(text("panic"));
            cells.push(Cell::Text(format!("the run panicked (a defect of mechgen): {message}")));
            empty_tail(&mut cells);
            ("panic".to_string(), 0)
        }
    };
    cells.push(Cell::Float(run.wall_s));
    (cells, RowFigures { status, rhs_evals: figures, wall_s: run.wall_s })
}

/// `ok`, or why a run that returned is not to be trusted as complete: `stopped_early` (a stop
/// not asked for), `invariant` (a declared invariant failed). A stop asked for (`--no-switch`,
/// a user event with `stop = true`) is `ok`, with its reason as the message.
fn status_of(f: &mechgen_runtime::RunFigures) -> (String, String) {
    if let Some(stop) = f.stopped_early.as_ref() {
        if !stop.reason.requested() {
            return (
                "stopped_early".into(),
                format!("stopped at t = {}: {}", h(stop.t), stop.reason),
            );
        }
    }
    let failed: Vec<String> =
        f.invariants.iter().filter(|i| !i.ok).map(|i| format!("invariant {i}")).collect();
    if !failed.is_empty() {
        return ("invariant".into(), failed.join("; "));
    }
    let message = f
        .stopped_early
        .as_ref()
        .map_or_else(String::new, |s| format!("stopped at t = {} as asked: {}", h(s.t), s.reason));
    ("ok".into(), message)
}

/// The summary for people.
pub fn human(r: &SweepReport) -> String {
    let rows = r.range.1 - r.range.0;
    let mut s = format!(
        "sweep {} ({}): {} cases, shard {}/{} (cases {}..{}), {} jobs\n",
        r.model, r.backend, r.cases, r.shard.0, r.shard.1, r.range.0, r.range.1, r.jobs
    );
    let status: Vec<String> = r.status.iter().map(|(k, n)| format!("{k} {n}")).collect();
    s.push_str(&format!("  status      {}\n", status.join(", ")));
    s.push_str(&format!(
        "  wall        {:.3} s, {:.1} runs/s ({:.3} s in the runs, {} rhs evaluations)\n",
        r.wall_s,
        rows as f64 / r.wall_s.max(1e-12),
        r.run_wall_s,
        r.rhs_evals
    ));
    s.push_str(&format!("  table       {} ({rows} rows)\n", r.out));
    for f in &r.figures {
        s.push_str(&format!("  figure      {}\n", f.display()));
    }
    s
}

/// The `--json` summary.
pub fn json_summary(r: &SweepReport) -> serde_json::Value {
    let rows = r.range.1 - r.range.0;
    json!({
        "model": r.model,
        "backend": r.backend,
        "cases": r.cases,
        "shard": [r.shard.0, r.shard.1],
        "range": [r.range.0, r.range.1],
        "rows": rows,
        "jobs": r.jobs,
        "status": r.status,
        "failed": r.failed(),
        "wall_s": r.wall_s,
        "runs_per_s": rows as f64 / r.wall_s.max(1e-12),
        "run_wall_s": r.run_wall_s,
        "rhs_evals": r.rhs_evals,
        "out": r.out,
        "figures": r.figures.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
    })
}
