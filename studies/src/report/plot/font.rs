//! The one font of every figure: DejaVu Sans, compiled in (the `dejavu` crate embeds its TTFs)
//! and registered with plotters under [`FONT_FAMILY`], so that the PNG's text needs no system
//! font, fontconfig or font directory at run time.

use std::io;
use std::sync::OnceLock;

use plotters::style::{register_font, FontStyle};

/// Font family under which the embedded DejaVu Sans is registered with plotters. Written as-is
/// into the SVG's `font-family`, hence the CSS fallback.
pub(crate) const FONT_FAMILY: &str = "DejaVu Sans, sans-serif";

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
