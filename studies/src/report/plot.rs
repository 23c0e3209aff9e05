//! Scientific line/point figures written as SVG and PNG (used by `mechgen paper` and
//! `mechgen work-precision`).
//!
//! A [`Figure`] is drawn once per backend with `plotters`: into an in-memory SVG string and
//! into an in-memory RGB buffer that is encoded as PNG with the `png` crate. Each result is
//! then written to a temporary file in the target directory, synced and renamed over
//! `<stem>.svg` / `<stem>.png`, so a failure never leaves a half-written picture behind.
//! Several figures can share one picture as panels stacked top to bottom ([`write_panels`]).
//!
//! Either axis can be logarithmic ([`Scale::Log`], e.g. error against run time); on such an axis
//! points with a coordinate `<= 0` cannot be shown and are left out (a line joins their
//! neighbours), and the range is widened to whole decades, which are the ticks.
//!
//! Text in the PNG is rasterized with `ab_glyph` from DejaVu Sans, whose bytes are compiled in
//! (the `dejavu` crate embeds the DejaVu 2.37 TTFs), so no system font, fontconfig or font
//! directory is needed at run time. The SVG names the font as `DejaVu Sans, sans-serif`.

use std::io;
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle, RGBColor};

/// Size of both pictures, in pixels (SVG user units).
pub const FIGURE_SIZE: (u32, u32) = (900, 600);
/// Height of one panel of a picture with several ([`write_panels`]).
pub const PANEL_HEIGHT: u32 = 480;

/// Font family under which the embedded DejaVu Sans is registered with plotters. Written as-is
/// into the SVG's `font-family`, hence the CSS fallback.
pub(crate) const FONT_FAMILY: &str = "DejaVu Sans, sans-serif";

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SeriesStyle {
    /// A polyline through the points in order; a non-finite point breaks the line.
    #[default]
    Line,
    /// A filled dot at every point.
    Points,
    /// A polyline with a dot at every point (few points that matter one by one, e.g. the runs
    /// of a work-precision diagram).
    LinePoints,
}

/// How an axis maps values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    #[default]
    Linear,
    /// Base 10; only values `> 0` are shown.
    Log,
}

/// One named data series.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub style: SeriesStyle,
}

impl Series {
    /// A series drawn as a line.
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points, style: SeriesStyle::Line }
    }

    /// A series drawn as dots.
    pub fn points(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points, style: SeriesStyle::Points }
    }

    /// A series drawn as a line with a dot at every point.
    pub fn line_points(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points, style: SeriesStyle::LinePoints }
    }
}

/// A 2-D figure: title, axis labels, series, reference lines and labelled markers.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Figure {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Horizontal reference lines (e.g. y = 0), drawn thin and grey.
    /// They are part of the y range, so they are always visible.
    pub hlines: Vec<f64>,
    /// Labelled markers (e.g. "A" at the initial point), drawn as a dot with text.
    pub markers: Vec<(f64, f64, String)>,
    pub x_scale: Scale,
    pub y_scale: Scale,
}

impl Figure {
    /// An empty figure with the given title and axis labels.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Figure {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Figure::default()
        }
    }

    /// Both axes logarithmic.
    pub fn log_log(mut self) -> Self {
        self.x_scale = Scale::Log;
        self.y_scale = Scale::Log;
        self
    }

    /// The y axis logarithmic.
    pub fn log_y(mut self) -> Self {
        self.y_scale = Scale::Log;
        self
    }

    /// Whether `p` can be shown on the axes: finite, and `> 0` on a logarithmic axis.
    fn shows(&self, p: &(f64, f64)) -> bool {
        finite(p) && on_axis(self.x_scale, p.0) && on_axis(self.y_scale, p.1)
    }
}

/// Whether the finite value `v` can be shown on an axis of `scale`.
fn on_axis(scale: Scale, v: f64) -> bool {
    scale == Scale::Linear || v > 0.0
}

/// Writes the figure as `<stem>.svg` and `<stem>.png` (900×600) into `dir`; each file is written to a
/// temporary file in `dir` and renamed, so a failure never leaves a half-written picture.
pub fn write_figure(fig: &Figure, dir: &Path, stem: &str) -> io::Result<()> {
    write_panels(std::slice::from_ref(fig), dir, stem)
}

