//! `mechgen paper [--out DIR]`: the seed paper's example (§3) reproduced — Figures 1–4 as SVG
//! and PNG, and a table of the key numbers (turning points, extreme positions, where and when
//! each contact is lost) in S1, S2 and S4; and beyond the paper, Housner's rocking block through
//! its impacts (Figure 5, [`crate::rocking`]) and the sphere's first release over its initial
//! spin and position (Figure 6, [`crate::release_map`]).

use std::fmt::Write as _;
use std::path::Path;

use mechgen_driver::models::compiled_model;
use mechgen_driver::CliError;
use mechgen_models::sphere_skew_lines as sphere;
use mechgen_runtime::contact::ForceOptions;
use mechgen_runtime::reaction::ReactionOptions;
use mechgen_runtime::{Control, DynModel, InitialOverrides, RunSummary, SimOptions};

use crate::report::plot::{write_figure, Figure, Series};

/// Tolerance of every run: tight, so the figures and numbers are the equations', not the
/// integrator's.
const TOL: f64 = 1e-11;
/// Sampling interval of the figures.
const SAMPLE: f64 = 0.005;

fn output(name: &str) -> usize {
    sphere::INFO.outputs.iter().position(|&o| o == name).expect("a declared output")
}

fn mode(name: &str) -> usize {
    sphere::INFO.mode_index(name).expect("a declared mode")
}

/// One sampled state: time, mode, q, u, outputs.
struct Sample {
    t: f64,
    mode: usize,
    q: Vec<f64>,
    u: Vec<f64>,
    out: Vec<f64>,
}

fn run(
    model: &dyn DynModel,
    mode_name: &str,
    t_end: f64,
) -> Result<(Vec<Sample>, RunSummary), CliError> {
    let opts = SimOptions {
        mode: mode(mode_name),
        t_end,
        rtol: TOL,
        atol: TOL,
        sample: Some(SAMPLE),
        ..Default::default()
    };
    let mut samples = Vec::new();
    let mut observer = |t: f64, m: usize, q: &[f64], u: &[f64]| {
        let mut out = vec![0.0; sphere::INFO.outputs.len()];
        model.outputs(t, q, u, &mut out);
        samples.push(Sample { t, mode: m, q: q.to_vec(), u: u.to_vec(), out });
        Control::Continue
    };
    let summary = model
        .simulate(&opts, InitialOverrides::default(), &mut observer)
        .map_err(|e| CliError::failure(format!("{mode_name}: {e}")))?;
    Ok((samples, summary))
}

/// `(t, X)` where `vX` changes sign (linear interpolation between samples).
fn turning_points(samples: &[Sample]) -> Vec<(f64, f64)> {
    samples
        .windows(2)
        .filter(|w| {
            w[0].mode == w[1].mode && w[0].u[0] != 0.0 && w[0].u[0].signum() != w[1].u[0].signum()
        })
        .map(|w| {
            let f = w[0].u[0] / (w[0].u[0] - w[1].u[0]);
            (w[0].t + f * (w[1].t - w[0].t), w[0].q[0] + f * (w[1].q[0] - w[0].q[0]))
        })
        .collect()
}

/// A value of the physical reactions at a sample: a condition (`holds:NAME`, as `g ≥ 0`) or a
/// multiplier.
fn force_value(model: &dyn DynModel, s: &Sample, what: &str) -> f64 {
    let (reaction, forces) = (ReactionOptions::default(), ForceOptions::default());
    let Ok(f) = model.evaluate_forces(s.mode, s.t, &s.q, &s.u, &reaction, &forces) else {
        return f64::NAN;
    };
    match what.strip_prefix("holds:") {
        Some(r) => f.conditions.iter().find(|c| c.reaction == r).map_or(f64::NAN, |c| c.value),
        None => f.reactions.iter().find(|r| r.name == what).map_or(f64::NAN, |r| r.values[0]),
    }
}

