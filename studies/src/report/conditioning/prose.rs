//! The study's rows as the report's Markdown: the table ([`markdown_table`]) and the findings
//! ([`findings`]), a short account of where each formula loses accuracy whose every number is
//! taken from the rows, so that the text cannot drift from the run it describes.

use std::fmt::Write as _;

use mechgen_runtime::reaction::ReactionOptions;

use super::formulas::{relative_error, B_RANK_TOL};
use super::study::{ConditioningRow, RuntimeOutcome};

/// Machine epsilon of `f64` (`2⁻⁵²`), the unit of the error estimates.
pub const EPS: f64 = f64::EPSILON;

fn sci(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.is_infinite() {
        "∞".into()
    } else if x.is_nan() {
        "NaN".into()
    } else {
        format!("{x:.1e}")
    }
}

fn parameter_text(r: &ConditioningRow) -> String {
    if r.parameter == 0.0 {
        "0".into()
    } else if r.at_switch {
        format!("{:.3e}", r.parameter)
    } else {
        format!("{:.0e}", r.parameter)
    }
}

fn runtime_error_text(o: &RuntimeOutcome) -> String {
    match (o.rel_error, &o.error) {
        (Some(e), _) => sci(e),
        (None, Some(err)) if err.starts_with("inconsistent") => "inconsistent".into(),
        (None, _) => "error".into(),
    }
}

/// The rows as a Markdown table. Errors are `|A'λ − ref| / |ref|`; "fail" is a breakdown of the
/// Cholesky of `G`; "inconsistent" is the runtime's consistency error (no reaction returned).
pub fn markdown_table(rows: &[ConditioningRow]) -> String {
    let mut s = String::new();
    s.push_str(
        "| family | param | cond(G) | cond(Ĝ) | pivot ratio: pivoted | natural | (2.6) | (2.5) runtime | (2.5) pinv | (2.4) | rank runtime | rank (2.4) | residual runtime | flag | ref Δ |\n",
    );
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let rank = r.auto.rank.map_or("—".into(), |k| format!("{k}/{}", r.rows));
        let mut pinv = runtime_error_text(&r.pinv);
        if r.pinv.rank != r.auto.rank {
            let _ = write!(pinv, " (rank {})", r.pinv.rank.map_or("—".into(), |k| k.to_string()));
        }
        let flag = match (&r.auto.error, r.auto.rank) {
            (Some(e), _) if e.starts_with("inconsistent") => "inconsistent",
            (Some(_), _) => "error",
            (None, Some(k)) if k < r.rows => "rank-deficient",
            _ => "",
        };
        let _ = writeln!(
            s,
            "| {}{} | {} = {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {}/{} | {} | {} | {} |",
            r.family,
            if r.at_switch { " (switch)" } else { "" },
            r.parameter_name,
            parameter_text(r),
            sci(r.cond_g),
            sci(r.cond_g_scaled),
            sci(r.pivot_ratio),
            sci(r.pivot_ratio_natural),
            r.err_26.map_or("fail".into(), sci),
            runtime_error_text(&r.auto),
            pinv,
            sci(r.err_24),
            rank,
            r.rank_24,
            r.rows,
            r.auto.residual_rel.map_or("—".into(), sci),
            flag,
            sci(r.reference_check),
        );
    }
    s
}

/// Largest `err / scale` over the rows where `f` gives `(err, scale)`.
fn max_ratio<'a>(
    rows: impl Iterator<Item = &'a ConditioningRow>,
    f: impl Fn(&ConditioningRow) -> Option<(f64, f64)>,
) -> Option<(f64, &'a ConditioningRow)> {
    rows.filter_map(|r| f(r).map(|(e, s)| (e / s, r))).filter(|(k, _)| k.is_finite()).fold(
        None,
        |best, (k, r)| match best {
            Some((b, _)) if b >= k => best,
            _ => Some((k, r)),
        },
    )
}

fn at(r: &ConditioningRow) -> String {
    format!("{} {} = {}", r.family, r.parameter_name, parameter_text(r))
}

