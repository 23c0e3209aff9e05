//! The invariant tracker on a hand-written harmonic oscillator `m ẍ = −k x` with three declared
//! invariants: its energy (relative tolerance), the same energy (absolute tolerance) and its
//! momentum `m v` (relative; not an invariant at all, and 0 when released at rest).

use crate::common;

use mechgen_runtime::invariants::InvariantCheck;
use mechgen_runtime::nalgebra::{DMatrix, OMatrix, OVector, Vector1, U1, U2};
use mechgen_runtime::{
    simulate, Control, Dims, InvariantInfo, InvariantProblem, ModeInfo, Model, ModelInfo,
    ParamInfo, SimOptions,
};

const ENERGY: usize = 0;
const ENERGY_ABS: usize = 1;
const MOMENTUM: usize = 2;

static INFO: ModelInfo = ModelInfo {
    name: "oscillator",
    doc: "harmonic oscillator m x'' = -k x",
    coordinates: &["x"],
    velocities: &["v"],
    parameters: &[ParamInfo { name: "m", default: 2.0 }, ParamInfo { name: "k", default: 8.0 }],
    constraints: &[],
    modes: &[ModeInfo {
        name: "free",
        constraints: &[],
        rows: 0,
        position_rows: 0,
        reactions: &[],
        reaction_columns: 0,
        conditions: &[],
        releases: &[],
        closures: &[],
        implicit: false,
        kernel: false,
        blocks: &[],
    }],
    default_mode: 0,
    default_mode_auto: false,
    outputs: &["energy"],
    fixed_coordinates: &[true],
    reactions: &[],
    contacts: &[],
    events: &[],
    invariants: &[
        InvariantInfo { name: "energy", tolerance: 1e-6, absolute: false },
        InvariantInfo { name: "energy_abs", tolerance: 1e-9, absolute: true },
        InvariantInfo { name: "momentum", tolerance: 1e-3, absolute: false },
    ],
    max_reaction_columns: 0,
    mass_diagonal: true,
};

#[derive(Clone, Debug)]
struct Oscillator {
    m: f64,
    k: f64,
    x0: f64,
    v0: f64,
}

impl Oscillator {
    fn omega(&self) -> f64 {
        (self.k / self.m).sqrt()
    }
    fn energy(&self, x: f64, v: f64) -> f64 {
        self.m * v * v / 2.0 + self.k * x * x / 2.0
    }
    /// The exact state at `t`.
    fn exact(&self, t: f64) -> (Vector1<f64>, Vector1<f64>) {
        let w = self.omega();
        let x = self.x0 * (w * t).cos() + self.v0 / w * (w * t).sin();
        let v = -self.x0 * w * (w * t).sin() + self.v0 * (w * t).cos();
        (Vector1::new(x), Vector1::new(v))
    }
}

impl Model for Oscillator {
    type Q = U1;
    type U = U1;
    type C = U1;
    type X = U2;

    fn info(&self) -> &'static ModelInfo {
        &INFO
    }
    fn dims(&self) -> Dims<U1, U1, U1, U2> {
        Dims { q: U1, u: U1, c: U1, x: U2 }
    }
    fn param(&self, index: usize) -> f64 {
        [self.m, self.k][index]
    }
    fn set_param(&mut self, index: usize, value: f64) {
        if index == 0 {
            self.m = value;
        } else {
            self.k = value;
        }
    }
    fn rates(
        &self,
        _t: f64,
        _q: &OVector<f64, U1>,
        u: &OVector<f64, U1>,
        qdot: &mut OVector<f64, U1>,
    ) {
        qdot.copy_from(u);
    }
    fn mass(&self, _t: f64, _q: &OVector<f64, U1>, m: &mut OMatrix<f64, U1, U1>) {
        m[(0, 0)] = self.m;
    }
    fn force(
        &self,
        _t: f64,
        q: &OVector<f64, U1>,
        _u: &OVector<f64, U1>,
        f: &mut OVector<f64, U1>,
    ) {
        f[0] = -self.k * q[0];
    }
    fn constraint_accel(
        &self,
        _: usize,
        _: f64,
        _: &OVector<f64, U1>,
        _: &OVector<f64, U1>,
        _: &mut OMatrix<f64, U1, U1>,
        _: &mut OVector<f64, U1>,
    ) -> usize {
        0
    }
    fn position_residual(
        &self,
        _: usize,
        _: f64,
        _: &OVector<f64, U1>,
        _: &mut OVector<f64, U1>,
    ) -> usize {
        0
    }
    fn position_jacobian(
        &self,
        _: usize,
        _: f64,
        _: &OVector<f64, U1>,
        _: &mut OMatrix<f64, U1, U1>,
    ) -> usize {
        0
    }
    fn velocity_residual(
        &self,
        _: usize,
        _: f64,
        _: &OVector<f64, U1>,
        _: &OVector<f64, U1>,
        _: &mut OVector<f64, U1>,
    ) -> usize {
        0
    }
    fn outputs(&self, _t: f64, q: &OVector<f64, U1>, u: &OVector<f64, U1>, out: &mut [f64]) {
        out[0] = self.energy(q[0], u[0]);
    }
    fn reaction_basis(
        &self,
        _: usize,
        _: f64,
        _: &OVector<f64, U1>,
        _: &OVector<f64, U1>,
        _: &mut DMatrix<f64>,
    ) -> usize {
        0
    }
    fn conditions(
        &self,
        _: usize,
        _: f64,
        _: &OVector<f64, U1>,
        _: &OVector<f64, U1>,
        _: &[f64],
        _: &mut [f64],
    ) -> usize {
        0
    }
    fn gaps(&self, _t: f64, _q: &OVector<f64, U1>, _g: &mut [f64]) {}
    fn events(&self, _t: f64, _q: &OVector<f64, U1>, _u: &OVector<f64, U1>, _e: &mut [f64]) {}
    fn invariants(&self, _t: f64, q: &OVector<f64, U1>, u: &OVector<f64, U1>, out: &mut [f64]) {
        let e = self.energy(q[0], u[0]);
        out[ENERGY] = e;
        out[ENERGY_ABS] = e;
        out[MOMENTUM] = self.m * u[0];
    }
    fn initial_coordinates(&self, q: &mut OVector<f64, U1>) {
        q[0] = self.x0;
    }
    fn initial_velocities(&self, _t: f64, _q: &OVector<f64, U1>, u: &mut OVector<f64, U1>) {
        u[0] = self.v0;
    }
}

