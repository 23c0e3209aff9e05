//! Scientific line/point figures written as SVG and PNG (used by `mechgen paper`).
//!
//! A [`Figure`] is drawn once per backend with `plotters`: into an in-memory SVG string and
//! into an in-memory RGB buffer that is encoded as PNG with the `png` crate. Each result is
//! then written to a temporary file in the target directory, synced and renamed over
//! `<stem>.svg` / `<stem>.png`, so a failure never leaves a half-written picture behind.
//!
//! Text in the PNG is rasterized with `ab_glyph` from DejaVu Sans, whose bytes are compiled in
//! (the `dejavu` crate embeds the DejaVu 2.37 TTFs), so no system font, fontconfig or font
//! directory is needed at run time. The SVG names the font as `DejaVu Sans, sans-serif`.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle, RGBColor};

/// Size of both pictures, in pixels (SVG user units).
pub const FIGURE_SIZE: (u32, u32) = (900, 600);

/// Font family under which the embedded DejaVu Sans is registered with plotters. Written as-is
/// into the SVG's `font-family`, hence the CSS fallback.
const FONT_FAMILY: &str = "DejaVu Sans, sans-serif";

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SeriesStyle {
    /// A polyline through the points in order; a non-finite point breaks the line.
    #[default]
    Line,
    /// A filled dot at every point.
    Points,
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
        Series {
            name: name.into(),
            points,
            style: SeriesStyle::Line,
        }
    }

    /// A series drawn as dots.
    pub fn points(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            name: name.into(),
            points,
            style: SeriesStyle::Points,
        }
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
}

/// Writes the figure as `<stem>.svg` and `<stem>.png` (900×600) into `dir`; each file is written to a
/// temporary file in `dir` and renamed, so a failure never leaves a half-written picture.
pub fn write_figure(fig: &Figure, dir: &Path, stem: &str) -> io::Result<()> {
    if stem.is_empty() || stem.contains(['/', '\\']) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("figure stem {stem:?} must be a plain, non-empty file name"),
        ));
    }
    // Render both pictures before touching the file system.
    let svg = render_svg(fig)?;
    let png = render_png(fig)?;
    write_atomic(dir, &format!("{stem}.svg"), svg.as_bytes())?;
    write_atomic(dir, &format!("{stem}.png"), &png)?;
    Ok(())
}

/// The figure as an SVG document.
pub fn render_svg(fig: &Figure) -> io::Result<String> {
    ensure_font()?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, FIGURE_SIZE).into_drawing_area();
        draw(fig, &root).map_err(to_io)?;
        root.present().map_err(to_io)?;
    }
    Ok(svg)
}

/// The figure as PNG file bytes (8-bit RGB).
pub fn render_png(fig: &Figure) -> io::Result<Vec<u8>> {
    ensure_font()?;
    let (w, h) = FIGURE_SIZE;
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, FIGURE_SIZE).into_drawing_area();
        draw(fig, &root).map_err(to_io)?;
        root.present().map_err(to_io)?;
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(to_io)?;
        writer.write_image_data(&rgb).map_err(to_io)?;
        writer.finish().map_err(to_io)?;
    }
    Ok(out)
}

fn to_io<E: std::fmt::Display>(e: E) -> io::Error {
    io::Error::other(format!("plot: {e}"))
}

/// Registers the embedded DejaVu Sans (regular and bold) with plotters, once per process.
fn ensure_font() -> io::Result<()> {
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

/// Writes `bytes` to `dir/name` through a temporary file in `dir` that is synced, then renamed.
/// On any error the temporary file is removed and `dir/name` is left as it was.
pub fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> io::Result<()> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = dir.join(format!(".{name}.tmp-{}-{n}", std::process::id()));
    let target = dir.join(name);

    struct Cleanup(Option<PathBuf>);
    impl Drop for Cleanup {
        fn drop(&mut self) {
            if let Some(p) = self.0.take() {
                let _ = fs::remove_file(p);
            }
        }
    }

    let mut file = fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)?;
    let mut guard = Cleanup(Some(tmp.clone()));
    file.write_all(bytes)?;
    file.sync_all()?;
    drop(file);
    fs::rename(&tmp, &target)?;
    guard.0 = None;
    Ok(())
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

