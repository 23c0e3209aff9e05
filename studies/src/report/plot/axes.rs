//! Where things go on a figure's axes: the range of each axis (a margin around the data on a
//! linear axis, whole decades on a logarithmic one), the tick labels, and the legend's corner
//! (the one that covers the fewest points). Arithmetic on the [`Figure`] only, no drawing, so
//! that the unit tests check it directly.

use plotters::prelude::SeriesLabelPosition;

use super::figure::{on_axis, Figure, Scale};

/// The axis range for values `lo..=hi` (or none), with a 5 % margin on each side.
fn padded_range(bounds: Option<(f64, f64)>) -> (f64, f64) {
    let Some((lo, hi)) = bounds else {
        return (0.0, 1.0);
    };
    let span = hi - lo;
    let scale = lo.abs().max(hi.abs());
    let (a, b) = if span <= scale * 1e-12 {
        // A single value (or a series constant up to rounding): centre it in a visible window.
        let mid = 0.5 * lo + 0.5 * hi;
        let half = if mid == 0.0 { 1.0 } else { 0.1 * mid.abs() };
        (mid - half, mid + half)
    } else {
        let m = 0.05 * span;
        (lo - m, hi + m)
    };
    if a.is_finite() && b.is_finite() && a < b {
        (a, b)
    } else if lo < hi {
        (lo, hi)
    } else {
        (-f64::MAX / 2.0, f64::MAX / 2.0)
    }
}

fn extend(b: &mut Option<(f64, f64)>, v: f64) {
    *b = Some(match *b {
        None => (v, v),
        Some((lo, hi)) => (lo.min(v), hi.max(v)),
    });
}

/// The range of a logarithmic axis for values `lo..=hi > 0` (or none): out to whole decades, at
/// least one, so that the ticks (the powers of ten) frame the data.
fn log_range(bounds: Option<(f64, f64)>) -> (f64, f64) {
    let Some((lo, hi)) = bounds else {
        return (1.0, 10.0);
    };
    // A point just on a power of ten stays off the frame.
    let margin = 0.02;
    let mut d0 = (lo.log10() - margin).floor();
    let d1 = (hi.log10() + margin).ceil();
    if d0 >= d1 {
        d0 = d1 - 1.0;
    }
    let (a, b) = (10f64.powf(d0), 10f64.powf(d1));
    if a > 0.0 && b.is_finite() && a < b {
        (a, b)
    } else {
        (f64::MIN_POSITIVE, f64::MAX)
    }
}

fn axis_range(scale: Scale, bounds: Option<(f64, f64)>) -> (f64, f64) {
    match scale {
        Scale::Linear => padded_range(bounds),
        Scale::Log => log_range(bounds),
    }
}

/// Axis ranges from the data that can be shown, the reference lines and the markers.
pub(crate) fn ranges(fig: &Figure) -> ((f64, f64), (f64, f64)) {
    let mut xb = None;
    let mut yb = None;
    let pts = fig.series.iter().flat_map(|s| s.points.iter().copied());
    let marks = fig.markers.iter().map(|m| (m.0, m.1));
    for p in pts.chain(marks).filter(|p| fig.shows(p)) {
        extend(&mut xb, p.0);
        extend(&mut yb, p.1);
    }
    for &y in fig.hlines.iter().filter(|y| y.is_finite() && on_axis(fig.y_scale, **y)) {
        extend(&mut yb, y);
    }
    (axis_range(fig.x_scale, xb), axis_range(fig.y_scale, yb))
}

/// Where `v` lies on an axis of `scale` from `lo` to `hi`, as a fraction (0 at `lo`, 1 at `hi`).
fn fraction(scale: Scale, v: f64, (lo, hi): (f64, f64)) -> f64 {
    match scale {
        Scale::Linear => (v - lo) / (hi - lo),
        Scale::Log => (v / lo).log10() / (hi / lo).log10(),
    }
}

/// The legend corner that covers the fewest data points.
pub(crate) fn legend_corner(fig: &Figure, xr: (f64, f64), yr: (f64, f64)) -> SeriesLabelPosition {
    let (fx, fy) = (0.35, 0.3);
    let corners = [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::LowerLeft, false, false),
    ];
    let count = |right: bool, upper: bool| {
        fig.series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| fig.shows(p))
            .filter(|&&(x, y)| {
                let u = fraction(fig.x_scale, x, xr);
                let v = fraction(fig.y_scale, y, yr);
                let in_x = if right { u > 1.0 - fx } else { u < fx };
                let in_y = if upper { v > 1.0 - fy } else { v < fy };
                in_x && in_y
            })
            .count()
    };
    let mut best = (usize::MAX, SeriesLabelPosition::UpperRight);
    for (pos, right, upper) in corners {
        let c = count(right, upper);
        if c < best.0 {
            best = (c, pos);
        }
    }
    best.1
}

/// Tick label text: plain decimals for ordinary magnitudes, scientific otherwise.
fn tick_label(v: f64, step: f64) -> String {
    if v == 0.0 || v.abs() < step.abs() * 1e-9 {
        return "0".to_string();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.2e}");
        // 1.50e3 -> 1.5e3, 2.00e-4 -> 2e-4
        return match s.split_once('e') {
            Some((m, e)) => {
                let m =
                    if m.contains('.') { m.trim_end_matches('0').trim_end_matches('.') } else { m };
                let m = match m.strip_prefix('-') {
                    Some(rest) => format!("\u{2212}{rest}"),
                    None => m.to_string(),
                };
                format!("{m}e{e}")
            }
            None => s,
        };
    }
    // Enough decimals to tell neighbouring ticks apart.
    let decimals = if step > 0.0 && step.is_finite() {
        (-step.log10().floor()).clamp(0.0, 10.0) as usize + 1
    } else {
        3
    };
    let s = format!("{v:.decimals$}");
    let s =
        if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s };
    match s.strip_prefix('-') {
        Some("0") => "0".to_string(),
        // A typographic minus sign (U+2212), as in printed figures.
        Some(rest) => format!("\u{2212}{rest}"),
        None => s,
    }
}

