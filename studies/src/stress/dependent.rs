//! Constraint gradients that become dependent:
//! - the seed's S1 (`sphere_skew_lines`, mode S1): 8 rows of rank 5 at every state, redundant by
//!   design; the consistency of the redundant rows along the motion;
//! - a parallelogram four-bar (`four_bar`) driven through its collinear configuration, where the
//!   loop-closure Jacobian drops from rank 2 to rank 1;
//! - the accuracy of the reaction from (2.4), (2.5) and (2.6) against the condition number of
//!   `G = A M⁻¹ A'`, against a double-double reference ([`crate::report::conditioning`]).

use super::by_name::output_index;
use super::markdown::{e2, failure_text, png, table, Section};
use crate::report::conditioning;
use crate::report::plot::{Figure, Series};
use mechgen_driver::CliError;
use mechgen_runtime::projection::ProjectionOptions;
use mechgen_runtime::{Control, InitialOverrides, Method, SimOptions, Stabilization};

pub(super) fn section(quick: bool) -> Result<Section, CliError> {
    let mut md = String::from("## 4. Dependent constraint gradients\n\n");
    md.push_str(&redundant_sphere(quick)?);
    let (four_bar_md, fig) = four_bar_passages(quick)?;
    md.push_str(&four_bar_md);
    md.push_str(&formula_accuracy());
    Ok(Section { markdown: md, figures: vec![(fig, "four-bar-gram".into())] })
}

/// S1 at several tolerances: rank, consistency residual, drift, energy.
fn redundant_sphere(quick: bool) -> Result<String, CliError> {
    let model = super::by_name::model("sphere_skew_lines")?;
    let mode = model.info().mode_index("S1").expect("sphere_skew_lines has mode S1");
    let t_end = if quick { 3.0 } else { 30.0 };
    let ie = output_index(&*model, "energy");
    let mut rows = Vec::new();
    let cases: &[(f64, Stabilization)] = &[
        (1e-6, Stabilization::None),
        (1e-8, Stabilization::None),
        (1e-10, Stabilization::None),
        (1e-8, Stabilization::Projection(ProjectionOptions::default())),
    ];
    for &(rtol, stabilization) in cases {
        let opts =
            SimOptions { mode, t_end, rtol, atol: rtol, stabilization, ..Default::default() };
        let mut out = vec![0.0; model.info().outputs.len()];
        let (mut e0, mut e1) = (None, 0.0);
        let s = model
            .simulate(
                &opts,
                InitialOverrides::default(),
                &mut |t: f64, _: usize, q: &[f64], u: &[f64]| {
                    model.outputs(t, q, u, &mut out);
                    e0.get_or_insert(out[ie]);
                    e1 = out[ie];
                    Control::Continue
                },
            )
            .map_err(|e| CliError::failure(format!("S1 at rtol {rtol:e}: {e}")))?;
        rows.push(vec![
            format!("{rtol:e}"),
            stabilization.name().to_string(),
            format!("{} … {}", s.min_rank, s.max_rank),
            e2(s.max_consistency_residual_rel),
            e2(s.max_consistency_residual_rel / rtol),
            e2(s.max_constraint_residual.position),
            e2((e1 - e0.unwrap_or(e1)).abs()),
            s.indeterminate.to_string(),
        ]);
    }
    let mut md = format!(
        "### The seed's S1: redundant by design\n\n`sphere_skew_lines` in mode S1 (8 constraint rows, rank 5), \
         dopri5, t_end = {t_end} s.\n\n"
    );
    md.push_str(&table(
        &[
            "rtol",
            "stabilization",
            "rank of A",
            "max consistency residual",
            "… / rtol",
            "max φ",
            "|ΔE|",
            "reactions indeterminate",
        ],
        &rows,
    ));
    md.push_str(
        "\nThe rank is decided at every evaluation by the pivoted Cholesky factorization of G with the \
         relative pivot tolerance 1e-12 (`ReactionOptions::rank_tol_rel`); it is 5 throughout. The redundant \
         rows are consistent only on the constraint manifold: off it, by the drift, the consistency residual \
         (the backward error |Ĝμ − ĉ| / ((tr Ĝ)² |μ|² + |ĉ|²)^{1/2} of the equilibrated system, over the rows the basic solution leaves out) grows in proportion to the \
         tolerance (the ratio column), and the runtime stops with an error beyond 1e3·rtol \
         (`CONSISTENCY_DRIFT_FACTOR`); a contradiction gives O(1). With projection the state is on the manifold after every step \
         and the residual is at round-off. The physical reactions of S1 are indeterminate (H is rank-deficient), \
         which the summary reports instead of deciding a release on them.\n\n",
    );
    Ok(md)
}