/// Axis ranges from the finite data, the reference lines and the markers.
fn ranges(fig: &Figure) -> ((f64, f64), (f64, f64)) {
    let mut xb = None;
    let mut yb = None;
    let pts = fig.series.iter().flat_map(|s| s.points.iter().copied());
    let marks = fig.markers.iter().map(|m| (m.0, m.1));
    for p in pts.chain(marks).filter(finite) {
        extend(&mut xb, p.0);
        extend(&mut yb, p.1);
    }
    for &y in fig.hlines.iter().filter(|y| y.is_finite()) {
        extend(&mut yb, y);
    }
    (padded_range(xb), padded_range(yb))
}

/// The legend corner that covers the fewest data points.
fn legend_corner(fig: &Figure, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> SeriesLabelPosition {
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
            .filter(|p| finite(p))
            .filter(|&&(x, y)| {
                let u = (x - x0) / (x1 - x0);
                let v = (y - y0) / (y1 - y0);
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
                let m = if m.contains('.') {
                    m.trim_end_matches('0').trim_end_matches('.')
                } else {
                    m
                };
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
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    match s.strip_prefix('-') {
        Some("0") => "0".to_string(),
        // A typographic minus sign (U+2212), as in printed figures.
        Some(rest) => format!("\u{2212}{rest}"),
        None => s,
    }
}

fn draw<DB: DrawingBackend>(
    fig: &Figure,
    root: &DrawingArea<DB, Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let family = FontFamily::Name(FONT_FAMILY);
    let title_font = FontDesc::new(family, 26.0, FontStyle::Bold);
    let axis_font = FontDesc::new(family, 21.0, FontStyle::Normal);
    let tick_font = FontDesc::new(family, 17.0, FontStyle::Normal).color(&BLACK);
    let legend_font = FontDesc::new(family, 18.0, FontStyle::Normal);
    let marker_font = FontDesc::new(family, 19.0, FontStyle::Normal).color(&BLACK);

    root.fill(&WHITE)?;
    let ((x0, x1), (y0, y1)) = ranges(fig);

    let mut builder = ChartBuilder::on(root);
    builder
        .margin_top(12)
        .margin_right(30)
        .margin_left(12)
        .margin_bottom(8);
    if !fig.title.is_empty() {
        builder.caption(&fig.title, title_font);
    }
    let mut chart = builder
        .x_label_area_size(58)
        .y_label_area_size(92)
        .build_cartesian_2d(x0..x1, y0..y1)?;

    // Tick spacing estimates (for the number of decimals in tick labels).
    let n_ticks = 8usize;
    let x_step = nice_step((x1 - x0) / n_ticks as f64);
    let y_step = nice_step((y1 - y0) / n_ticks as f64);
    let x_fmt = move |v: &f64| tick_label(*v, x_step);
    let y_fmt = move |v: &f64| tick_label(*v, y_step);

    chart
        .configure_mesh()
        .x_labels(n_ticks)
        .y_labels(n_ticks)
        .x_desc(fig.x_label.as_str())
        .y_desc(fig.y_label.as_str())
        .axis_desc_style(axis_font)
        .label_style(tick_font)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .bold_line_style(RGBColor(200, 200, 200).mix(0.6))
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK.stroke_width(1))
        .set_all_tick_mark_size(6)
        .draw()?;

    // Reference lines under the data.
    let grey = RGBColor(110, 110, 110);
    for &y in fig.hlines.iter().filter(|y| y.is_finite()) {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(x0, y), (x1, y)],
            grey.stroke_width(1),
        )))?;
    }

    for (i, s) in fig.series.iter().enumerate() {
        let color = series_color(i);
        match s.style {
            SeriesStyle::Line => {
                // Runs of consecutive finite points; a NaN/inf point breaks the line.
                let runs: Vec<Vec<(f64, f64)>> = s
                    .points
                    .split(|p| !finite(p))
                    .filter(|r| !r.is_empty())
                    .map(|r| r.to_vec())
                    .collect();
                // An isolated finite point (a run of one) would be invisible as a path: dot it.
                let (singles, runs): (Vec<_>, Vec<_>) =
                    runs.into_iter().partition(|r| r.len() == 1);
                chart.draw_series(
                    singles
                        .into_iter()
                        .map(move |r| Circle::new(r[0], 2, color.filled())),
                )?;
                let style = color.stroke_width(2);
                chart
                    .draw_series(runs.into_iter().map(move |r| PathElement::new(r, style)))?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
                    });
            }
            SeriesStyle::Points => {
                let style = color.filled();
                chart
                    .draw_series(
                        s.points
                            .iter()
                            .copied()
                            .filter(finite)
                            .map(move |p| Circle::new(p, 3, style)),
                    )?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| Circle::new((x + 12, y), 4, color.filled()));
            }
        }
    }

    for (x, y, label) in fig
        .markers
        .iter()
        .filter(|m| m.0.is_finite() && m.1.is_finite())
    {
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
                    (0..=n)
                        .map(|i| (t(i), (t(i) * 1.3).sin() * (-0.1 * t(i)).exp()))
                        .collect(),
                ),
                Series::points(
                    "ρ₁·R₁",
                    (0..=n)
                        .step_by(20)
                        .map(|i| (t(i), 0.5 * (t(i) * 0.7).cos()))
                        .collect(),
                ),
            ],
            hlines: vec![0.0],
            markers: vec![(0.0, 0.0, "A".into()), (10.0, 0.5 * 7f64.cos(), "B".into())],
        }
    }

    /// Decodes a PNG: (width, height, RGB bytes).
    fn decode_png(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
        assert_eq!(&bytes[12..16], b"IHDR");
        let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
        let mut reader = png::Decoder::new(io::Cursor::new(bytes))
            .read_info()
            .unwrap();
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
        assert_eq!(
            names(&dir.0),
            ["fig1.png", "fig1.svg"],
            "no temporary files left"
        );

        let svg = fs::read_to_string(dir.0.join("fig1.svg")).unwrap();
        assert!(svg.starts_with("<svg"));
        assert!(svg.trim_end().ends_with("</svg>"));
        for text in [
            &fig.title,
            &fig.x_label,
            &fig.y_label,
            "ω₁",
            "ρ₁·R₁",
            "A",
            "B",
        ] {
            assert!(
                svg.contains(&format!(">\n{text}\n</text>")),
                "SVG lacks text {text:?}"
            );
        }
        assert!(svg.contains("font-family=\"DejaVu Sans, sans-serif\""));

        let png = fs::read(dir.0.join("fig1.png")).unwrap();
        let (w, h, rgb) = decode_png(&png);
        assert_eq!((w, h), FIGURE_SIZE);
        let px: Vec<[u8; 3]> = rgb.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let non_white = px.iter().filter(|p| **p != [255, 255, 255]).count();
        assert!(non_white > 5_000, "only {non_white} non-background pixels");
        let distinct: std::collections::HashSet<_> = px.iter().collect();
        assert!(
            distinct.len() > 50,
            "only {} distinct colours",
            distinct.len()
        );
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
        assert!(
            title_band > 300,
            "title not rendered ({title_band} dark pixels)"
        );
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
                    vec![
                        (0.0, 1.0),
                        (f64::NAN, 2.0),
                        (1.0, f64::INFINITY),
                        (2.0, 1.0),
                        (3.0, 1.0),
                    ],
                ),
                Series::points("nan only", vec![(f64::NAN, f64::NAN)]),
            ],
            hlines: vec![f64::NAN, 1.0],
            markers: vec![(f64::INFINITY, 0.0, "Z".into())],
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
        flat.series
            .push(Series::line("c", vec![(0.0, 0.0), (1.0, 0.0)]));
        flat.series
            .push(Series::line("d", vec![(5.0, 1e300), (5.0, 1e300)]));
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
        fig.series.push(Series::line(
            "a",
            vec![(0.0, 10.0), (f64::NAN, 1e9), (10.0, 20.0)],
        ));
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
    fn failed_write_leaves_no_temporary_file() {
        let dir = TempDir::new("fail");
        // A directory where the picture should go makes the rename fail.
        fs::create_dir(dir.0.join("f.svg")).unwrap();
        assert!(write_figure(&sample(), &dir.0, "f").is_err());
        assert_eq!(names(&dir.0), ["f.svg"]);
        assert!(write_figure(&sample(), &dir.0.join("missing"), "f").is_err());
        assert!(write_figure(&sample(), &dir.0, "a/b").is_err());
        assert_eq!(names(&dir.0), ["f.svg"]);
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
