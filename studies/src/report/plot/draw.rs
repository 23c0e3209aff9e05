//! How a [`Figure`] looks, drawn with plotters onto any backend (the SVG and the PNG are the same
//! drawing on two backends, see `render.rs`): the palette, the mesh with its tick labels, the
//! series in their styles, the markers and the legend; several figures as panels, top to bottom.

use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, RGBColor};

use super::axes::{legend_corner, ranges, tick_formatter};
use super::figure::{finite, on_axis, Figure, Scale, SeriesStyle};
use super::font::FONT_FAMILY;

/// Distinct series colours (the "tab10" palette, colour-blind friendlier than pure RGB).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The colour of the `i`-th series (the palette repeats after ten).
pub(crate) fn series_color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// The figures one below the other, each in an equal share of `root`.
pub(crate) fn draw_panels<DB: DrawingBackend>(
    figs: &[Figure],
    root: &DrawingArea<DB, Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    if figs.len() <= 1 {
        return draw(figs.first().unwrap_or(&Figure::default()), root);
    }
    for (fig, area) in figs.iter().zip(root.split_evenly((figs.len(), 1))) {
        draw(fig, &area)?;
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(
    fig: &Figure,
    root: &DrawingArea<DB, Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let family = FontFamily::Name(FONT_FAMILY);
    let title_font = FontDesc::new(family, 26.0, FontStyle::Bold);

    root.fill(&WHITE)?;
    let (xr, yr) = ranges(fig);
    let ((x0, x1), (y0, y1)) = (xr, yr);

    let mut builder = ChartBuilder::on(root);
    builder.margin_top(12).margin_right(30).margin_left(12).margin_bottom(8);
    if !fig.title.is_empty() {
        builder.caption(&fig.title, title_font);
    }
    builder.x_label_area_size(58).y_label_area_size(92);
    // plotters finds the decade ticks of a log axis from ln(end)/ln(10), rounded up, and by
    // repeated multiplication: a range ending exactly on powers of ten can lose its first or last
    // tick to rounding. A hair wider keeps both.
    let log = |(lo, hi): (f64, f64)| (lo * (1.0 - 1e-9)..hi * (1.0 + 1e-9)).log_scale();
    // One coordinate type per combination of scales; the drawing is the same for all.
    match (fig.x_scale, fig.y_scale) {
        (Scale::Linear, Scale::Linear) => {
            draw_chart(fig, builder.build_cartesian_2d(x0..x1, y0..y1)?, xr, yr)
        }
        (Scale::Log, Scale::Linear) => {
            draw_chart(fig, builder.build_cartesian_2d(log(xr), y0..y1)?, xr, yr)
        }
        (Scale::Linear, Scale::Log) => {
            draw_chart(fig, builder.build_cartesian_2d(x0..x1, log(yr))?, xr, yr)
        }
        (Scale::Log, Scale::Log) => {
            draw_chart(fig, builder.build_cartesian_2d(log(xr), log(yr))?, xr, yr)
        }
    }
}

/// The mesh, the reference lines, the series, the markers and the legend of `fig` on `chart`,
/// whose axes span `xr` and `yr`.
fn draw_chart<'a, DB, X, Y>(
    fig: &Figure,
    mut chart: ChartContext<'a, DB, Cartesian2d<X, Y>>,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let family = FontFamily::Name(FONT_FAMILY);
    let axis_font = FontDesc::new(family, 21.0, FontStyle::Normal);
    let tick_font = FontDesc::new(family, 17.0, FontStyle::Normal).color(&BLACK);
    let legend_font = FontDesc::new(family, 18.0, FontStyle::Normal);
    let marker_font = FontDesc::new(family, 19.0, FontStyle::Normal).color(&BLACK);

    let n_ticks = 8usize;
    let x_fmt = tick_formatter(fig.x_scale, (x0, x1), n_ticks);
    let y_fmt = tick_formatter(fig.y_scale, (y0, y1), n_ticks);

    chart
        .configure_mesh()
        .x_labels(n_ticks)
        .y_labels(n_ticks)
        .x_desc(fig.x_label.as_str())
        .y_desc(fig.y_label.as_str())
        .axis_desc_style(axis_font)
        .label_style(tick_font)
        .x_label_formatter(x_fmt.as_ref())
        .y_label_formatter(y_fmt.as_ref())
        .bold_line_style(RGBColor(200, 200, 200).mix(0.6))
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK.stroke_width(1))
        .set_all_tick_mark_size(6)
        .draw()?;

    // Reference lines under the data.
    let grey = RGBColor(110, 110, 110);
    for &y in fig.hlines.iter().filter(|y| y.is_finite() && on_axis(fig.y_scale, **y)) {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(x0, y), (x1, y)],
            grey.stroke_width(1),
        )))?;
    }

    for (i, s) in fig.series.iter().enumerate() {
        let color = series_color(i);
        match s.style {
            SeriesStyle::Line | SeriesStyle::LinePoints => {
                // Runs of consecutive finite points; a NaN/inf point breaks the line, a point a
                // logarithmic axis cannot show is left out.
                let shown: Vec<(f64, f64)> =
                    s.points.iter().copied().filter(|p| !finite(p) || fig.shows(p)).collect();
                let runs: Vec<Vec<(f64, f64)>> = shown
                    .split(|p| !finite(p))
                    .filter(|r| !r.is_empty())
                    .map(|r| r.to_vec())
                    .collect();
                let dots = s.style == SeriesStyle::LinePoints;
                if dots {
                    chart.draw_series(
                        shown
                            .iter()
                            .copied()
                            .filter(finite)
                            .map(move |p| Circle::new(p, 4, color.filled())),
                    )?;
                }
                // An isolated finite point (a run of one) would be invisible as a path: dot it.
                let (singles, runs): (Vec<_>, Vec<_>) =
                    runs.into_iter().partition(|r| r.len() == 1);
                chart.draw_series(
                    singles.into_iter().map(move |r| Circle::new(r[0], 2, color.filled())),
                )?;
                let style = color.stroke_width(2);
                chart
                    .draw_series(runs.into_iter().map(move |r| PathElement::new(r, style)))?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| {
                        // A radius-0 dot is a pixel under the line: the same legend for both styles.
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(0, 0), (24, 0)], color.stroke_width(3))
                            + Circle::new((12, 0), if dots { 4 } else { 0 }, color.filled())
                    });
            }
            SeriesStyle::Points => {
                let style = color.filled();
                chart
                    .draw_series(
                        s.points
                            .iter()
                            .copied()
                            .filter(|p| fig.shows(p))
                            .map(move |p| Circle::new(p, 3, style)),
                    )?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| Circle::new((x + 12, y), 4, color.filled()));
            }
        }
    }

    for (x, y, label) in fig.markers.iter().filter(|m| fig.shows(&(m.0, m.1))) {
        let text = marker_font.clone();
        chart.draw_series(std::iter::once(
            EmptyElement::at((*x, *y))
                + Circle::new((0, 0), 5, BLACK.filled())
                + Circle::new((0, 0), 5, WHITE.stroke_width(1))
                + Text::new(label.clone(), (8, -22), text),
        ))?;
    }

    if fig.series.len() > 1 {
        chart
            .configure_series_labels()
            .position(legend_corner(fig, (x0, x1), (y0, y1)))
            .label_font(legend_font)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .margin(12)
            .legend_area_size(34)
            .draw()?;
    }
    Ok(())
}
