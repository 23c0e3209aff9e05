//! Compiles every model file in `models/` into Rust in `OUT_DIR` (included by `src/lib.rs`).
fn main() {
    if let Err(e) = mechgen_codegen::compile_models("models") {
        // Cargo shows a failing build script's stderr: every diagnostic, located.
        eprintln!("{e}");
        std::process::exit(1);
    }
}
