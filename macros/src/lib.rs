//! mechgen-macros: a model file compiled where it is used.
//!
//! ```ignore
//! mechgen_macros::model!("models/pendulum.toml"); // a path relative to CARGO_MANIFEST_DIR
//! // expands to `pub mod pendulum { ... }`, the module a build script writes for the file
//!
//! mechgen_macros::model! {                         // or the model's text itself
//!     r#"
//!     [model]
//!     name = "oscillator"
//!     ...
//!     "#
//! }
//!
//! mechgen_macros::model!("models/pendulum.toml", module = pendulum_2, piece_ops = 500);
//! ```
//!
//! A literal of one line is a path; one of several lines is the model's text. Options follow
//! it: `module = name` names the module (default: the model's `[model] name`), `piece_ops = N`
//! is [`mechgen_codegen::Config::piece_ops`]. The expansion is
//! what [`mechgen_codegen::generate`] emits for the file, the build script's module token for
//! token, after an `include_bytes!` of the file that makes `rustc` rebuild the using crate when
//! the file changes. Every diagnostic of the file becomes a `compile_error!` on the literal,
//! with its `file:line:col`, caret line and hint (for a model text, the line and column inside
//! the string).
#![forbid(unsafe_code)]

mod expand;

/// The module of one mechgen model file (see the crate documentation).
#[proc_macro]
pub fn model(input: proc_macro::TokenStream) -> proc_macro::TokenStream {
    let manifest_dir = std::env::var_os("CARGO_MANIFEST_DIR").map(std::path::PathBuf::from);
    expand::model(input.into(), manifest_dir.as_deref()).into()
}
