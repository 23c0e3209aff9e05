//! The macro's diagnostics as the compiler shows them (`trybuild`): each `tests/ui/*.rs` must
//! fail to compile, with the errors of its reviewed `.stderr`. (What must compile is tested in
//! release builds: `models/tests/it/macro_model.rs`, `examples/macro-crate`.) Refresh
//! the `.stderr` files with `TRYBUILD=overwrite cargo test -p mechgen-macros --test ui`, then
//! review them.

use std::path::Path;

#[test]
fn ui() {
    let t = trybuild::TestCases::new();
    // Only failures: `cargo check` suffices for them, while one test that must pass would make
    // trybuild build (not only check) the macro's dependencies.
    t.compile_fail("tests/ui/fail_*.rs");
}

/// Editing a model file rebuilds the crate that uses it (the expansion includes the file with
/// `include_bytes!`, which `rustc` tracks), and only then: a scratch crate is checked
/// (`cargo check`, whose JSON messages say whether the crate was compiled or found fresh)
/// with the file as written, again unchanged, after an edit that makes the model wrong, and
/// after one that makes it right again.
#[test]
fn editing_the_model_file_rebuilds_the_crate() {
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let dir = tmp.join("macro-rebuild");
    std::fs::create_dir_all(dir.join("src")).unwrap();
    let path = |p: &str| workspace.join(p).display().to_string();
    std::fs::write(
        dir.join("Cargo.toml"),
        format!(
            "[package]\nname = \"macro-rebuild\"\nversion = \"0.0.0\"\nedition = \"2021\"\n\
             publish = false\n\n[dependencies]\nmechgen-macros = {{ path = {:?} }}\n\
             mechgen-runtime = {{ path = {:?} }}\n\n[workspace]\n",
            path("macros"),
            path("runtime")
        ),
    )
    .unwrap();
    // The workspace's versions of every dependency, so that nothing is resolved anew.
    std::fs::copy(workspace.join("Cargo.lock"), dir.join("Cargo.lock")).unwrap();
    std::fs::write(
        dir.join("src/main.rs"),
        "mechgen_macros::model!(\"oscillator.toml\");\n\
         fn main() { println!(\"{}\", oscillator::Params::default().k); }\n",
    )
    .unwrap();
    let model = |force: &str| {
        format!(
            "[model]\nname = \"oscillator\"\n\n[parameters]\nk = 1.5\n\n[coordinates]\nx = \"v\"\n\n\
             [velocities]\nu = [\"v\"]\n\n[dynamics]\nmass = \"diag(1)\"\nforce = [\"{force}\"]\n\n\
             [initial]\nfixed = [\"x\"]\nq = {{ x = 1 }}\nu = {{ v = 0 }}\n"
        )
    };
    let check = || Checked::of(&dir);
    let file = dir.join("oscillator.toml");
    std::fs::write(&file, model("-k * x")).unwrap();
    let first = check();
    assert!(first.success && !first.fresh, "the first check: {first:?}");
    let again = check();
    assert!(again.success && again.fresh, "an unchanged file rebuilt the crate: {again:?}");
    std::fs::write(&file, model("-k * y")).unwrap();
    let wrong = check();
    assert!(!wrong.success, "the edited model file did not rebuild the crate: {wrong:?}");
    assert!(
        wrong.errors.iter().any(|e| e.contains("oscillator.toml:15:") && e.contains("`y`")),
        "{wrong:?}"
    );
    std::fs::write(&file, model("-2 * k * x")).unwrap();
    let right = check();
    assert!(right.success && !right.fresh, "the mended file: {right:?}");
}

/// The flags trybuild (1.0) compiles its test crates with, in its own target folder.
const TRYBUILD_RUSTFLAGS: &str =
    r#"["--cfg", "trybuild", "--verbose", "--diagnostic-width=140", "-A", "dead_code"]"#;

/// What one `cargo check --message-format=json` of the scratch crate said.
#[derive(Debug)]
struct Checked {
    success: bool,
    /// The crate itself was found up to date (not compiled).
    fresh: bool,
    /// The compiler's errors, rendered.
    errors: Vec<String>,
}

impl Checked {
    /// Checks the crate in `dir` in trybuild's target folder, with trybuild's flags: the
    /// macro's own build (syn, the generator, the runtime, nalgebra) is then shared with `ui`'s
    /// instead of made a second time in a folder of its own. Should trybuild's flags change, the
    /// check still works; it only builds its own copy again.
    fn of(dir: &Path) -> Checked {
        let target =
            Path::new(env!("CARGO_TARGET_TMPDIR")).parent().unwrap().join("tests/trybuild");
        let out = std::process::Command::new(env!("CARGO"))
            .args(["check", "--quiet", "--offline", "--message-format=json"])
            .arg(format!("--config=build.rustflags={TRYBUILD_RUSTFLAGS}"))
            .current_dir(dir)
            .env("CARGO_TARGET_DIR", target)
            .env("CARGO_INCREMENTAL", "0")
            .env_remove("RUSTFLAGS")
            .output()
            .unwrap();
        let (mut fresh, mut errors) = (false, Vec::new());
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            let message: serde_json::Value = serde_json::from_str(line).unwrap();
            match message["reason"].as_str() {
                Some("compiler-artifact") if message["target"]["name"] == "macro-rebuild" => {
                    fresh = message["fresh"] == true;
                }
                Some("compiler-message") if message["message"]["level"] == "error" => {
                    errors.push(message["message"]["rendered"].as_str().unwrap().to_string());
                }
                _ => {}
            }
        }
        Checked { success: out.status.success(), fresh, errors }
    }
}
