//! The options of the study commands — `mechgen work-precision`, `bench`, `stress` (`paper` takes
//! only its directory) — as [`args`](crate::args) parses them with the rest of the command line,
//! and their defaults. The commands themselves are the studies', not the CLI proper's.

use mechgen_runtime::{Method, Stabilization};
use std::path::PathBuf;

/// `--t-end` default.
pub const DEFAULT_T_END: f64 = 10.0;
/// `--repeats` default.
pub const DEFAULT_REPEATS: usize = 5;

/// Where the reference solution comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Reference {
    /// DOP853 at `rtol = atol = 1e-13` (`REFERENCE_TOL` of the study).
    #[default]
    Dop853,
    /// A closed-form solution of the model (`analytic_solution` of the study).
    Analytic,
}

/// The options of `mechgen work-precision`, parsed and checked for form.
#[derive(Clone, Debug, PartialEq)]
pub struct WorkPrecisionArgs {
    pub model: String,
    /// `None`: the model's default mode.
    pub mode: Option<String>,
    /// `None`: dopri5, dop853, radau5, and rk4 when `steps` is given.
    pub methods: Option<Vec<Method>>,
    /// `None`: the study's `DEFAULT_TOLS` (1e-3 … 1e-10 by decades).
    pub tols: Option<Vec<f64>>,
    /// `None`: the study's `DEFAULT_STEP_FRACTIONS` of `t_end` (100 to 100 000 RK4 steps).
    pub steps: Option<Vec<f64>>,
    pub t_end: f64,
    pub repeats: usize,
    pub reference: Reference,
    pub stabilization: Stabilization,
    pub sets: Vec<(String, f64)>,
    /// `None`: `out/work-precision/<stem>`.
    pub out: Option<PathBuf>,
    pub long: Option<f64>,
}

impl WorkPrecisionArgs {
    pub fn new(model: &str) -> Self {
        Self {
            model: model.to_string(),
            mode: None,
            methods: None,
            tols: None,
            steps: None,
            t_end: DEFAULT_T_END,
            repeats: DEFAULT_REPEATS,
            reference: Reference::Dop853,
            stabilization: Stabilization::None,
            sets: Vec::new(),
            out: None,
            long: None,
        }
    }
}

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

/// The options of `mechgen stress`.
#[derive(Clone, Debug, PartialEq)]
pub struct StressArgs {
    /// Where the report and its figures go (default `docs/stress`).
    pub out: PathBuf,
    /// Fewer and shorter cases (for tests), same report layout.
    pub quick: bool,
}
