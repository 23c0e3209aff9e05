//! Compiles the model files of this folder (large models that only the tests need, such as the
//! 31,000 lines of `coupled_p_form`) into `OUT_DIR` with their registry (`src/lib.rs` includes
//! it), and a few models of `models/` again with every body of more than 16 operations emitted in
//! pieces of about 8 (`Config::piece_ops`) into `OUT_DIR/in_pieces`, for the test that the pieces
//! compute what the whole bodies do (`models/tests/it/pieces.rs`).
#![forbid(unsafe_code)]
use std::path::{Path, PathBuf};

fn main() {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let result = mechgen_codegen::Config::new().compile(here).map(drop).map_err(|e| e.to_string());
    let result = result.and_then(|()| in_pieces(here));
    if let Err(e) = result {
        // Cargo shows a failing build script's stderr: every diagnostic, located.
        eprintln!("{e}");
        std::process::exit(1);
    }
}

fn in_pieces(here: &Path) -> Result<(), String> {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").ok_or("cargo sets OUT_DIR")?);
    // A folder of the source tree without model files, so that only the texts given here are
    // compiled. (Not one this script makes: `compile` has cargo watch the folder, and a folder
    // made during the run is newer than the run, which would run the script again next time.)
    let none = here.join("src");
    let seed = here.join("../models/sphere_skew_lines.toml");
    println!("cargo:rerun-if-changed={}", seed.display());
    let seed = std::fs::read_to_string(&seed).map_err(|e| format!("{}: {e}", seed.display()))?;
    mechgen_codegen::Config::new()
        .out_dir(out.join("in_pieces"))
        .piece_ops(8)
        .model_source("nlink_5", mechgen_codegen::family::n_link_cart(5))
        .model_source("pendulums_3", mechgen_codegen::family::pendulums(3))
        .model_source("loop_chain_3", mechgen_codegen::family::loop_chain(3))
        .model_source("sphere_skew_lines", seed)
        .compile(&none)
        .map(drop)
        .map_err(|e| e.to_string())
}