/// The four-bar through its collinear configurations, with and without projection.
fn four_bar_passages(quick: bool) -> Result<(String, Figure), CliError> {
    let model = super::by_name::model("four_bar")?;
    let t_end = if quick { 2.0 } else { 10.0 };
    let (ig, ie) = (output_index(&*model, "gram_det"), output_index(&*model, "energy"));
    let mut rows = Vec::new();
    let mut fig = Figure::new(
        format!("four-bar: det(J J') along the motion, t_end = {t_end} s"),
        "t (s)",
        "det(J J')",
    )
    .log_y();
    let cases = [
        ("dopri5, none", Method::Dopri5, Stabilization::None),
        (
            "dopri5, projection",
            Method::Dopri5,
            Stabilization::Projection(ProjectionOptions::default()),
        ),
        (
            "radau5, projection",
            Method::Radau5,
            Stabilization::Projection(ProjectionOptions::default()),
        ),
    ];
    for (name, method, stabilization) in cases {
        let opts = SimOptions {
            t_end,
            rtol: 1e-8,
            atol: 1e-8,
            method,
            stabilization,
            ..Default::default()
        };
        let mut out = vec![0.0; model.info().outputs.len()];
        let mut gram = Vec::new();
        let (mut e0, mut e1) = (None, 0.0);
        let result = model.simulate(
            &opts,
            InitialOverrides::default(),
            &mut |t: f64, _: usize, q: &[f64], u: &[f64]| {
                model.outputs(t, q, u, &mut out);
                gram.push((t, out[ig]));
                e0.get_or_insert(out[ie]);
                e1 = out[ie];
                Control::Continue
            },
        );
        let min_gram = gram.iter().map(|g| g.1).fold(f64::INFINITY, f64::min);
        let passages = gram
            .windows(3)
            .filter(|w| w[1].1 < w[0].1 && w[1].1 <= w[2].1 && w[1].1 < 1e-2)
            .count();
        fig.series.push(Series::line(name, gram.iter().map(|&(t, g)| (t, g.max(1e-30))).collect()));
        rows.push(match result {
            Ok(s) => vec![
                name.to_string(),
                format!("reached t = {:.3}", s.t),
                passages.to_string(),
                e2(min_gram),
                format!("{} … {}", s.min_rank, s.max_rank),
                e2((e1 - e0.unwrap_or(e1)).abs()),
                e2(s.max_constraint_residual.position),
                e2(s.max_consistency_residual_rel),
            ],
            Err(e) => vec![
                name.to_string(),
                format!("failed: {}", failure_text(&e)),
                passages.to_string(),
                e2(min_gram),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
            ],
        });
    }
    let mut md = format!(
        "### A four-bar driven through its collinear configuration\n\n`four_bar`: parallelogram linkage \
         (crank 1, coupler 2, rocker 1, ground 2), started turning on the parallelogram branch; every half \
         turn of the crank it passes θ1 = θ2 = θ3 = 0 (mod π), where the two rows of the loop-closure Jacobian \
         become dependent (det J J' → 0). rtol = atol = 1e-8, t_end = {t_end} s. A passage is a local minimum of \
         det J J' below 1e-2 at the accepted steps.\n\n"
    );
    md.push_str(&table(
        &[
            "run",
            "outcome",
            "passages",
            "min det J J'",
            "rank of A",
            "|ΔE|",
            "max φ",
            "max consistency residual",
        ],
        &rows,
    ));
    md.push_str(&format!("\n{}\n\n", png("four-bar-gram")));
    Ok((md, fig))
}

/// The accuracy study of the three formulas.
fn formula_accuracy() -> String {
    let rows = conditioning::study();
    format!(
        "### Accuracy of (2.4), (2.5) and (2.6) against cond(G)\n\nRelative error of A'λ against a reference \
         computed in double-double arithmetic from the same f64 inputs (`studies/src/report/conditioning.rs`; the \
         families are described there). cond(Ĝ) is the condition number of G scaled to a unit diagonal, \
         which is what the runtime factorizes (it equilibrates G before its rank decision).\n\n{}\n{}\n",
        conditioning::markdown_table(&rows),
        conditioning::findings(&rows)
    )
}
