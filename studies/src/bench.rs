//! `mechgen bench MODEL [--mode NAME] [--json] [--seconds S]`: how fast the generated code is,
//! against the interpreted model file and (for the sphere in S2) the hand-written reference
//! [`crate::reference::SphereS2`]. One run; medians and ratios, never asserted anywhere.
//!
//! Measurements, each at the consistent initial state of the mode (as `simulate` finds it):
//!
//! - `rhs`: one `ModeRhs::eval` (`q̇`, `M`, `F`, `A`, `b`, the reaction solve, `u̇`; through the
//!   model's build-time reaction kernel `Model::kernel_accel` where it has one);
//! - `model_functions`: the model functions alone: `rates`, `mass`, `force`, `constraint_accel`;
//! - `reaction`: one `ReactionSolver::solve` on precomputed `M`, `F`, `A`, `b`;
//! - `step`: one Dormand–Prince step of fixed size [`STEP_H`] (`Dopri5::integrate` over
//!   `[0, STEP_H]`: 7 right-hand sides, the first one at the start included);
//! - `simulation`: a whole `simulate` to `t_end = 1` at `rtol = 1e-8`, `atol = 1e-10`
//!   (consistent initialization included).
//!
//! Each is timed with `std::time::Instant` around batches of calls (inputs through
//! `std::hint::black_box`): the batch size is calibrated so that [`REPS`] batches take about
//! `--seconds` (default [`DEFAULT_SECONDS`]) per measurement and backend; the median over the
//! batches of the time per call is reported. A call slower than a batch gets fewer repetitions
//! (at least 3). Before its first measurement each backend runs its right-hand side untimed
//! ([`warm_up`], [`WARM_UP_FACTOR`] times `--seconds`, at most 1 s).

use mechgen_driver::models::{compiled, compiled_model};
use mechgen_driver::CliError;
use mechgen_runtime::dynamic::{Benchmark, Work};
use mechgen_runtime::{DynModel, SimOptions};
use std::fmt::Write as _;
use std::time::{Duration, Instant};

/// Default time per measurement and backend: 15 batches of about 20 ms.
pub const DEFAULT_SECONDS: f64 = 0.3;

/// `mechgen bench` options.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchArgs {
    pub model: String,
    /// `None`: the model's default mode.
    pub mode: Option<String>,
    pub json: bool,
    /// Time per measurement and backend, seconds.
    pub seconds: f64,
}

impl BenchArgs {
    pub fn new(model: &str) -> Self {
        Self { model: model.to_string(), mode: None, json: false, seconds: DEFAULT_SECONDS }
    }
}

/// Batches per measurement (the median is taken over them).
pub const REPS: usize = 15;
/// The untimed warm-up before a backend's first measurement: this many times `--seconds`, at
/// most 1 s ([`warm_up`]).
pub const WARM_UP_FACTOR: f64 = 3.0;
/// The fixed step of the `step` measurement.
pub const STEP_H: f64 = 1e-3;
/// End time of the `simulation` measurement.
pub const SIM_T_END: f64 = 1.0;
pub const SIM_RTOL: f64 = 1e-8;
pub const SIM_ATOL: f64 = 1e-10;

/// The measurements, in output order: JSON key and table label.
pub const MEASUREMENTS: [(&str, &str); 6] = [
    ("rhs", "rhs (ModeRhs::eval)"),
    ("model_functions", "model_functions (q', M, F, A, b)"),
    ("reaction", "reaction (solve)"),
    ("step", "step (1 dopri5, h=1e-3)"),
    ("simulation", "simulation (t=1, 1e-8)"),
    ("simulation_dyn", "simulation_dyn (through dyn)"),
];

/// Median ns per call of each measurement, for one backend.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Medians {
    pub rhs: f64,
    pub model_functions: f64,
    pub reaction: f64,
    pub step: f64,
    pub simulation: f64,
    /// The same simulation through `dyn DynModel`, as the command line runs it: the cost of
    /// choosing the model at run time is the difference.
    pub simulation_dyn: f64,
    /// Whether `rhs` went through the model's build-time reaction kernel.
    pub kernel: bool,
}

