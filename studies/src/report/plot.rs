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
//!
//! The parts, one file each under `plot/`: `figure.rs` (what a figure shows: [`Figure`],
//! [`Series`], [`Scale`]), `axes.rs` (ranges, tick labels, the legend's corner), `draw.rs` (the
//! drawing with plotters, the same for both backends), `font.rs` (the embedded font),
//! `render.rs` (SVG and PNG in memory) and `files.rs` (writing them, and reports, atomically).

mod axes;
mod draw;
mod figure;
mod files;
mod font;
mod render;

pub use figure::{Figure, Scale, Series, SeriesStyle};
pub use files::{write_atomic, write_figure, write_panels};
pub(crate) use font::{ensure_font, FONT_FAMILY};
pub(crate) use render::{encode_png, to_io};
pub use render::{
    render_panels_png, render_panels_svg, render_png, render_svg, FIGURE_SIZE, PANEL_HEIGHT,
};
