//! Drift off the constraint manifold: Baumgarte's gains from low to high, and no stabilization,
//! Baumgarte and projection after every step over 1e4 periods of the Cartesian pendulum
//! (`models/pendulum.toml`, released from the horizontal; one holonomic constraint).

use super::by_name;
use super::markdown::{e2, failure_text, png, table, Section};
use crate::report::plot::{Figure, Series};
use mechgen_driver::CliError;
use mechgen_runtime::projection::ProjectionOptions;
use mechgen_runtime::{Control, DynModel, InitialOverrides, Method, SimOptions, Stabilization};
use std::time::Instant;

/// The period of the pendulum released from the horizontal with l = 1 m, g = 9.81 m/s²:
/// 4 √(l/g) K(sin 45°), K the complete elliptic integral of the first kind.
const PERIOD: f64 = 2.367_842;

/// What a long run leaves: residuals and energy sampled, and the totals.
struct Drift {
    /// `(t, |φ|, |r|, |E − E₀| / (m g l))` at the samples.
    samples: Vec<(f64, f64, f64, f64)>,
    max_position: f64,
    max_velocity: f64,
    final_position: f64,
    energy: f64,
    rhs_evals: usize,
    steps: usize,
    wall_s: f64,
}

fn run(
    model: &dyn DynModel,
    method: Method,
    stabilization: Stabilization,
    rtol: f64,
    periods: f64,
    samples: usize,
) -> Result<Drift, String> {
    let t_end = periods * PERIOD;
    // Observed at the accepted steps (no `sample`): the dense output between steps interpolates the
    // step before its projection, so it is off the manifold by the local error.
    let opts = SimOptions {
        t_end,
        rtol,
        atol: rtol,
        method,
        stabilization,
        max_steps: 50_000_000,
        ..Default::default()
    };
    let mut out = [0.0; 2];
    let mut e0 = None;
    let mut rec = Vec::new();
    let (mut phi, mut r) = ([0.0; 1], [0.0; 1]);
    let mgl = 9.81;
    let every = t_end / samples as f64;
    let mut next = 0.0;
    let start = Instant::now();
    let mut observer = |t: f64, mode: usize, q: &[f64], u: &[f64]| {
        model.outputs(t, q, u, &mut out);
        let e0 = *e0.get_or_insert(out[0]);
        if t >= next || t == t_end {
            model.position_residual(mode, t, q, &mut phi);
            model.velocity_residual(mode, t, q, u, &mut r);
            rec.push((t, phi[0].abs(), r[0].abs(), (out[0] - e0).abs() / mgl));
            next = t + every;
        }
        Control::Continue
    };
    let s = model
        .simulate(&opts, InitialOverrides::default(), &mut observer)
        .map_err(|e| failure_text(&e))?;
    let wall_s = start.elapsed().as_secs_f64();
    Ok(Drift {
        energy: rec.last().map_or(f64::NAN, |s| s.3),
        samples: rec,
        max_position: s.max_constraint_residual.position,
        max_velocity: s.max_constraint_residual.velocity,
        final_position: s.final_constraint_residual.position,
        rhs_evals: s.rhs_evals,
        steps: s.steps,
        wall_s,
    })
}

