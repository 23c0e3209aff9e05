//! What `model!` costs on an incremental rebuild, against the build script. A proc-macro runs
//! the generator every time the crate that uses it is compiled; a build script only when a model
//! file changed.
//!
//! For each model (the sphere on two skew lines, the 20-link pendulum on a cart) it makes scratch
//! crates that differ only in the front end, with the same `main` (a 0.01 s run of the model, so
//! that its code is compiled) and no `[profile]` of their own, as a user's crate:
//! - `model!("model.toml")`;
//! - the same, with `[profile.release.build-override] opt-level = 3`: cargo compiles
//!   proc-macros and build scripts, and the generator in them, without optimization unless told;
//! - `build.rs` (`compile_models`) and `include!` of the module it writes.
//!
//! All build in one target directory (`target/rebuild-cost/`). Each crate is built once, then
//! `RUNS` times (default 5, in turn): `src/main.rs` touched, `cargo build --release` timed. It
//! prints the medians, and the generator's time in this (optimized) process for comparison.
//!
//! ```text
//! cargo run --release -p mechgen-macros --example rebuild_cost [-- RUNS]
//! ```
#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Instant, SystemTime};

/// One way of compiling a model into a crate.
#[derive(Clone, Copy)]
enum FrontEnd {
    Macro,
    MacroOptimized,
    BuildScript,
}

impl FrontEnd {
    const ALL: [FrontEnd; 3] = [FrontEnd::Macro, FrontEnd::MacroOptimized, FrontEnd::BuildScript];

    fn label(self) -> &'static str {
        match self {
            FrontEnd::Macro => "`model!`",
            FrontEnd::MacroOptimized => "`model!`, generator optimized",
            FrontEnd::BuildScript => "build script",
        }
    }

    fn dir_name(self) -> &'static str {
        match self {
            FrontEnd::Macro => "macro",
            FrontEnd::MacroOptimized => "macro-opt",
            FrontEnd::BuildScript => "build-script",
        }
    }
}

fn main() {
    let runs: usize = match std::env::args().nth(1).map(|a| a.parse()) {
        None => 5,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => {
            eprintln!("error: the argument is the number of timed builds per crate (at least 1)");
            std::process::exit(2);
        }
    };
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf();
    let root = workspace.join("target/rebuild-cost");
    let sphere = std::fs::read_to_string(workspace.join("models/sphere_skew_lines.toml"))
        .expect("models/sphere_skew_lines.toml");
    let models =
        [("sphere_skew_lines", sphere), ("nlink_20", mechgen_codegen::family::n_link_cart(20))];

    println!(
        "Incremental rebuild (`touch src/main.rs`, `cargo build --release`), {runs} runs each:"
    );
    println!("median (min–max) in seconds.\n");
    println!(
        "| model | generator, optimized | {} |",
        FrontEnd::ALL.map(FrontEnd::label).join(" | ")
    );
    println!("| --- | --- |{}", " --- |".repeat(FrontEnd::ALL.len()));
    for (stem, text) in &models {
        let start = Instant::now();
        let generated = mechgen_codegen::generate(stem, text).expect("the model compiles");
        let generator = start.elapsed().as_secs_f64();
        let crates: Vec<PathBuf> = FrontEnd::ALL
            .iter()
            .map(|&front| scratch_crate(&root, &workspace, front, stem, &generated.name, text))
            .collect();
        // Dependencies and the first build of each crate, not timed.
        for dir in &crates {
            build(dir, &root);
        }
        let mut times = vec![Vec::new(); crates.len()];
        for _ in 0..runs {
            for (dir, times) in crates.iter().zip(&mut times) {
                let main = std::fs::File::options().write(true).open(dir.join("src/main.rs"));
                main.and_then(|f| f.set_modified(SystemTime::now())).expect("touch src/main.rs");
                times.push(build(dir, &root));
            }
        }
        let cells: Vec<String> = times.iter_mut().map(|t| summary(t)).collect();
        println!("| `{stem}` | {:.3} | {} |", generator, cells.join(" | "));
    }
}

