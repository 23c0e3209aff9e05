//! Figures written to disk: `<stem>.svg` and `<stem>.png` are rendered first, then each is
//! written by the rule of every file `mechgen` writes (a temporary file in the same directory,
//! synced and renamed), so that a failure never leaves a half-written picture; and
//! [`write_atomic`] for the reports written beside them.

use std::io;
use std::path::Path;

use super::figure::Figure;
use super::render::{render_panels_png, render_panels_svg};

/// Writes the figure as `<stem>.svg` and `<stem>.png` (900×600) into `dir`; each file is written to a
/// temporary file in `dir` and renamed, so a failure never leaves a half-written picture.
pub fn write_figure(fig: &Figure, dir: &Path, stem: &str) -> io::Result<()> {
    write_panels(std::slice::from_ref(fig), dir, stem)
}

/// Writes the figures as panels, top to bottom, of one picture `<stem>.svg` and `<stem>.png`
/// (900 wide, [`PANEL_HEIGHT`](super::PANEL_HEIGHT) per panel; one figure alone is
/// [`FIGURE_SIZE`](super::FIGURE_SIZE)), atomically like [`write_figure`].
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

/// Writes `bytes` to `dir/name` by the rule of every file `mechgen` writes
/// ([`mechgen_driver::files`]): a symbolic link is followed, a FIFO or device written directly,
/// anything else through an unguessable temporary file in the same directory that is synced,
/// then renamed (removed on any error, or on SIGINT, SIGTERM, SIGHUP: `dir/name` is left as it
/// was). A directory at `dir/name` is refused ([`mechgen_driver::files::cli_error`]: exit 2).
pub fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> io::Result<()> {
    mechgen_driver::files::write_atomic(&dir.join(name), bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::plot::draw::series_color;
    use crate::report::plot::{Series, FIGURE_SIZE, PANEL_HEIGHT};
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
