//! Compiles every model file in `models/` into Rust in `OUT_DIR`; `src/main.rs` includes it.
#![forbid(unsafe_code)]
fn main() {
    // `Config` also takes model texts made by a program (`model_source`) and another output
    // directory (`out_dir`); `mechgen_codegen::compile_models("models")` is the same as this.
    let config = mechgen_codegen::Config::new();
    if let Err(e) = config.compile("models") {
        // Every error of every model file, as `file:line:col` with the line and a caret.
        eprintln!("{e}");
        std::process::exit(1);
    }
}