/// Writes the crate of `front` for the model `name` (from `text`), and returns its directory.
fn scratch_crate(
    root: &Path,
    workspace: &Path,
    front: FrontEnd,
    stem: &str,
    name: &str,
    text: &str,
) -> PathBuf {
    let dir = root.join(format!("{stem}-{}", front.dir_name()));
    std::fs::create_dir_all(dir.join("src")).unwrap();
    let path = |p: &str| format!("{:?}", workspace.join(p).display().to_string());
    let mut manifest = format!(
        "[package]\nname = \"rebuild-cost-{stem}-{}\"\nversion = \"0.0.0\"\nedition = \"2021\"\n\
         publish = false\n\n[dependencies]\nmechgen-runtime = {{ path = {} }}\n",
        front.dir_name(),
        path("runtime")
    );
    let module = match front {
        FrontEnd::Macro | FrontEnd::MacroOptimized => {
            manifest += &format!("mechgen-macros = {{ path = {} }}\n", path("macros"));
            "mechgen_macros::model!(\"model.toml\");".to_string()
        }
        FrontEnd::BuildScript => {
            manifest += &format!(
                "\n[build-dependencies]\nmechgen-codegen = {{ path = {} }}\n",
                path("codegen")
            );
            std::fs::create_dir_all(dir.join("models")).unwrap();
            std::fs::write(
                dir.join("build.rs"),
                "fn main() {\n    if let Err(e) = mechgen_codegen::compile_models(\"models\") {\n        \
                 eprintln!(\"{e}\");\n        std::process::exit(1);\n    }\n}\n",
            )
            .unwrap();
            format!("include!(concat!(env!(\"OUT_DIR\"), \"/{name}.rs\"));")
        }
    };
    if let FrontEnd::MacroOptimized = front {
        manifest += "\n[profile.release.build-override]\nopt-level = 3\n";
    }
    manifest += "\n[workspace]\n";
    let model_file = match front {
        FrontEnd::BuildScript => dir.join("models/model.toml"),
        _ => dir.join("model.toml"),
    };
    write_if_changed(&model_file, text);
    write_if_changed(&dir.join("Cargo.toml"), &manifest);
    // The workspace's versions of every dependency, so that nothing is resolved anew.
    let lock = std::fs::read_to_string(workspace.join("Cargo.lock")).unwrap();
    write_if_changed(&dir.join("Cargo.lock"), &lock);
    let main = format!(
        "use mechgen_runtime::{{simulate, Control, Model, SimOptions}};\n\n{module}\n\n\
         fn main() {{\n    let model = {name}::Model::default();\n    \
         let options = SimOptions {{ mode: model.info().default_mode, t_end: 0.01, ..SimOptions::default() }};\n    \
         if simulate(&model, &options, |_, _, _, _| Control::Continue).is_err() {{\n        \
         std::process::exit(1);\n    }}\n}}\n"
    );
    write_if_changed(&dir.join("src/main.rs"), &main);
    dir
}

/// [`mechgen_codegen::write_if_changed`]: a file that is already right keeps its mtime, so that a
/// second run of this program starts from built crates.
fn write_if_changed(path: &Path, content: &str) {
    mechgen_codegen::write_if_changed(path, content).expect("a scratch crate's file");
}

/// `cargo build --release` of the crate in `dir`, in the shared target directory; its seconds.
fn build(dir: &Path, root: &Path) -> f64 {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let start = Instant::now();
    let out = Command::new(cargo)
        .args(["build", "--release", "--quiet", "--offline"])
        .current_dir(dir)
        .env("CARGO_TARGET_DIR", root.join("target"))
        .output()
        .expect("cargo runs");
    let seconds = start.elapsed().as_secs_f64();
    if !out.status.success() {
        eprintln!("error: building {}:\n{}", dir.display(), String::from_utf8_lossy(&out.stderr));
        std::process::exit(1);
    }
    seconds
}

/// `median (min–max)` of `times`.
fn summary(times: &mut [f64]) -> String {
    times.sort_by(f64::total_cmp);
    let n = times.len();
    let median = if n % 2 == 1 { times[n / 2] } else { (times[n / 2 - 1] + times[n / 2]) / 2.0 };
    format!("{median:.2} ({:.2}–{:.2})", times[0], times[n - 1])
}