/// Writes the figures as panels, top to bottom, of one picture `<stem>.svg` and `<stem>.png`
/// (900 wide, [`PANEL_HEIGHT`] per panel; one figure alone is [`FIGURE_SIZE`]), atomically like
/// [`write_figure`].
pub fn write_panels(figs: &[Figure], dir: &Path, stem: &str) -> io::Result<()> {
    if stem.is_empty() || stem.contains(['/', '\\']) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("figure stem {stem:?} must be a plain, non-empty file name"),
        ));
    }
    // Render both pictures before touching the file system.
    let svg = render_panels_svg(figs)?;
    let png = render_panels_png(figs)?;
    write_atomic(dir, &format!("{stem}.svg"), svg.as_bytes())?;
    write_atomic(dir, &format!("{stem}.png"), &png)?;
    Ok(())
}

/// Picture size for `n` panels.
fn panels_size(n: usize) -> (u32, u32) {
    match n {
        0 | 1 => FIGURE_SIZE,
        n => (FIGURE_SIZE.0, PANEL_HEIGHT.saturating_mul(u32::try_from(n).unwrap_or(u32::MAX))),
    }
}

/// The figure as an SVG document.
pub fn render_svg(fig: &Figure) -> io::Result<String> {
    render_panels_svg(std::slice::from_ref(fig))
}

/// The figures as panels of one SVG document.
pub fn render_panels_svg(figs: &[Figure]) -> io::Result<String> {
    ensure_font()?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, panels_size(figs.len())).into_drawing_area();
        draw_panels(figs, &root).map_err(to_io)?;
        root.present().map_err(to_io)?;
    }
    Ok(svg)
}

/// The figure as PNG file bytes (8-bit RGB).
pub fn render_png(fig: &Figure) -> io::Result<Vec<u8>> {
    render_panels_png(std::slice::from_ref(fig))
}

/// The figures as panels of one PNG picture (file bytes, 8-bit RGB).
pub fn render_panels_png(figs: &[Figure]) -> io::Result<Vec<u8>> {
    ensure_font()?;
    let (w, h) = panels_size(figs.len());
    let mut rgb = vec![255u8; (w as usize) * (h as usize) * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw_panels(figs, &root).map_err(to_io)?;
        root.present().map_err(to_io)?;
    }
    encode_png(&rgb, w, h)
}

/// An 8-bit RGB buffer of `w × h` pixels as PNG file bytes.
pub(crate) fn encode_png(rgb: &[u8], w: u32, h: u32) -> io::Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(to_io)?;
        writer.write_image_data(rgb).map_err(to_io)?;
        writer.finish().map_err(to_io)?;
    }
    Ok(out)
}

pub(crate) fn to_io<E: std::fmt::Display>(e: E) -> io::Error {
    io::Error::other(format!("plot: {e}"))
}

/// Registers the embedded DejaVu Sans (regular and bold) with plotters, once per process.
pub(crate) fn ensure_font() -> io::Result<()> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            register_font(FONT_FAMILY, FontStyle::Normal, dejavu::sans::regular())
                .map_err(|_| "embedded DejaVu Sans is not a valid font".to_string())?;
            register_font(FONT_FAMILY, FontStyle::Bold, dejavu::sans::bold())
                .map_err(|_| "embedded DejaVu Sans Bold is not a valid font".to_string())?;
            Ok(())
        })
        .clone()
        .map_err(io::Error::other)
}

/// Writes `bytes` to `dir/name` by the rule of every file `mechgen` writes
/// ([`mechgen_cli::files`]): a symbolic link is followed, a FIFO or device written directly,
/// anything else through an unguessable temporary file in the same directory that is synced,
/// then renamed (removed on any error, or on SIGINT, SIGTERM, SIGHUP: `dir/name` is left as it
/// was). A directory at `dir/name` is refused ([`mechgen_cli::files::cli_error`]: exit 2).
pub fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> io::Result<()> {
    mechgen_cli::files::write_atomic(&dir.join(name), bytes)
}

// ---------------------------------------------------------------------------------------------
// Drawing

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