fn at_rest() -> Oscillator {
    Oscillator { m: 2.0, k: 8.0, x0: 0.5, v0: 0.0 }
}

#[test]
fn exact_motion_keeps_the_energy_and_a_zero_initial_momentum_is_reported() {
    let osc = at_rest();
    let mut check = InvariantCheck::new(&osc);
    assert_eq!(check.len(), 3);
    let (q, u) = osc.exact(0.0);
    check.start(&osc, 0.0, &q, &u);
    let mut returned = Vec::new();
    for k in 1..=200 {
        let t = k as f64 * 0.01;
        let (q, u) = osc.exact(t);
        if let Some(i) = check.track(&osc, t, &q, &u) {
            returned.push((i, t));
        }
    }
    // The momentum starts at 0 with a relative tolerance: reported once, at the first state.
    assert_eq!(returned, [(MOMENTUM, 0.01)]);
    assert_eq!(check.states(), 201);
    let report = check.report(osc.info());
    let e = &report[ENERGY];
    println!("{e}");
    assert_eq!((e.name, e.initial, e.absolute, e.tolerance), ("energy", 1.0, false, 1e-6));
    assert!(e.ok && e.problem.is_none());
    assert!(e.max_deviation < 1e-15, "{}", e.max_deviation);
    assert_eq!(e.max_relative_deviation, Some(e.max_deviation));
    assert!(report[ENERGY_ABS].ok);
    let p = &report[MOMENTUM];
    println!("{p}");
    assert_eq!(p.initial, 0.0);
    assert!(!p.ok);
    assert_eq!(p.problem, Some(InvariantProblem::ZeroInitial));
    // Nothing is divided by the initial 0.
    assert_eq!(p.max_relative_deviation, None);
    assert!(
        (p.max_deviation - 2.0 * 0.5 * 2.0).abs() < 1e-3,
        "max |m v| = m x0 ω: {}",
        p.max_deviation
    );
    assert!(p.to_string().contains("declare `absolute = true`"));
    assert!(!check.ok());
}

