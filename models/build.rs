//! Compiles every model file in `models/` (this folder, by its absolute path; its `Cargo.toml` is
//! none) into Rust in `OUT_DIR` (included by `src/lib.rs`), and
//! with them the n-link pendulums on a cart made by `mechgen_codegen::family::n_link_cart`: n = 1,
//! 2 and 5 always (the tests use them), 10, 20 and 50 with the feature `nlink-large` (for
//! `mechgen bench nlink_N`), and members of the constraint families (`pendulums`, `loop_chain`,
//! `redundant_pendulum`). Their model files are written to `OUT_DIR` too, never into the
//! repository. (Large models that only the tests need, and models emitted in pieces, are
//! mechgen-test-models'.)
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
    // The constraint families (tests/it/large_models.rs): independent pendulums with a
    // reaction kernel (3) and beyond the fixed-size limit, solved block by block (40), a ladder
    // of closed loops, and one pendulum held by 40 copies of its rod.
    use mechgen_codegen::family::{loop_chain, pendulums, redundant_pendulum};
    config.model_source("pendulums_3", pendulums(3));
    config.model_source("pendulums_40", pendulums(40));
    config.model_source("loop_chain_3", loop_chain(3));
    config.model_source("redundant_pendulum_40", redundant_pendulum(40));
    if std::env::var_os("CARGO_FEATURE_LARGE_MODELS").is_some() {
        // 30: a reaction kernel of 30 one-row blocks (`mechgen bench pendulums_30`).
        for n in [30, 100, 1000] {
            config.model_source(format!("pendulums_{n}"), pendulums(n));
        }
        for n in [10, 100] {
            config.model_source(format!("loop_chain_{n}"), loop_chain(n));
        }
    }
    if let Err(e) = config.compile(env!("CARGO_MANIFEST_DIR")) {
        // Cargo shows a failing build script's stderr: every diagnostic, located.
        eprintln!("{e}");
        std::process::exit(1);
    }
}