impl Medians {
    fn get(&self, key: &str) -> f64 {
        match key {
            "rhs" => self.rhs,
            "model_functions" => self.model_functions,
            "reaction" => self.reaction,
            "step" => self.step,
            "simulation" => self.simulation,
            "simulation_dyn" => self.simulation_dyn,
            _ => unreachable!("unknown measurement {key}"),
        }
    }
}

/// The result of `mechgen bench`.
#[derive(Clone, Debug)]
pub struct BenchReport {
    pub model: &'static str,
    pub mode: &'static str,
    pub generated: Medians,
    /// The interpreted model's medians and what was interpreted, or why it could not be.
    pub interpreted: Result<(Medians, String), String>,
    /// Only for sphere_skew_lines in S2.
    pub hand_written: Option<Medians>,
    pub seconds: f64,
}

/// Repeats `work` for `budget`, untimed. Without it the first measurement of a process (the
/// generated backend's `rhs`) came out 30 … 70 % slow in some runs on the machine of
/// BENCHMARKS.md, apparently while the core was still warming up: in 2 of 14 runs of a test
/// driver the first of two consecutive medians was 128 and 138 ns where the later ones were about
/// 98, and `mechgen bench` printed 130 … 146 ns in about half its runs. With 0.3 s of warm-up
/// some runs were still 5 … 10 % slow (2 of 8); with 0.9 … 1 s, none of 16.
pub fn warm_up(budget: Duration, work: &mut Work<'_>) {
    let t0 = Instant::now();
    while t0.elapsed() < budget {
        work.repeat(64);
    }
}

/// The median over batches of the time per repetition of `work`, in ns (the repetitions of a
/// batch run in one loop on the concrete model: [`Work::repeat`]).
pub fn median_ns(budget: Duration, work: &mut Work<'_>) -> f64 {
    // Warm-up and calibration: double the batch until it takes ≥ 1 ms (or one call is slower).
    let mut n: u64 = 1;
    let per_call = loop {
        let e = work.repeat(n).as_secs_f64();
        if e >= 1e-3 || n >= 1 << 30 {
            break e / n as f64;
        }
        n *= 2;
    };
    let budget = budget.as_secs_f64();
    let per_batch = budget / REPS as f64;
    let batch = ((per_batch / per_call).round() as u64).max(1);
    let reps = if batch == 1 { ((budget / per_call) as usize).clamp(3, REPS) } else { REPS };
    let mut times: Vec<f64> =
        (0..reps).map(|_| work.repeat(batch).as_secs_f64() * 1e9 / batch as f64).collect();
    times.sort_by(f64::total_cmp);
    let k = times.len();
    if k % 2 == 1 {
        times[k / 2]
    } else {
        0.5 * (times[k / 2 - 1] + times[k / 2])
    }
}

/// The measurements on `model` in `mode` (an index of its own `info()`), each the median of
/// [`Work`] the model sets up and repeats on its concrete type.
pub fn measure(model: &dyn DynModel, mode: usize, seconds: f64) -> Result<Medians, String> {
    let budget = Duration::from_secs_f64(seconds);
    let sim = SimOptions { t_end: SIM_T_END, rtol: SIM_RTOL, atol: SIM_ATOL, ..Default::default() };
    let mut rhs = model.benchmark(Benchmark::Rhs, mode)?;
    warm_up(Duration::from_secs_f64((WARM_UP_FACTOR * seconds).min(1.0)), &mut rhs);
    let rhs_ns = median_ns(budget, &mut rhs);
    let time = |what: Benchmark| -> Result<f64, String> {
        Ok(median_ns(budget, &mut model.benchmark(what, mode)?))
    };
    Ok(Medians {
        rhs: rhs_ns,
        model_functions: time(Benchmark::ModelFunctions)?,
        reaction: time(Benchmark::Reaction)?,
        step: time(Benchmark::Step { h: STEP_H })?,
        simulation: time(Benchmark::Simulation(sim))?,
        simulation_dyn: time(Benchmark::SimulationDyn(sim))?,
        kernel: rhs.used_kernel,
    })
}