#[test]
fn each_failure_is_returned_once_lowest_index_first() {
    // Moving: the momentum starts at m v0 = 2 and is far from constant.
    let osc = Oscillator { v0: 1.0, ..at_rest() };
    let mut check = InvariantCheck::new(&osc);
    let (q, u) = osc.exact(0.0);
    check.start(&osc, 0.0, &q, &u);
    let e0 = osc.energy(q[0], u[0]);
    // A state whose energy is off by 5e-7 relative: within 1e-6, but 5e-7·e0 > 1e-9 absolute.
    let t = 0.3;
    let (q, mut u) = osc.exact(t);
    let target = e0 * (1.0 + 5e-7);
    u[0] = u[0].signum() * ((target - osc.k * q[0] * q[0] / 2.0) * 2.0 / osc.m).sqrt();
    assert_eq!(check.track(&osc, t, &q, &u), Some(ENERGY_ABS));
    // The momentum failed at the same state: returned at the next call.
    assert_eq!(check.track(&osc, t, &q, &u), Some(MOMENTUM));
    assert_eq!(check.track(&osc, t, &q, &u), None);
    // Off by 2e-6 relative: now the relative energy fails too, once.
    u[0] = u[0].signum() * ((e0 * (1.0 + 2e-6) - osc.k * q[0] * q[0] / 2.0) * 2.0 / osc.m).sqrt();
    assert_eq!(check.track(&osc, 0.4, &q, &u), Some(ENERGY));
    assert_eq!(check.track(&osc, 0.5, &q, &u), None);
    let r = check.report(osc.info());
    assert_eq!(r[ENERGY].problem, Some(InvariantProblem::Exceeded { t: 0.4 }));
    assert_eq!(r[ENERGY_ABS].problem, Some(InvariantProblem::Exceeded { t: 0.3 }));
    let rel = r[ENERGY].max_relative_deviation.unwrap();
    assert!((rel - 2e-6).abs() < 1e-9, "{rel}");
    assert_eq!(r[ENERGY].t_max_deviation, 0.4);
    assert!(r[ENERGY].to_string().contains("EXCEEDED first at t = 0.4"));
    // `start` forgets all of it.
    let (q, u) = osc.exact(1.0);
    check.start(&osc, 1.0, &q, &u);
    assert!(check.ok());
    assert_eq!(check.states(), 1);
    assert!(check
        .report(osc.info())
        .iter()
        .all(|r| r.ok && r.max_deviation == 0.0 && r.t_max_deviation == 1.0));
}

#[test]
fn a_nan_is_a_failure() {
    let osc = Oscillator { v0: 1.0, ..at_rest() };
    let mut check = InvariantCheck::new(&osc);
    let (q, u) = osc.exact(0.0);
    check.start(&osc, 0.0, &q, &u);
    let nan = Vector1::new(f64::NAN);
    assert_eq!(check.track(&osc, 0.1, &nan, &u), Some(ENERGY));
    assert_eq!(check.track(&osc, 0.1, &nan, &u), Some(ENERGY_ABS));
    // The momentum does not read x: it is still fine.
    assert_eq!(check.track(&osc, 0.1, &nan, &u), None);
    // A good state later does not make the NaN go away.
    let (q, u) = osc.exact(0.2);
    assert_eq!(check.track(&osc, 0.2, &q, &u), Some(MOMENTUM));
    let r = check.report(osc.info());
    assert_eq!(r[ENERGY].problem, Some(InvariantProblem::NotFinite { t: 0.1 }));
    assert!(r[ENERGY].max_deviation.is_nan() && !r[ENERGY].ok);
    assert!(r[ENERGY].to_string().contains("NOT FINITE"));

    // A NaN initial value.
    check.start(&osc, 0.0, &nan, &u);
    assert_eq!(check.track(&osc, 0.1, &q, &u), Some(ENERGY));
    let r = check.report(osc.info());
    assert_eq!(r[ENERGY].problem, Some(InvariantProblem::NotFinite { t: 0.0 }));
    assert_eq!(r[ENERGY].max_relative_deviation, None);
}

#[test]
fn along_a_simulation_the_energy_holds_to_the_integration_error() {
    let osc = Oscillator { v0: 1.0, ..at_rest() };
    let mut check = InvariantCheck::new(&osc);
    let mut failures = Vec::new();
    let options = SimOptions { t_end: 20.0, ..SimOptions::default() };
    // The observer's first call (t = 0) starts the tracker.
    let summary = simulate(&osc, &options, |t, _mode, q, u| {
        if let Some(i) = check.track(&osc, t, q, u) {
            failures.push((i, t));
        }
        Control::Continue
    })
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(summary.t, 20.0);
    assert_eq!(check.states(), summary.steps + 1);
    let r = check.report(osc.info());
    for x in &r {
        println!("{x}");
    }
    // rtol 1e-8 over 6.4 periods.
    assert!(r[ENERGY].ok, "{}", r[ENERGY]);
    assert!(r[ENERGY].max_relative_deviation.unwrap() < 1e-7);
    assert_eq!(failures.len(), 2, "{failures:?}");
    // In the order they happen: the momentum at once, the absolute energy (1e-9 of an energy of
    // 2) when the integration error reaches it.
    assert_eq!((failures[0].0, failures[1].0), (MOMENTUM, ENERGY_ABS));
    assert!(failures[0].1 < failures[1].1);
}

#[test]
fn a_model_without_invariants_has_an_empty_tracker() {
    // The hand-written pendulum declares none and keeps the trait's default `invariants`.
    let p = common::pendulum::Pendulum::horizontal(1.0, 9.81, 1.0);
    let mut check = InvariantCheck::new(&p);
    assert!(check.is_empty());
    let (q, u) = (
        mechgen_runtime::nalgebra::Vector2::new(1.0, 0.0),
        mechgen_runtime::nalgebra::Vector2::new(0.0, 0.0),
    );
    check.start(&p, 0.0, &q, &u);
    assert_eq!(check.track(&p, 0.1, &q, &u), None);
    assert!(check.ok() && check.report(p.info()).is_empty());
}
