//! Compiles every model file in `models/` (this folder, by its absolute path; its `Cargo.toml` is
//! none) into Rust in `OUT_DIR` (included by `src/lib.rs`), and
//! with them the n-link pendulums on a cart made by `mechgen_codegen::family::n_link_cart`: n = 1,
//! 2 and 5 always (the tests use them), 10, 20 and 50 with the feature `nlink-large` (for
//! `mechgen bench nlink_N`). Their model files are written to `OUT_DIR` too, never into the
//! repository.
#![forbid(unsafe_code)]
fn main() {
    let mut sizes = vec![1, 2, 5];
    if std::env::var_os("CARGO_FEATURE_NLINK_LARGE").is_some() {
        sizes.extend([10, 20, 50]);
    }
    let mut config = mechgen_codegen::Config::new();
    for n in sizes {
        config.model_source(format!("nlink_{n}"), mechgen_codegen::family::n_link_cart(n));
    }
    if let Err(e) = config.compile(env!("CARGO_MANIFEST_DIR")) {
        // Cargo shows a failing build script's stderr: every diagnostic, located.
        eprintln!("{e}");
        std::process::exit(1);
    }
}