/// Tick labels of an axis: decimals enough to tell the ticks of a linear axis apart; on a
/// logarithmic axis the ticks are powers of ten, each labelled on its own.
pub(crate) fn tick_formatter(
    scale: Scale,
    (lo, hi): (f64, f64),
    n_ticks: usize,
) -> Box<dyn Fn(&f64) -> String> {
    match scale {
        Scale::Linear => {
            let step = nice_step((hi - lo) / n_ticks as f64);
            Box::new(move |v: &f64| tick_label(*v, step))
        }
        Scale::Log => Box::new(|v: &f64| log_tick_label(*v)),
    }
}

/// A tick of a logarithmic axis: powers of ten below 1 as `1e-3` (one style for the small values
/// a log axis is mostly for: errors, times), 1 to 1000 plain; anything else as on a linear axis.
fn log_tick_label(v: f64) -> String {
    let k = v.log10().round();
    if v > 0.0 && (v.log10() - k).abs() < 1e-9 {
        if (0.0..=3.0).contains(&k) {
            format!("{}", 10f64.powi(k as i32))
        } else {
            format!("1e{}", k as i32)
        }
    } else {
        tick_label(v, v / 10.0)
    }
}

/// 1, 2 or 5 times a power of ten, at least `raw`.
fn nice_step(raw: f64) -> f64 {
    if !raw.is_finite() || raw <= 0.0 {
        return 1.0;
    }
    let p = 10f64.powf(raw.log10().floor());
    let m = raw / p;
    let k = if m <= 1.0 {
        1.0
    } else if m <= 2.0 {
        2.0
    } else if m <= 5.0 {
        5.0
    } else {
        10.0
    };
    k * p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::plot::Series;

    #[test]
    fn ranges_have_margins_and_skip_non_finite() {
        let mut fig = Figure::new("", "", "");
        fig.series.push(Series::line("a", vec![(0.0, 10.0), (f64::NAN, 1e9), (10.0, 20.0)]));
        let ((x0, x1), (y0, y1)) = ranges(&fig);
        assert!((x0 + 0.5).abs() < 1e-12 && (x1 - 10.5).abs() < 1e-12);
        assert!((y0 - 9.5).abs() < 1e-12 && (y1 - 20.5).abs() < 1e-12);
        fig.hlines.push(0.0);
        assert!(ranges(&fig).1 .0 < 0.0, "hline y = 0 is inside the y range");
        assert_eq!(padded_range(None), (0.0, 1.0));
        assert_eq!(padded_range(Some((0.0, 0.0))), (-1.0, 1.0));
        let (a, b) = padded_range(Some((5.0, 5.0)));
        assert!(a < 5.0 && b > 5.0);
        let (a, b) = padded_range(Some((-f64::MAX, f64::MAX)));
        assert!(a.is_finite() && b.is_finite() && a < b);
    }

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick_label(0.5, 0.5), "0.5");
        assert_eq!(tick_label(2.0, 1.0), "2");
        assert_eq!(tick_label(0.25, 0.05), "0.25");
        assert_eq!(tick_label(1.0e-17, 0.1), "0");
        assert_eq!(tick_label(2.0e-4, 1e-4), "2e-4");
        assert_eq!(tick_label(1.5e6, 5e5), "1.5e6");
        assert_eq!(tick_label(-0.2, 0.1), "\u{2212}0.2");
        assert_eq!(tick_label(-3e-7, 1e-7), "\u{2212}3e-7");
    }

    #[test]
    fn log_axes_span_whole_decades_and_skip_non_positive() {
        assert_eq!(log_range(Some((2e-7, 3e-3))), (1e-7, 1e-2));
        // A value on a power of ten is not on the frame; one value gets a decade.
        let (a, b) = log_range(Some((1e-3, 1e-3)));
        assert!(a < 1e-3 && b > 1e-3);
        assert_eq!(log_range(None), (1.0, 10.0));
        let mut fig = Figure::new("", "", "").log_log();
        fig.series.push(Series::line_points(
            "a",
            vec![(0.0, 1.0), (1e-3, 5e-9), (2e-2, -1.0), (0.5, 2e-4)],
        ));
        let ((x0, x1), (y0, y1)) = ranges(&fig);
        assert_eq!((x0, x1), (1e-4, 1.0));
        assert_eq!((y0, y1), (1e-9, 1e-3));
        assert!((fraction(Scale::Log, 1e-2, (1e-4, 1.0)) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn log_tick_labels() {
        assert_eq!(log_tick_label(1e-3 * (1.0 + 1e-12)), "1e-3");
        assert_eq!(log_tick_label(0.1), "1e-1");
        assert_eq!(log_tick_label(1.0), "1");
        assert_eq!(log_tick_label(1000.0), "1000");
        assert_eq!(log_tick_label(1e5), "1e5");
        assert_eq!(log_tick_label(2e-4), "2e-4");
    }
}