/// The model file of the compiled model `name` (its entry in `mechgen_models::models()`: its path
/// at build time and the hash of its text then).
#[cfg_attr(not(feature = "check"), allow(dead_code))]
pub fn model_file(name: &str) -> Option<(&'static str, u64)> {
    mechgen_runtime::CompiledModel::find(compiled(), name).map(|m| (m.file, m.file_hash))
}

/// Parses and derives the model file of `name` (a model or a scene file) and measures its
/// interpreted model; the note says whether the file changed since the build.
#[cfg(feature = "check")]
fn interpreted(name: &str, mode: &str, seconds: f64) -> Result<(Medians, String), String> {
    let (path, hash) =
        model_file(name).ok_or_else(|| format!("no model file recorded for '{name}'"))?;
    let source = std::fs::read_to_string(path).map_err(|e| format!("cannot read {path}: {e}"))?;
    let mut note = format!("{INTERPRETER} of {path}");
    if mechgen_driver::models::fnv1a(source.as_bytes()) != hash {
        note.push_str(" (CHANGED since the build: the backends do not compute the same model)");
    }
    let model =
        mechgen_driver::models::interpret_source(path, &source).map_err(|e| e.to_string())?;
    let mode = model.info().mode_index(mode).ok_or("mode not found in the model file")?;
    Ok((measure(&*model, mode, seconds)?, note))
}

#[cfg(not(feature = "check"))]
fn interpreted(_name: &str, _mode: &str, _seconds: f64) -> Result<(Medians, String), String> {
    Err("this mechgen was built without the `check` feature (no interpreter)".to_string())
}

/// Which interpreter is measured (for the report).
pub const INTERPRETER: &str = "TapeModel (mechgen_codegen::tape)";

/// Whether the hand-written reference computes `model` in `mode`: the sphere in S2 (the full
/// model, or its scene `sphere_s2`, which is S2 only).
pub fn has_hand_written(model: &str, mode: &str) -> bool {
    mode == "S2" && (model == "sphere_skew_lines" || model == "sphere_s2")
}

fn resolve(
    args: &BenchArgs,
) -> Result<(&'static mechgen_runtime::CompiledModel, &'static str), CliError> {
    let entry = compiled_model(&args.model)?;
    let info = entry.info;
    let mode = match &args.mode {
        None => info.modes[info.default_mode].name,
        Some(name) => {
            info.modes.iter().find(|m| m.name == name).map(|m| m.name).ok_or_else(|| {
                CliError::usage(format!(
                    "model '{}' has no mode '{name}'{}; modes: {}",
                    info.name,
                    mechgen_driver::suggest(name, info.modes.iter().map(|m| m.name)),
                    info.modes.iter().map(|m| m.name).collect::<Vec<_>>().join(", ")
                ))
            })?
        }
    };
    Ok((entry, mode))
}

/// Runs the benchmark.
pub fn bench(args: &BenchArgs) -> Result<BenchReport, CliError> {
    let (entry, mode) = resolve(args)?;
    let info = entry.info;
    let model = (entry.new)();
    let index = info.mode_index(mode).ok_or_else(|| CliError::usage("mode not found"))?;
    let generated = measure(&*model, index, args.seconds)
        .map_err(|e| CliError::failure(format!("generated {}: {e}", info.name)))?;
    let interpreted = interpreted(info.name, mode, args.seconds);
    let hand_written = if has_hand_written(info.name, mode) {
        let model = mechgen_runtime::Concrete(crate::reference::SphereS2::default());
        Some(
            measure(&model, 0, args.seconds)
                .map_err(|e| CliError::failure(format!("hand-written sphere S2: {e}")))?,
        )
    } else {
        None
    };
    Ok(BenchReport {
        model: info.name,
        mode,
        generated,
        interpreted,
        hand_written,
        seconds: args.seconds,
    })
}