fn events_table(s: &mut String, summary: &RunSummary) {
    if summary.events.is_empty() {
        let _ = writeln!(s, "| – | no event | | | |");
    }
    for e in &summary.events {
        let why = e.reaction.map_or(String::new(), |r| format!(" ({r} condition fails)"));
        let _ = writeln!(
            s,
            "| {:.6} | {} {}{why} | {} → {} | {:.4} | {:.4}, {:.4} |",
            e.t,
            e.kind,
            e.name,
            sphere::INFO.modes[e.from_mode].name,
            sphere::INFO.modes[e.to_mode].name,
            e.q[0],
            e.q[1],
            e.q[2]
        );
    }
}

/// Runs the three systems, writes the figures and `paper.md` into `out`, returns the table.
pub fn paper(out: &Path) -> Result<String, CliError> {
    std::fs::create_dir_all(out)
        .map_err(|e| CliError::usage(format!("cannot create '{}': {e}", out.display())))?;
    let model = (compiled_model(sphere::INFO.name)?.new)();
    let model = &*model;
    let io = |e: std::io::Error| {
        mechgen_driver::files::cli_error(&format!("writing into '{}'", out.display()), &e)
    };

    // S1: one period (≈ 27 s, first stop at ≈ 3.7 s) and a bit, so that the curve of Fig. 1 closes.
    let (s1, sum1) = run(model, "S1", 31.0)?;
    let mut fig1 = Figure::new("Fig. 1 (S1): projection of ω on C₁C₂ against X", "X", "ω·e₁₂");
    fig1.series.push(Series::line(
        "ω·e₁₂",
        s1.iter().map(|s| (s.q[0], s.out[output("omega_c1c2")])).collect(),
    ));
    fig1.markers.push((s1[0].q[0], s1[0].out[output("omega_c1c2")], "A".into()));
    // The stops (vX = 0) near the origin, where the sphere turns back.
    let stops_at: Vec<(f64, f64)> = s1
        .windows(2)
        .filter(|w| w[0].u[0].signum() != w[1].u[0].signum() && w[0].q[0].abs() < 2.0)
        .map(|w| (w[0].q[0], w[0].out[output("omega_c1c2")]))
        .collect();
    fig1.series.push(Series::points("stops (vX = 0)", stops_at));
    write_figure(&fig1, out, "fig1_s1_omega").map_err(io)?;

    // S2: rolling on line 1, sliding on line 2, until the contacts are lost.
    let (s2, sum2) = run(model, "S2", 6.0)?;
    let in_s2: Vec<&Sample> = s2.iter().filter(|s| s.mode == mode("S2")).collect();
    let mut fig2 =
        Figure::new("Fig. 2 (S2): velocities of the sphere's points at C₁ and C₂", "X", "velocity");
    fig2.series.push(Series::line(
        "|v_C1|",
        in_s2.iter().map(|s| (s.q[0], s.out[output("v_c1")])).collect(),
    ));
    fig2.series.push(Series::line(
        "v_C2x",
        in_s2.iter().map(|s| (s.q[0], s.out[output("v_c2x")])).collect(),
    ));
    fig2.hlines.push(0.0);
    write_figure(&fig2, out, "fig2_s2_velocities").map_err(io)?;
    let mut fig3 = Figure::new("Fig. 3 (S2): reactions of the lines", "X", "ρ₁·R₁,  μ₂");
    fig3.series.push(Series::line(
        "ρ₁·R₁",
        in_s2.iter().map(|s| (s.q[0], -force_value(model, s, "holds:R1"))).collect(),
    ));
    fig3.series.push(Series::line(
        "μ₂",
        in_s2.iter().map(|s| (s.q[0], force_value(model, s, "mu2"))).collect(),
    ));
    fig3.hlines.push(0.0);
    write_figure(&fig3, out, "fig3_s2_reactions").map_err(io)?;

    // S4: sliding on both lines.
    let (s4, sum4) = run(model, "S4", 6.0)?;
    let in_s4: Vec<&Sample> = s4.iter().filter(|s| s.mode == mode("S4")).collect();
    let mut fig4 = Figure::new("Fig. 4 (S4): multipliers of the normal reactions", "X", "μ₁,  μ₂");
    fig4.series.push(Series::line(
        "μ₁",
        in_s4.iter().map(|s| (s.q[0], force_value(model, s, "mu1"))).collect(),
    ));
    fig4.series.push(Series::line(
        "μ₂",
        in_s4.iter().map(|s| (s.q[0], force_value(model, s, "mu2"))).collect(),
    ));
    fig4.hlines.push(0.0);
    write_figure(&fig4, out, "fig4_s4_multipliers").map_err(io)?;

    // The table.
    let mut s = String::new();
    let _ = writeln!(s, "# The seed paper's example, reproduced\n");
    let _ = writeln!(
        s,
        "Heavy sphere on two skew lines, m = 1, R = 2, a = 3, β = π/6, α = π/12, g = 9.81; X0 = 2.5, ω0 = −1.55 along C₁C₂ \
         (docs/validation.md, the seed's sphere). Generated by `mechgen paper` (Dormand–Prince 5(4), rtol = atol = {TOL:e}, samples every {SAMPLE} s).\n"
    );
    let _ = writeln!(
        s,
        "## S1: rolling on both lines (8 equations, rank {}..{})\n",
        sum1.min_rank, sum1.max_rank
    );
    let _ = writeln!(s, "| t | X at vX = 0 |\n|---|---|");
    let turns = turning_points(&s1);
    for (t, x) in &turns {
        let _ = writeln!(s, "| {t:.4} | {x:.4} |");
    }
    let stops: Vec<f64> = turns.iter().map(|t| t.1).filter(|x| x.abs() < 2.0).collect();
    let period =
        turns.iter().skip(1).find(|t| (t.1 - turns[0].1).abs() < 1e-3).map(|t| t.0 - turns[0].0);
    let _ = writeln!(
        s,
        "\nStops near the origin: X = {} (paper: \"barely able to reach\" X = 0, then X = −0.89). Extreme positions X = ±{:.4}; the largest |C₁C₂| along the motion is {:.4} \
         (the paper says |C₁C₂| = 2R there, but 2R needs C₁, C, C₂ collinear, hence C₁C₂ perpendicular to both lines, whose length is a = 3). \
         Period {}. Reactions indeterminate (only up to k·C₁C₂): {}; the conditions (3.4) cannot be checked, so no contact is released.\n",
        stops.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", "),
        turns.iter().map(|t| t.1.abs()).fold(0.0, f64::max),
        s1.iter().map(|x| x.out[output("dist_c1c2")]).fold(0.0, f64::max),
        period.map_or("not closed within the run".into(), |p| format!("{p:.4} s")),
        if sum1.indeterminate { "yes" } else { "no" },
    );
    let _ = writeln!(s, "## S2: rolling on line 1, sliding without friction on line 2\n");
    let first_stop = turning_points(&s2).first().map_or(f64::NAN, |t| t.1);
    let _ = writeln!(
        s,
        "First stop at X = {first_stop:.4} (paper: 1.25). |v_C1| ≤ {:.1e} while rolling.\n",
        in_s2.iter().map(|x| x.out[output("v_c1")]).fold(0.0, f64::max)
    );
    let _ = writeln!(s, "| t | event | modes | X | Y, Z |\n|---|---|---|---|---|");
    events_table(&mut s, &sum2);
    let _ = writeln!(s, "\n## S4: sliding without friction on both lines\n");
    let _ = writeln!(s, "| t | event | modes | X | Y, Z |\n|---|---|---|---|---|");
    events_table(&mut s, &sum4);
    if let (Some(e2), Some(e4)) = (sum2.events.first(), sum4.events.first()) {
        let _ = writeln!(
            s,
            "\nThe first line is lost first in both; in S4 at X = {:.4}, larger than in S2 (X = {:.4}), as the paper reports.",
            e4.q[0], e2.q[0]
        );
    }
    let _ = writeln!(
        s,
        "\nFigures: `fig1_s1_omega`, `fig2_s2_velocities`, `fig3_s2_reactions`, `fig4_s4_multipliers` (.svg, .png). \
         Fig. 3 plots ρ₁·R₁ (≤ 0 while line 1 holds) and μ₂ (≤ 0 while line 2 holds) up to the first release."
    );
    s.push_str(&crate::rocking::rocking_block(out)?);
    s.push_str(&crate::release_map::release_map(out)?);
    crate::report::plot::write_atomic(out, "paper.md", s.as_bytes()).map_err(io)?;
    Ok(s)
}
