//! Extreme scales on the double pendulum in Cartesian coordinates
//! (`models/double_pendulum_cartesian.toml`, two rod constraints, `M = diag(m1, m1, m2, m2)`):
//! - all masses scaled by `s`: the motion must not change;
//! - all lengths scaled by `s` and time by `√s`: the angles must not change;
//! - the mass ratio `m2/m1` from 1e-6 to 1e6: a different system each time, compared with the same
//!   system in angles (`models/double_pendulum.toml`, no constraints, no reaction), so that what is
//!   measured is the accuracy of the constrained formulation where `G = A M⁻¹ A'` is ill-conditioned.

use super::by_name::{model, output_index, param, set_param};
use super::markdown::{e2, failure_text, table, Section};
use mechgen_driver::CliError;
use mechgen_runtime::{Control, DynModel, InitialOverrides, SimOptions};

/// The double pendulum in Cartesian coordinates, with its file's parameters.
fn cart() -> Result<Box<dyn DynModel>, CliError> {
    model("double_pendulum_cartesian")
}

/// The angles `(θ1, θ2)` at `t_end`, the relative energy error, and the run's figures.
struct Outcome {
    th: (f64, f64),
    energy: f64,
    max_position: f64,
    consistency: f64,
    rhs_evals: usize,
}

/// The run of `model` (its consistent initialization needs no scale of its own: its tolerances
/// are relative to the size of each constraint's terms).
fn run_cartesian(
    model: &dyn DynModel,
    t_end: f64,
    rtol: f64,
    atol: f64,
    energy_scale: f64,
) -> Result<Outcome, String> {
    let opts = SimOptions { t_end, rtol, atol, ..Default::default() };
    let (ie, i1, i2) =
        (output_index(model, "energy"), output_index(model, "th1"), output_index(model, "th2"));
    let mut out = vec![0.0; model.info().outputs.len()];
    let mut first = None;
    let mut last = (0.0, 0.0, 0.0);
    let s = model
        .simulate(
            &opts,
            InitialOverrides::default(),
            &mut |t: f64, _: usize, q: &[f64], u: &[f64]| {
                model.outputs(t, q, u, &mut out);
                first.get_or_insert(out[ie]);
                last = (out[ie], out[i1], out[i2]);
                Control::Continue
            },
        )
        .map_err(|e| failure_text(&e))?;
    Ok(Outcome {
        th: (last.1, last.2),
        energy: (last.0 - first.unwrap_or(last.0)).abs() / energy_scale,
        max_position: s.max_constraint_residual.position,
        consistency: s.max_consistency_residual_rel,
        rhs_evals: s.rhs_evals,
    })
}

/// The angles at `t_end` of the same system in angle coordinates.
fn run_angles(m1: f64, m2: f64, t_end: f64, rtol: f64) -> Result<(f64, f64), String> {
    let mut model = model("double_pendulum").map_err(|e| e.to_string())?;
    set_param(&mut *model, "m1", m1);
    set_param(&mut *model, "m2", m2);
    let opts = SimOptions { t_end, rtol, atol: rtol, ..Default::default() };
    let mut observer = |_: f64, _: usize, _: &[f64], _: &[f64]| Control::Continue;
    let s = model
        .simulate(&opts, InitialOverrides::default(), &mut observer)
        .map_err(|e| failure_text(&e))?;
    Ok((s.q[0], s.q[1]))
}

/// `|Δθ|` between two angle pairs.
fn dth(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - b.0).abs().max((a.1 - b.1).abs())
}

