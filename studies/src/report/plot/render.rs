//! A figure, or figures as panels, rendered in memory: an SVG document (plotters' SVG backend)
//! and PNG file bytes (plotters' bitmap backend into an RGB buffer, encoded with the `png`
//! crate). Nothing here touches the file system; `files.rs` writes what this renders.

use std::io;

use plotters::prelude::*;

use super::draw::draw_panels;
use super::figure::Figure;
use super::font::ensure_font;

/// Size of both pictures, in pixels (SVG user units).
pub const FIGURE_SIZE: (u32, u32) = (900, 600);
/// Height of one panel of a picture with several ([`write_panels`](super::write_panels)).
pub const PANEL_HEIGHT: u32 = 480;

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

/// An error of plotters or of the PNG encoder as the `io::Error` every writer of figures
/// returns.
pub(crate) fn to_io<E: std::fmt::Display>(e: E) -> io::Error {
    io::Error::other(format!("plot: {e}"))
}