/// `(lo, hi)` of `f` over `rows` (`None` if `f` gives nothing).
fn range<'a>(
    rows: impl Iterator<Item = &'a ConditioningRow>,
    f: impl Fn(&ConditioningRow) -> Option<f64>,
) -> Option<(f64, f64)> {
    rows.filter_map(f).fold(None, |acc, x| match acc {
        None => Some((x, x)),
        Some((lo, hi)) => Some((lo.min(x), hi.max(x))),
    })
}

/// Least-squares slope of `log error` against `log cond(Ĝ)` over the rows whose error is above
/// round-off (`> 10 ε`) and not saturated (`< 0.1`): the `p` in "error ∝ cond(Ĝ)^p". `None`
/// with fewer than three such rows or no spread in `cond(Ĝ)`.
fn growth_exponent<'a>(
    rows: impl Iterator<Item = &'a ConditioningRow>,
    err: impl Fn(&ConditioningRow) -> Option<f64>,
) -> Option<f64> {
    let points: Vec<(f64, f64)> = rows
        .filter(|r| r.cond_g_scaled.is_finite() && !r.at_switch)
        .filter_map(|r| {
            err(r).filter(|&e| e > 10.0 * EPS && e < 0.1).map(|e| (r.cond_g_scaled.ln(), e.ln()))
        })
        .collect();
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let (mx, my) =
        (points.iter().map(|p| p.0).sum::<f64>() / n, points.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = points.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 1.0).then(|| sxy / sxx)
}

/// "(2.6) error ∝ cond(Ĝ)^0.98" or, when it stays at round-off, its largest value.
fn growth_text(
    label: &str,
    rows: &[&ConditioningRow],
    err: impl Fn(&ConditioningRow) -> Option<f64> + Copy,
) -> String {
    match growth_exponent(rows.iter().copied(), err) {
        Some(p) => format!("{label} error ∝ cond(Ĝ)^{p:.2}"),
        None => {
            let worst = range(rows.iter().copied().filter(|r| r.cond_g_scaled.is_finite()), err)
                .map_or(f64::NAN, |(_, hi)| hi);
            format!("{label} error stays at round-off (≤ {})", sci(worst))
        }
    }
}

/// "δ from 1e-6 to 1e-8" for rows in grid order.
fn span(rows: &[&ConditioningRow]) -> String {
    match (rows.first(), rows.last()) {
        (Some(a), Some(b)) if a.parameter == b.parameter => {
            format!("{} = {}", a.parameter_name, parameter_text(a))
        }
        (Some(a), Some(b)) => {
            format!("{} from {} to {}", a.parameter_name, parameter_text(a), parameter_text(b))
        }
        _ => String::new(),
    }
}