pub(super) fn section(quick: bool) -> Result<Section, CliError> {
    let scales: &[f64] =
        if quick { &[1e-6, 1.0, 1e6] } else { &[1e-6, 1e-4, 1e-2, 1.0, 1e2, 1e4, 1e6] };
    let t_end = if quick { 1.0 } else { 5.0 };
    let rtol = 1e-10;
    let fail = |what: &str, e: String| CliError::failure(format!("scales, {what}: {e}"));
    let base_model = cart()?;
    let p = |name| param(&*base_model, name);
    let (m1, m2, l1, l2, g) = (p("m1"), p("m2"), p("l1"), p("l2"), p("g"));
    let energy_scale = |m: f64, l: f64| (m1 + m2) * m * g * (l1 + l2) * l;
    let base = run_cartesian(&*base_model, t_end, rtol, rtol, energy_scale(1.0, 1.0))
        .map_err(|e| fail("reference", e))?;

    let mut md = String::from("## 3. Mass ratios and length scales\n\n");
    md.push_str(&format!(
        "`double_pendulum_cartesian` (m1 = {m1}, m2 = {m2}, l1 = {l1}, l2 = {l2}; θ1 = 1.2, θ2 = −0.4 at rest), \
         dopri5 at rtol = {rtol:e}, t_end = {t_end} s (scaled by √s with the lengths). |Δθ| is the largest \
         difference of the angles at t_end from the unscaled run; the energy error is relative to \
         (m1 + m2) g (l1 + l2).\n\n"
    ));

    // (a) masses and (b) lengths scaled together.
    let mut rows = Vec::new();
    for &s in scales {
        let mut mm = cart()?;
        set_param(&mut *mm, "m1", m1 * s);
        set_param(&mut *mm, "m2", m2 * s);
        let a = run_cartesian(&*mm, t_end, rtol, rtol, energy_scale(s, 1.0))
            .map_err(|e| fail("masses", e))?;
        let mut ml = cart()?;
        set_param(&mut *ml, "l1", l1 * s);
        set_param(&mut *ml, "l2", l2 * s);
        // Positions scale with s, velocities with √s: an absolute tolerance of the smaller scale.
        let b = run_cartesian(
            &*ml,
            t_end * s.sqrt(),
            rtol,
            rtol * s.min(s.sqrt()),
            energy_scale(1.0, s),
        )
        .map_err(|e| fail("lengths", e))?;
        rows.push(vec![
            format!("{s:.0e}"),
            e2(dth(a.th, base.th)),
            e2(a.energy),
            e2(dth(b.th, base.th)),
            e2(b.energy),
            e2(b.max_position / s),
        ]);
    }
    md.push_str("### All masses, or all lengths, scaled by s\n\n");
    md.push_str(&table(
        &[
            "s",
            "masses × s: |Δθ|",
            "energy error",
            "lengths × s: |Δθ|",
            "energy error",
            "max φ / s",
        ],
        &rows,
    ));
    let worst_m = rows.iter().map(|r| r[1].parse::<f64>().unwrap_or(0.0)).fold(0.0, f64::max);
    let worst_l = rows.iter().map(|r| r[3].parse::<f64>().unwrap_or(0.0)).fold(0.0, f64::max);
    md.push_str(&format!(
        "\nThe dimensionless results do not change: at most {} rad with the masses scaled (the reaction \
         formula and its rank decision are invariant under M → sM), {} rad with the lengths scaled (the \
         step-size control sees the scaled state through the tolerances; with tolerances scaled alike the \
         differences stay at the level of rtol).\n\n",
        e2(worst_m),
        e2(worst_l)
    ));

    // (c) the mass ratio.
    let ratios: &[f64] =
        if quick { &[1e-6, 1.0, 1e6] } else { &[1e-6, 1e-4, 1e-2, 1.0, 1e2, 1e4, 1e6] };
    let mut rows = Vec::new();
    for &r in ratios {
        let mut mm = cart()?;
        set_param(&mut *mm, "m1", 1.0);
        set_param(&mut *mm, "m2", r);
        let escale = (1.0 + r) * g * (l1 + l2);
        let a = run_cartesian(&*mm, t_end, rtol, rtol, escale);
        let angles = run_angles(1.0, r, t_end, rtol);
        rows.push(match (a, angles) {
            (Ok(a), Ok(th)) => vec![
                format!("{r:.0e}"),
                e2(dth(a.th, th)),
                e2(a.energy),
                e2(a.max_position),
                e2(a.consistency),
                a.rhs_evals.to_string(),
            ],
            (Err(e), _) | (_, Err(e)) => vec![
                format!("{r:.0e}"),
                format!("failed: {e}"),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
            ],
        });
    }
    md.push_str(&format!(
        "### Mass ratio m2/m1 (m1 = 1)\n\nAgainst the same system in angles (`double_pendulum`, no constraints): \
         |Δθ| at t_end = {t_end} s, both at rtol = {rtol:e}. cond(M) = max(r, 1/r).\n\n"
    ));
    md.push_str(&table(
        &[
            "m2/m1",
            "|Δθ| vs angles",
            "energy error",
            "max φ (m)",
            "max consistency residual",
            "rhs evals",
        ],
        &rows,
    ));
    md.push_str(
        "\nThe double pendulum is chaotic over long times, so agreement at t_end is a sharp test at this \
         short horizon: the differences come from the two formulations' different round-off and step \
         sequences, amplified by the motion.\n",
    );
    Ok(Section { markdown: md, figures: Vec::new() })
}