fn ratio(num: Option<f64>, den: Option<f64>) -> Option<f64> {
    match (num, den) {
        (Some(n), Some(d)) if d > 0.0 => Some(n / d),
        _ => None,
    }
}

/// The report as one JSON object: `model`, `mode`, then one object per measurement.
pub fn json(r: &BenchReport) -> String {
    let mut obj = serde_json::Map::new();
    obj.insert("model".into(), r.model.into());
    obj.insert("mode".into(), r.mode.into());
    for (key, _) in MEASUREMENTS {
        let g = r.generated.get(key);
        let i = r.interpreted.as_ref().ok().map(|(m, _)| m.get(key));
        let h = r.hand_written.map(|m| m.get(key));
        obj.insert(
            key.into(),
            serde_json::json!({
                "generated_ns": g,
                "interpreted_ns": i,
                "hand_written_ns": h,
                "interpreted_over_generated": ratio(i, Some(g)),
                "generated_over_hand_written": ratio(Some(g), h),
            }),
        );
    }
    serde_json::Value::Object(obj).to_string()
}

fn ns(v: Option<f64>) -> String {
    match v {
        Some(v) if v >= 1e5 => format!("{v:.0}"),
        Some(v) => format!("{v:.1}"),
        None => "-".to_string(),
    }
}

fn times(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.2}x"))
}

/// The report as a table.
pub fn human(r: &BenchReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "mechgen bench {} --mode {}: median ns per call over {REPS} batches (~{:.0} ms each), one run",
        r.model,
        r.mode,
        r.seconds / REPS as f64 * 1e3
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{:<34} {:>14} {:>14} {:>14} {:>12} {:>12}",
        "measurement", "generated", "interpreted", "hand-written", "interp/gen", "gen/hand"
    );
    for (key, label) in MEASUREMENTS {
        let g = r.generated.get(key);
        let i = r.interpreted.as_ref().ok().map(|(m, _)| m.get(key));
        let h = r.hand_written.map(|m| m.get(key));
        let _ = writeln!(
            s,
            "{:<34} {:>14} {:>14} {:>14} {:>12} {:>12}",
            label,
            ns(Some(g)),
            ns(i),
            ns(h),
            times(ratio(i, Some(g))),
            times(ratio(Some(g), h))
        );
    }
    let _ = writeln!(s);
    let kernel = |m: Option<&Medians>| match m {
        Some(m) if m.kernel => "reaction kernel (Model::kernel_accel)",
        Some(_) => "generic ReactionSolver",
        None => "-",
    };
    let _ = writeln!(
        s,
        "rhs path      generated: {}; interpreted: {}; hand-written: {}",
        kernel(Some(&r.generated)),
        kernel(r.interpreted.as_ref().ok().map(|(m, _)| m)),
        kernel(r.hand_written.as_ref())
    );
    // What choosing the model at run time costs a whole simulation (as `mechgen run` has it).
    let g = &r.generated;
    let _ = writeln!(
        s,
        "dispatch      generated simulation through dyn DynModel: {:+.1} % of the concrete one",
        100.0 * (g.simulation_dyn / g.simulation - 1.0)
    );
    let _ = writeln!(s, "generated     compiled model mechgen_models::{}", r.model);
    match &r.interpreted {
        Ok((_, note)) => {
            let _ = writeln!(s, "interpreted   {note}");
        }
        Err(e) => {
            let _ = writeln!(s, "interpreted   not measured: {e}");
        }
    }
    if r.hand_written.is_some() {
        let _ =
            writeln!(s, "hand-written  mechgen_studies::reference::SphereS2 (studies/src/reference/sphere_s2.rs)");
    } else {
        let _ = writeln!(s, "hand-written  none (only the sphere in mode S2 has one)");
    }
    s
}