/// A short account of where each formula loses accuracy, with the numbers taken from `rows`.
pub fn findings(rows: &[ConditioningRow]) -> String {
    let defaults = ReactionOptions::default();
    let tol = defaults.rank_tol_rel;
    let mut s = String::new();
    let finite = || rows.iter().filter(|r| r.cond_g.is_finite());

    // (2.6): against cond(G) and against the equilibrated cond(Ĝ).
    let _ = write!(s, "- (2.6), unpivoted Cholesky of G formed in f64: ");
    let kept = |r: &ConditioningRow| r.err_26.filter(|&e| e < 0.5);
    if let (Some((k, _)), Some((k_hat, r_hat))) = (
        max_ratio(finite(), |r| kept(r).map(|e| (e, r.cond_g * EPS))),
        max_ratio(finite(), |r| kept(r).map(|e| (e, r.cond_g_scaled * EPS))),
    ) {
        let _ = write!(
            s,
            "error ≤ {k:.2}·cond(G)·ε wherever it kept a digit, and ≤ {k_hat:.2}·cond(Ĝ)·ε (largest at {}), Ĝ = G with unit diagonal",
            at(r_hat)
        );
    }
    // The input where a row scaling makes cond(G) most misleading while (2.6) stays accurate.
    if let Some(r) = finite()
        .filter(|r| r.err_26.is_some_and(|e| e < 1e3 * EPS))
        .max_by(|a, b| (a.cond_g / a.cond_g_scaled).total_cmp(&(b.cond_g / b.cond_g_scaled)))
    {
        let _ = write!(
            s,
            " — a scaling of rows costs it nothing: at {} cond(G) = {} but cond(Ĝ) = {}, error {}",
            at(r),
            sci(r.cond_g),
            sci(r.cond_g_scaled),
            r.err_26.map_or("—".into(), sci)
        );
    }
    let lost: Vec<&ConditioningRow> =
        finite().filter(|r| !r.err_26.is_some_and(|e| e < 0.5)).collect();
    if let Some(r) = lost.iter().min_by(|a, b| a.cond_g_scaled.total_cmp(&b.cond_g_scaled)) {
        let _ = write!(
            s,
            "; no correct digit (error ≥ 0.5, or the Cholesky of G broke down) from cond(Ĝ) ≈ {} on ({}: {})",
            sci(r.cond_g_scaled),
            at(r),
            r.err_26.map_or("breakdown".into(), |e| format!("error {}", sci(e)))
        );
    }
    let redundant: Vec<&ConditioningRow> = rows.iter().filter(|r| r.exactly_redundant).collect();
    for r in &redundant {
        let _ = write!(
            s,
            "; on the exactly redundant input ({}) {}",
            at(r),
            match r.err_26 {
                Some(e) => format!("the Cholesky happened to get a positive round-off pivot, and with a consistent c the huge λ it implies still gives A'λ to {}", sci(e)),
                None => "the Cholesky broke down".into(),
            }
        );
    }
    let _ = writeln!(s, ".");

    // (2.4)
    let _ =
        write!(s, "- (2.4), L B⁺c from a column-pivoted QR of B' (cutoff {B_RANK_TOL:.0e} on B): ");
    let full_24 = |r: &ConditioningRow| r.rank_24 == r.rows;
    if let (Some((k, _)), Some((k_hat, r_hat))) = (
        max_ratio(finite(), |r| full_24(r).then_some((r.err_24, r.cond_g.sqrt() * EPS))),
        max_ratio(finite(), |r| full_24(r).then_some((r.err_24, r.cond_g_scaled.sqrt() * EPS))),
    ) {
        let _ = write!(
            s,
            "error ≤ {k:.2}·sqrt(cond(G))·ε = {k:.2}·cond(B)·ε, and ≤ {k_hat:.2}·sqrt(cond(Ĝ))·ε (largest at {}), while it keeps full rank",
            at(r_hat)
        );
    }
    if let Some(r) = finite().filter(|r| full_24(r)).max_by(|a, b| a.cond_g.total_cmp(&b.cond_g)) {
        let _ = write!(
            s,
            "; it keeps full rank up to cond(G) = {} ({}, error {})",
            sci(r.cond_g),
            at(r),
            sci(r.err_24)
        );
    }
    if let Some(r) = finite().filter(|r| !full_24(r)).min_by(|a, b| a.cond_g.total_cmp(&b.cond_g)) {
        let _ = write!(
            s,
            " and declares a row dependent from cond(G) = {} on ({}: error {}, as the runtime below its switch)",
            sci(r.cond_g),
            at(r),
            sci(r.err_24)
        );
    }
    if let Some((_, hi)) = range(redundant.iter().copied(), |r| Some(r.err_24)) {
        let _ = write!(s, "; on exactly redundant inputs its error is ≤ {}", sci(hi));
    }
    let _ = writeln!(s, ".");

    // The runtime, family by family.
    let _ = writeln!(
        s,
        "- Per family, and (2.5) in the runtime (default options: Auto, rank_tol_rel = {tol:.0e} on the pivots of G relative to max G_ii, consistency_tol_rel = {:.0e}):",
        defaults.consistency_tol_rel
    );
    let mut names: Vec<&str> = rows.iter().map(|r| r.family).collect();
    names.dedup();
    for name in names {
        let fam: Vec<&ConditioningRow> = rows.iter().filter(|r| r.family == name).collect();
        let mut parts: Vec<String> = Vec::new();
        let max_cond =
            fam.iter().map(|r| r.cond_g_scaled).filter(|c| c.is_finite()).fold(0.0, f64::max);
        parts.push(format!(
            "cond(Ĝ) up to {}: {}, {} (fits over the rows above round-off, (2.4) while it keeps full rank)",
            sci(max_cond),
            growth_text("(2.6)", &fam, |r| r.err_26),
            growth_text("(2.4)", &fam, |r| (r.rank_24 == r.rows).then_some(r.err_24))
        ));
        let is_full = |r: &ConditioningRow| r.auto.rank == Some(r.rows);
        let full_ok: Vec<&ConditioningRow> =
            fam.iter().copied().filter(|r| is_full(r) && r.auto.error.is_none()).collect();
        if let Some((k, r)) = max_ratio(full_ok.iter().copied(), |r| {
            r.auto.rel_error.map(|e| (e, r.cond_g_scaled * EPS))
        }) {
            let worst =
                range(full_ok.iter().copied(), |r| r.auto.rel_error).map_or(0.0, |(_, hi)| hi);
            parts.push(format!(
                "the runtime, where it keeps full rank and returns, has error ≤ {k:.2}·cond(Ĝ)·ε (largest at {}), at most {}",
                at(r),
                sci(worst)
            ));
        }
        let alarm: Vec<&ConditioningRow> =
            fam.iter().copied().filter(|r| is_full(r) && r.auto.error.is_some()).collect();
        if !alarm.is_empty() {
            let residual = range(alarm.iter().copied(), |r| r.auto.residual_rel)
                .map_or(f64::NAN, |(_, hi)| hi);
            let e26 = range(alarm.iter().copied(), |r| r.err_26).map_or(f64::NAN, |(_, hi)| hi);
            let e24 =
                range(alarm.iter().copied(), |r| Some(r.err_24)).map_or(f64::NAN, |(_, hi)| hi);
            parts.push(format!(
                "with full rank decided it still reports the constraints inconsistent for {} (consistency residual (backward error) up to {}), though they are consistent and (2.6) on the same G is accurate to {}, (2.4) to {}: the residual of a backward-stable solve is about ε·|G||λ|, which can exceed ε·|c| by up to cond(G)",
                span(&alarm),
                sci(residual),
                sci(e26),
                sci(e24)
            ));
        }
        let switch: Vec<&ConditioningRow> = fam.iter().copied().filter(|r| r.at_switch).collect();
        if let [hi, lo] = switch[..] {
            let mut text = format!(
                "it decides rank {} below {} = {:.3e} (bisection; full rank at {:.3e}), where the exact smallest pivot ratio is {:.2e} in the natural order and {:.2e} pivoted",
                lo.auto.rank.map_or("?".into(), |k| k.to_string()),
                lo.parameter_name,
                lo.parameter,
                hi.parameter,
                hi.pivot_ratio_natural,
                hi.pivot_ratio
            );
            // Which pivot test the switch is: the ratio that equals rank_tol_rel at the bracket
            // (the bracket is 0.1 % wide, the ratios vary like a low power of the parameter).
            let crosses = |ratio: f64| (ratio / tol - 1.0).abs() < 0.02;
            let _ = write!(
                text,
                "{}",
                if crosses(hi.pivot_ratio_natural) {
                    " — where the natural-order pivots cross rank_tol_rel: Auto's first attempt (the natural order at full rank) decides"
                } else if crosses(hi.pivot_ratio) {
                    " — where the pivoted factorization's pivot crosses rank_tol_rel"
                } else {
                    " — not where a pivot ratio crosses rank_tol_rel: the runtime's decision is more than the relative pivot test there"
                }
            );
            // Pivot ratios ∝ parameter^k: k from the last two grid rows above the switch, to
            // predict where each reaches the tolerance.
            let above: Vec<&ConditioningRow> = fam
                .iter()
                .copied()
                .filter(|r| !r.at_switch && r.parameter > hi.parameter && r.pivot_ratio > 0.0)
                .collect();
            if let [.., p, q] = above[..] {
                let predict = |ratio: fn(&ConditioningRow) -> f64| {
                    let k = (ratio(q) / ratio(p)).ln() / (q.parameter / p.parameter).ln();
                    (k, q.parameter * (tol / ratio(q)).powf(1.0 / k))
                };
                let (k_nat, at_nat) = predict(|r| r.pivot_ratio_natural);
                let (_, at_piv) = predict(|r| r.pivot_ratio);
                let _ = write!(
                    text,
                    "; the ratios scale like {}^{k_nat:.2} and reach {tol:.0e} at {at_nat:.3e} in the natural order (Auto's first attempt with no decision remembered) and at {at_piv:.3e} pivoted (PseudoInverse, and Auto when the remembered decision fails)",
                    hi.parameter_name
                );
            }
            parts.push(text);
        } else if fam.iter().all(|r| is_full(r) || r.exactly_redundant) {
            parts.push("it keeps full rank on the whole grid".into());
        }
        let below: Vec<&ConditioningRow> = fam
            .iter()
            .copied()
            .filter(|r| r.auto.rank.is_some_and(|k| k < r.rows) && !r.exactly_redundant)
            .collect();
        let inconsistent: Vec<&ConditioningRow> =
            below.iter().copied().filter(|r| r.auto.error.is_some()).collect();
        if let Some((_, worst)) = range(inconsistent.iter().copied(), |r| r.auto.residual_rel) {
            parts.push(format!("below the switch it reports the constraints inconsistent (consistency residual (backward error) up to {}) for {}", sci(worst), span(&inconsistent)));
        }
        let silent: Vec<&ConditioningRow> =
            below.iter().copied().filter(|r| r.auto.error.is_none()).collect();
        if let Some((lo, hi)) = range(silent.iter().copied(), |r| r.auto.rel_error) {
            let residual = range(silent.iter().copied(), |r| r.auto.residual_rel)
                .map_or(f64::NAN, |(_, hi)| hi);
            parts.push(format!(
                "it returns the rank-deficient reaction without an error for {} (consistency residual (backward error) ≤ {}), with error {} … {} against the exact reaction",
                span(&silent),
                sci(residual),
                sci(lo),
                sci(hi)
            ));
        }
        if let Some(red) = fam.iter().find(|r| r.exactly_redundant) {
            let mut text = format!(
                "on the exactly redundant input it decides rank {}/{}, error {}, residual {}",
                red.auto.rank.map_or("?".into(), |k| k.to_string()),
                red.rows,
                runtime_error_text(&red.auto),
                red.auto.residual_rel.map_or("—".into(), sci)
            );
            // How far the exact reaction at the smallest ε > 0 is from the redundant one.
            if let Some(small) = fam
                .iter()
                .filter(|r| r.parameter > 0.0)
                .min_by(|a, b| a.parameter.total_cmp(&b.parameter))
            {
                let _ = write!(
                    text,
                    "; the exact reaction at {} = {} differs from it by {} (relative): the perturbed row is a constraint of its own however small {} is",
                    small.parameter_name,
                    parameter_text(small),
                    sci(relative_error(&small.reference, &red.reference)),
                    small.parameter_name
                );
            }
            parts.push(text);
        }
        let _ = writeln!(s, "  - {name}: {}.", parts.join("; "));
    }

    // The reference.
    if let Some(worst) = rows.iter().max_by(|a, b| a.reference_check.total_cmp(&b.reference_check))
    {
        let _ = writeln!(
            s,
            "- Reference: (2.6) and (2.4) in double-double agree to {} or better (worst at {}, cond(G) = {}, i.e. about cond(G)·{:.0e}); smaller differences of the f64 formulas from it are not resolved there.",
            sci(worst.reference_check),
            at(worst),
            sci(worst.cond_g),
            worst.reference_check / worst.cond_g
        );
    }
    s
}