pub(super) fn section(quick: bool) -> Result<Section, CliError> {
    let model = by_name::model("pendulum")?;
    let model = &*model;
    let mut md = String::from("## 2. Constraint drift: Baumgarte's gains, and projection\n\n");

    // (a) Baumgarte's gains from low to high.
    let gain_periods = if quick { 5.0 } else { 100.0 };
    let gains: &[f64] =
        if quick { &[0.0, 10.0, 1e3] } else { &[0.0, 1.0, 10.0, 100.0, 1e3, 1e4, 1e5] };
    let rtol = 1e-6;
    let mut rows = Vec::new();
    for &gain in gains {
        let stab = if gain == 0.0 { Stabilization::None } else { Stabilization::baumgarte(gain) };
        let explicit = run(model, Method::Dopri5, stab, rtol, gain_periods, 10);
        let implicit = run(model, Method::Radau5, stab, rtol, gain_periods, 10);
        let mut row = vec![if gain == 0.0 { "none".to_string() } else { format!("{gain:.0e}") }];
        match &explicit {
            Ok(d) => row.extend([
                e2(d.max_position),
                e2(d.max_velocity),
                e2(d.energy),
                d.rhs_evals.to_string(),
            ]),
            Err(e) => {
                row.extend([format!("failed: {e}"), String::new(), String::new(), String::new()])
            }
        }
        row.push(match &implicit {
            Ok(d) => format!("{} (max φ {})", d.rhs_evals, e2(d.max_position)),
            Err(e) => format!("failed: {e}"),
        });
        rows.push(row);
    }
    md.push_str(&format!(
        "### Baumgarte's gains\n\n`pendulum` over {gain_periods} periods, rtol = atol = {rtol:e}, gains α = β \
         (residual dynamics (d/dt + α)² φ = 0). Residuals are maxima over the accepted steps; the energy \
         error is |E − E₀|/(m g l) at t_end.\n\n"
    ));
    md.push_str(&table(
        &[
            "gain α = β (1/s)",
            "max φ (m)",
            "max φ̇ (m/s)",
            "energy error",
            "dopri5 rhs evals",
            "radau5 rhs evals",
        ],
        &rows,
    ));
    md.push_str(
        "\nLarger gains pull the residuals down until the residual dynamics (rate α) become the stiffest part \
         of the system: from there on the explicit method's steps are bounded by stability (h ≲ 3/α) and its \
         cost grows with the gain, while the implicit method's does not. The gains are a trade-off; there is \
         no value that is right for every step size.\n\n",
    );

    // (b) None, Baumgarte and projection over 1e4 periods.
    let periods = if quick { 20.0 } else { 1e4 };
    let rtol = 1e-8;
    let samples = if quick { 20 } else { 1000 };
    let cases = [
        ("none", Stabilization::None),
        ("baumgarte (α = β = 10)", Stabilization::baumgarte(10.0)),
        ("projection", Stabilization::Projection(ProjectionOptions::default())),
    ];
    let mut rows = Vec::new();
    let mut fig_phi = Figure::new(
        format!("pendulum, {periods} periods, dopri5 rtol {rtol:e}: drift"),
        "t (s)",
        "|φ| (m)",
    )
    .log_y();
    let mut fig_e = Figure::new("energy error", "t (s)", "|E - E0| / (m g l)").log_y();
    for (name, stab) in cases {
        let d = run(model, Method::Dopri5, stab, rtol, periods, samples)
            .map_err(|e| CliError::failure(format!("drift, {name}: {e}")))?;
        rows.push(vec![
            name.to_string(),
            e2(d.max_position),
            e2(d.final_position),
            e2(d.max_velocity),
            e2(d.energy),
            d.rhs_evals.to_string(),
            d.steps.to_string(),
            format!("{:.2}", d.wall_s),
        ]);
        fig_phi
            .series
            .push(Series::line(name, d.samples.iter().map(|s| (s.0, s.1.max(1e-17))).collect()));
        fig_e
            .series
            .push(Series::line(name, d.samples.iter().map(|s| (s.0, s.3.max(1e-17))).collect()));
    }
    md.push_str(&format!(
        "### Over {periods} periods\n\n`pendulum`, dopri5 at rtol = atol = {rtol:e}, t_end = {:.0} s; the residuals \
         taken at about {samples} accepted steps (values of 0 are drawn at 1e-17).\n\n",
        periods * PERIOD
    ));
    md.push_str(&table(
        &[
            "stabilization",
            "max φ (m)",
            "final φ (m)",
            "max φ̇ (m/s)",
            "energy error at t_end",
            "rhs evals",
            "steps",
            "wall (s)",
        ],
        &rows,
    ));
    md.push_str(&format!(
        "\n{}\n\n{}\n\nWithout stabilization the position residual grows with the integration error, \
         step after step; Baumgarte's terms hold it at a level set by the gains and the local error; the \
         projection puts the state back on φ = 0, φ̇ = 0 after every step (least change in the M metric), so \
         the residual stays at round-off whatever the length of the run.\n",
        png("drift-long"),
        png("drift-long-energy")
    ));
    Ok(Section {
        markdown: md,
        figures: vec![(fig_phi, "drift-long".into()), (fig_e, "drift-long-energy".into())],
    })
}
