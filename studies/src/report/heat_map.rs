//! Heat maps of a sweep (`mechgen sweep --plot COLUMN`): one cell per grid point, coloured by
//! the column's value on the viridis scale (perceptually uniform, readable in grey and by most
//! colour-blind readers), grey where the case has no value (a failed run, an event that did not
//! happen), with a colour bar. SVG and PNG like every figure ([`super::plot`]), each written
//! atomically.

use super::plot::{ensure_font, to_io, FIGURE_SIZE, FONT_FAMILY};
use mechgen_driver::heat_map::HeatMap;
use mechgen_driver::CliError;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::RGBColor;
use std::io;
use std::path::PathBuf;

/// Viridis at eleven evenly spaced points (matplotlib's table), interpolated linearly between.
const VIRIDIS: [(u8, u8, u8); 11] = [
    (68, 1, 84),
    (72, 35, 116),
    (64, 67, 135),
    (52, 94, 141),
    (41, 120, 142),
    (32, 144, 140),
    (34, 167, 132),
    (68, 190, 112),
    (121, 209, 81),
    (189, 222, 38),
    (253, 231, 37),
];

/// The colour of `s` in `[0, 1]`.
pub fn viridis(s: f64) -> RGBColor {
    let s = s.clamp(0.0, 1.0) * (VIRIDIS.len() - 1) as f64;
    let k = (s.floor() as usize).min(VIRIDIS.len() - 2);
    let f = s - k as f64;
    let mix = |a: u8, b: u8| (f64::from(a) + f * (f64::from(b) - f64::from(a))).round() as u8;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

const NO_VALUE: RGBColor = RGBColor(200, 200, 200);

/// The cell edges of an axis: halfway between neighbouring grid values, the outer ones half a
/// spacing beyond the ends.
fn edges(values: &[f64]) -> Vec<f64> {
    let n = values.len();
    let mut e = Vec::with_capacity(n + 1);
    e.push(values[0] - (values[1] - values[0]) / 2.0);
    e.extend(values.windows(2).map(|w| (w[0] + w[1]) / 2.0));
    e.push(values[n - 1] + (values[n - 1] - values[n - 2]) / 2.0);
    e
}

fn draw<DB: DrawingBackend>(
    map: &HeatMap,
    root: &DrawingArea<DB, Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let family = FontFamily::Name(FONT_FAMILY);
    root.fill(&WHITE)?;
    let (plot_area, bar_area) = root.split_horizontally(FIGURE_SIZE.0 - 150);
    let finite: Vec<f64> = map.values.iter().copied().filter(|v| v.is_finite()).collect();
    let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if finite.is_empty() {
        (0.0, 1.0)
    } else if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, lo + 0.5)
    };
    let scale = |v: f64| (v - lo) / (hi - lo);

    let (xe, ye) = (edges(&map.xs), edges(&map.ys));
    let (x0, x1) = (xe[0].min(xe[xe.len() - 1]), xe[0].max(xe[xe.len() - 1]));
    let (y0, y1) = (ye[0].min(ye[ye.len() - 1]), ye[0].max(ye[ye.len() - 1]));
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(&map.title, FontDesc::new(family, 24.0, FontStyle::Bold))
        .margin(12)
        .x_label_area_size(58)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(map.x.as_str())
        .y_desc(map.y.as_str())
        .axis_desc_style(FontDesc::new(family, 21.0, FontStyle::Normal))
        .label_style(FontDesc::new(family, 17.0, FontStyle::Normal))
        .draw()?;
    let ny = map.ys.len();
    chart.draw_series((0..map.xs.len()).flat_map(|i| {
        let (xe, ye) = (&xe, &ye);
        (0..ny).map(move |j| {
            let v = map.values[i * ny + j];
            let color = if v.is_finite() { viridis(scale(v)) } else { NO_VALUE };
            Rectangle::new([(xe[i], ye[j]), (xe[i + 1], ye[j + 1])], color.filled())
        })
    }))?;

    // The colour bar: the scale from lo (bottom) to hi (top), with the column's name.
    let mut bar = ChartBuilder::on(&bar_area)
        .margin_top(60)
        .margin_bottom(70)
        .margin_right(12)
        .y_label_area_size(70)
        .caption(&map.column, FontDesc::new(family, 17.0, FontStyle::Normal))
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .label_style(FontDesc::new(family, 15.0, FontStyle::Normal))
        .draw()?;
    let steps = 100;
    bar.draw_series((0..steps).map(|k| {
        let (a, b) = (k as f64 / steps as f64, (k + 1) as f64 / steps as f64);
        let color = viridis((a + b) / 2.0);
        Rectangle::new([(0.0, lo + a * (hi - lo)), (1.0, lo + b * (hi - lo))], color.filled())
    }))?;
    Ok(())
}

fn render_svg(map: &HeatMap) -> io::Result<String> {
    ensure_font()?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, FIGURE_SIZE).into_drawing_area();
        draw(map, &root).map_err(to_io)?;
        root.present().map_err(to_io)?;
    }
    Ok(svg)
}

fn render_png(map: &HeatMap) -> io::Result<Vec<u8>> {
    ensure_font()?;
    let (w, h) = FIGURE_SIZE;
    let mut rgb = vec![255u8; (w as usize) * (h as usize) * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(map, &root).map_err(to_io)?;
        root.present().map_err(to_io)?;
    }
    super::plot::encode_png(&rgb, w, h)
}

/// Writes `STEM.svg` and `STEM.png` of the heat map, giving their paths.
pub fn write_heat_map(map: &HeatMap) -> Result<Vec<PathBuf>, CliError> {
    let fail = |e: io::Error| mechgen_driver::files::cli_error("writing the heat map", &e);
    let svg = render_svg(map).map_err(fail)?;
    let png = render_png(map).map_err(fail)?;
    let mut written = Vec::new();
    for (ext, bytes) in [("svg", svg.as_bytes()), ("png", &png[..])] {
        let path = PathBuf::from(format!("{}.{ext}", map.stem.display()));
        mechgen_driver::files::write_atomic(&path, bytes).map_err(fail)?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_and_the_cells() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(2.0), viridis(1.0));
        assert_eq!(edges(&[0.0, 1.0, 3.0]), vec![-0.5, 0.5, 2.0, 4.0]);
        let map = HeatMap {
            x: "a".into(),
            y: "b".into(),
            column: "t_final".into(),
            xs: vec![0.0, 1.0],
            ys: vec![0.0, 1.0, 2.0],
            values: vec![1.0, 2.0, f64::NAN, 4.0, 5.0, 6.0],
            stem: PathBuf::from("unused"),
            title: "test".into(),
        };
        let svg = render_svg(&map).unwrap();
        assert!(svg.contains("t_final") && svg.contains("<rect"));
        assert!(render_png(&map).unwrap().starts_with(b"\x89PNG"));
    }
}
