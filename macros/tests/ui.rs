//! The macro's diagnostics as the compiler shows them (`trybuild`): each `tests/ui/*.rs` that
//! must fail, against its reviewed `.stderr`, and the ones that must compile and run. Refresh
//! the `.stderr` files with `TRYBUILD=overwrite cargo test -p mechgen-macros --test ui`, then
//! review them.

#[test]
fn ui() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/fail_*.rs");
    t.pass("tests/ui/pass_*.rs");
}

/// Editing a model file rebuilds the crate that uses it (the expansion includes the file with
/// `include_bytes!`, which `rustc` tracks): a scratch crate prints a parameter's default, the
/// file changes, `cargo build` again, and the new default is printed. It builds in trybuild's
/// target directory (cargo's lock keeps the two builds apart), so that the dependencies are
/// built once.
#[test]
fn editing_the_model_file_rebuilds_the_crate() {
    let target = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).parent().unwrap().to_path_buf();
    let workspace = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("macro-rebuild");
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
    let model = |k: f64| {
        format!(
            "[model]\nname = \"oscillator\"\n\n[parameters]\nk = {k:?}\n\n[coordinates]\nx = \"v\"\n\n\
             [velocities]\nu = [\"v\"]\n\n[dynamics]\nmass = \"diag(1)\"\nforce = [\"-k * x\"]\n\n\
             [initial]\nfixed = [\"x\"]\nq = {{ x = 1 }}\nu = {{ v = 0 }}\n"
        )
    };
    let run = || {
        let out = std::process::Command::new(env!("CARGO"))
            .args(["run", "--quiet", "--offline"])
            .current_dir(&dir)
            .env("CARGO_TARGET_DIR", target.join("tests/trybuild"))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "the scratch crate: {stderr}");
        String::from_utf8(out.stdout).unwrap().trim().to_string()
    };
    std::fs::write(dir.join("oscillator.toml"), model(1.5)).unwrap();
    assert_eq!(run(), "1.5");
    std::fs::write(dir.join("oscillator.toml"), model(2.5)).unwrap();
    assert_eq!(run(), "2.5", "the edited model file did not rebuild the crate");
}