fn series_color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn finite(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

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
fn ranges(fig: &Figure) -> ((f64, f64), (f64, f64)) {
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
fn legend_corner(fig: &Figure, xr: (f64, f64), yr: (f64, f64)) -> SeriesLabelPosition {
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

/// The figures one below the other, each in an equal share of `root`.
fn draw_panels<DB: DrawingBackend>(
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

/// Tick labels of an axis: decimals enough to tell the ticks of a linear axis apart; on a
/// logarithmic axis the ticks are powers of ten, each labelled on its own.
fn tick_formatter(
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

// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;
    use std::path::PathBuf;
    use std::sync::atomic::{AtomicU64, Ordering};

    /// A fresh, empty directory under the system temp dir, removed on drop.
    struct TempDir(PathBuf);
    impl TempDir {
        fn new(tag: &str) -> Self {
            static N: AtomicU64 = AtomicU64::new(0);
            let n = N.fetch_add(1, Ordering::Relaxed);
            let p =
                std::env::temp_dir().join(format!("mechgen-plot-{tag}-{}-{n}", std::process::id()));
            let _ = fs::remove_dir_all(&p);
            fs::create_dir_all(&p).unwrap();
            TempDir(p)
        }
    }
    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = fs::remove_dir_all(&self.0);
        }
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    fn sample() -> Figure {
        let n = 400;
        let t = |i: usize| 10.0 * i as f64 / n as f64;
        Figure {
            title: "Reaction of the first line, ρ₁·R₁".into(),
            x_label: "time t, s".into(),
            y_label: "ω, rad/s  (μ₂ = 0.3)".into(),
            series: vec![
                Series::line(
                    "ω₁",
                    (0..=n).map(|i| (t(i), (t(i) * 1.3).sin() * (-0.1 * t(i)).exp())).collect(),
                ),
                Series::points(
                    "ρ₁·R₁",
                    (0..=n).step_by(20).map(|i| (t(i), 0.5 * (t(i) * 0.7).cos())).collect(),
                ),
            ],
            hlines: vec![0.0],
            markers: vec![(0.0, 0.0, "A".into()), (10.0, 0.5 * 7f64.cos(), "B".into())],
            ..Figure::default()
        }
    }

    /// Decodes a PNG: (width, height, RGB bytes).
    fn decode_png(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
        assert_eq!(&bytes[12..16], b"IHDR");
        let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
        let mut reader = png::Decoder::new(io::Cursor::new(bytes)).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (w, h));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        buf.truncate(info.buffer_size());
        (w, h, buf)
    }

    #[test]
    fn writes_svg_and_png_with_text_and_content() {
        let dir = TempDir::new("full");
        let fig = sample();
        write_figure(&fig, &dir.0, "fig1").unwrap();
        assert_eq!(names(&dir.0), ["fig1.png", "fig1.svg"], "no temporary files left");

        let svg = fs::read_to_string(dir.0.join("fig1.svg")).unwrap();
        assert!(svg.starts_with("<svg"));
        assert!(svg.trim_end().ends_with("</svg>"));
        for text in [&fig.title, &fig.x_label, &fig.y_label, "ω₁", "ρ₁·R₁", "A", "B"] {
            assert!(svg.contains(&format!(">\n{text}\n</text>")), "SVG lacks text {text:?}");
        }
        assert!(svg.contains("font-family=\"DejaVu Sans, sans-serif\""));

        let png = fs::read(dir.0.join("fig1.png")).unwrap();
        let (w, h, rgb) = decode_png(&png);
        assert_eq!((w, h), FIGURE_SIZE);
        let px: Vec<[u8; 3]> = rgb.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let non_white = px.iter().filter(|p| **p != [255, 255, 255]).count();
        assert!(non_white > 5_000, "only {non_white} non-background pixels");
        let distinct: std::collections::HashSet<_> = px.iter().collect();
        assert!(distinct.len() > 50, "only {} distinct colours", distinct.len());
        // Both series colours are present.
        for c in [series_color(0), series_color(1)] {
            assert!(px.contains(&[c.0, c.1, c.2]), "series colour {c:?} missing");
        }
        // The title is rendered as text: its band above the plot holds dark anti-aliased pixels.
        let title_band = (0..50usize)
            .flat_map(|y| (0..w as usize).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                let p = px[y * w as usize + x];
                p[0] < 100 && p[1] < 100 && p[2] < 100
            })
            .count();
        assert!(title_band > 300, "title not rendered ({title_band} dark pixels)");
    }

    #[test]
    fn nan_inf_empty_single_and_constant_still_write() {
        let dir = TempDir::new("degenerate");
        let fig = Figure {
            title: "degenerate".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![
                Series::line("empty", vec![]),
                Series::line(
                    "gaps",
                    vec![(0.0, 1.0), (f64::NAN, 2.0), (1.0, f64::INFINITY), (2.0, 1.0), (3.0, 1.0)],
                ),
                Series::points("nan only", vec![(f64::NAN, f64::NAN)]),
            ],
            hlines: vec![f64::NAN, 1.0],
            markers: vec![(f64::INFINITY, 0.0, "Z".into())],
            ..Figure::default()
        };
        write_figure(&fig, &dir.0, "deg").unwrap();
        assert_eq!(names(&dir.0), ["deg.png", "deg.svg"]);
        decode_png(&fs::read(dir.0.join("deg.png")).unwrap());

        // Nothing at all, a single point, a constant series.
        write_figure(&Figure::new("", "", ""), &dir.0, "nothing").unwrap();
        let mut one = Figure::new("one point", "x", "y");
        one.series.push(Series::points("p", vec![(2.0, -3.0)]));
        write_figure(&one, &dir.0, "one").unwrap();
        let mut flat = Figure::new("constant", "x", "y");
        flat.series.push(Series::line("c", vec![(0.0, 0.0), (1.0, 0.0)]));
        flat.series.push(Series::line("d", vec![(5.0, 1e300), (5.0, 1e300)]));
        write_figure(&flat, &dir.0, "flat").unwrap();
        assert_eq!(
            names(&dir.0),
            [
                "deg.png",
                "deg.svg",
                "flat.png",
                "flat.svg",
                "nothing.png",
                "nothing.svg",
                "one.png",
                "one.svg"
            ]
        );
    }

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

    #[test]
    fn log_log_figure_and_panels_write() {
        let dir = TempDir::new("log");
        let mut wp = Figure::new("work-precision", "wall time, s", "error").log_log();
        for (k, name) in ["dopri5", "dop853"].iter().enumerate() {
            let pts =
                (0..6).map(|i| (1e-4 * 2f64.powi(i + k as i32), 10f64.powi(-2 - 2 * i))).collect();
            wp.series.push(Series::line_points(*name, pts));
        }
        write_figure(&wp, &dir.0, "wp").unwrap();
        let svg = fs::read_to_string(dir.0.join("wp.svg")).unwrap();
        // The legend, and decade ticks such as 1e-11 (every other decade over 12 of them).
        assert!(
            svg.contains("dopri5") && svg.contains(">\n1e-11\n</text>"),
            "legend and decade ticks"
        );
        let mut drift = Figure::new("drift", "t", "residual").log_y();
        drift.series.push(Series::line("position", vec![(0.0, 0.0), (1.0, 1e-12), (2.0, 1e-10)]));
        write_panels(&[wp.clone(), drift], &dir.0, "two").unwrap();
        let (w, h, _) = decode_png(&fs::read(dir.0.join("two.png")).unwrap());
        assert_eq!((w, h), (FIGURE_SIZE.0, 2 * PANEL_HEIGHT));
        assert_eq!(names(&dir.0), ["two.png", "two.svg", "wp.png", "wp.svg"]);
    }

    #[test]
    fn failed_write_leaves_no_temporary_file() {
        let dir = TempDir::new("fail");
        // A directory where the picture should go is refused.
        fs::create_dir(dir.0.join("f.svg")).unwrap();
        assert!(write_figure(&sample(), &dir.0, "f").is_err());
        assert_eq!(names(&dir.0), ["f.svg"]);
        assert!(write_figure(&sample(), &dir.0.join("missing"), "f").is_err());
        assert!(write_figure(&sample(), &dir.0, "a/b").is_err());
        assert_eq!(names(&dir.0), ["f.svg"]);
    }

    /// Reports and figures are written by the same rule as the CSV: the old predictable temporary
    /// name `.NAME.tmp-PID-N` let anyone plant a link there, on which `create_new` failed (the
    /// report could not be written); a link at the report's own name was replaced by a file.
    #[cfg(unix)]
    #[test]
    fn reports_follow_links_and_ignore_planted_temporary_names() {
        let dir = TempDir::new("links");
        let elsewhere = dir.0.join("elsewhere.md");
        fs::write(&elsewhere, "old\n").unwrap();
        std::os::unix::fs::symlink(&elsewhere, dir.0.join("REPORT.md")).unwrap();
        let victim = dir.0.join("victim");
        fs::write(&victim, "keep\n").unwrap();
        for n in 0..64 {
            std::os::unix::fs::symlink(
                &victim,
                dir.0.join(format!(".REPORT.md.tmp-{}-{n}", std::process::id())),
            )
            .unwrap();
        }
        write_atomic(&dir.0, "REPORT.md", b"new\n").unwrap();
        assert!(
            fs::symlink_metadata(dir.0.join("REPORT.md")).unwrap().file_type().is_symlink(),
            "the link stays"
        );
        assert_eq!(fs::read_to_string(&elsewhere).unwrap(), "new\n", "its target is written");
        assert_eq!(
            fs::read_to_string(&victim).unwrap(),
            "keep\n",
            "nothing written through a planted link"
        );
        assert_eq!(names(&dir.0).len(), 67, "no temporary file left");
    }

    /// Writes the sample figure for a person to look at when `MECHGEN_PLOT_SAMPLE_DIR` is set.
    #[test]
    fn sample_for_inspection() {
        if let Some(d) = std::env::var_os("MECHGEN_PLOT_SAMPLE_DIR") {
            let d = PathBuf::from(d);
            fs::create_dir_all(&d).unwrap();
            write_figure(&sample(), &d, "sample").unwrap();
        }
    }
}
