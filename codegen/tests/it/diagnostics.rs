//! Bad model files get located errors (file:line:col, caret, hint), all of them together.

fn errors(source: &str) -> String {
    match mechgen_codegen::generate("bad.toml", source) {
        Ok(_) => panic!("expected errors"),
        Err(e) => e.to_string(),
    }
}

const GOOD_HEAD: &str = r#"[model]
name = "m"

[parameters]
k = 2.0

[coordinates]
x = "v"

[velocities]
u = ["v"]

[dynamics]
mass = "diag(1.0)"
"#;

#[test]
fn several_errors_are_reported_together_with_locations_and_hints() {
    let src = format!(
        "{GOOD_HEAD}force = [\"-k * xx + v ^ 2\"]\n\n[[constraints]]\nname = \"c\"\nvelocity = \"x - 1\"\n\n[modes]\nall = [\"c\", \"d\"]\n"
    );
    let text = errors(&src);
    assert!(text.contains("error: unknown name `xx`\n  --> bad.toml:15:16"), "{text}");
    assert!(text.contains("hint: did you mean `x`?"), "{text}");
    assert!(text.contains("`^` is not a power"), "{text}");
    assert!(text.contains("hint: write `base.powi(n)`"), "{text}");
    assert!(text.contains("does not depend on any velocity"), "{text}");
    assert!(text.contains("mode `all` names an unknown constraint `d`"), "{text}");
    assert!(text.contains("4 errors in bad.toml"), "{text}");
    // The caret sits under the offending text.
    assert!(text.contains("15 | force = [\"-k * xx + v ^ 2\"]\n   |                ^^"), "{text}");
}

#[test]
fn names_are_validated() {
    let src =
        GOOD_HEAD.replace("k = 2.0", "k = 2.0\nx = 1.0\nfn = 3.0\nt = 1.0") + "force = [\"0\"]\n";
    let text = errors(&src);
    assert!(text.contains("`x` is declared twice"), "{text}");
    assert!(text.contains("`fn` is a Rust keyword"), "{text}");
    assert!(text.contains("`t` is reserved"), "{text}");
}

#[test]
fn toml_and_structure_errors_are_located() {
    let text = errors("[model]\nname = \"m\"\n[coordinates\n");
    assert!(text.contains("--> bad.toml:3:"), "{text}");
    let text = errors(&format!("{GOOD_HEAD}force = [\"0\"]\ncolour = 1\n"));
    assert!(text.contains("unknown field `colour`"), "{text}");
    let two = GOOD_HEAD
        .replace("diag(1.0)", "[[1.0, 2.0], [3.0, 4.0]]")
        .replace("u = [\"v\"]", "u = [\"v\", \"w\"]");
    let text = errors(&(two + "force = [\"0\", \"0\"]\n"));
    assert!(text.contains("mass is not symmetric"), "{text}");
    let text = errors(&format!("{GOOD_HEAD}force = [\"0\", \"1\"]\n"));
    assert!(text.contains("force has 2 entries, the model has 1 quasi-velocities"), "{text}");
    let text = errors(&(GOOD_HEAD.replace("k = 2.0", "k = \"x + 1\"") + "force = [\"0\"]\n"));
    assert!(text.contains("parameter defaults are numbers or constant expressions"), "{text}");
}

#[test]
fn contacts_and_reactions_are_checked() {
    let base = format!(
        "{GOOD_HEAD}force = [\"0\"]\n\n[[constraints]]\nname = \"c\"\nposition = \"x\"\n\n[[constraints]]\nname = \"d\"\nvelocity = \"v\"\n"
    );
    let text = errors(&format!(
        "{base}\n[[contacts]]\nname = \"one\"\nconstraints = [\"c\", \"cc\"]\n\n[[contacts]]\nname = \"two\"\nconstraints = [\"c\"]\n\n[[reactions]]\nname = \"N\"\ncontact = \"one\"\nconstraints = [\"d\"]\nat = \"[v]\"\nholds = \"N\"\n\n[[reactions]]\nname = \"M\"\ncontact = \"three\"\nconstraints = [\"c\"]\nat = \"[v]\"\n"
    ));
    assert!(text.contains("contact `one` names an unknown constraint `cc`"), "{text}");
    assert!(text.contains("hint: did you mean `c`?"), "{text}");
    assert!(text.contains("constraint `c` belongs to contacts `one` and `two`"), "{text}");
    assert!(text.contains("constraint `d` is not one of contact `one`"), "{text}");
    assert!(text.contains("a condition is a comparison"), "{text}");
    assert!(text.contains("reaction `M` names an unknown contact `three`"), "{text}");
}

/// Found by evaluating the model at its initial state with the runtime's own algorithms.
#[test]
fn initial_state_is_checked() {
    let two = r#"[model]
name = "m"

[coordinates]
x = "vx"
y = "vy"

[velocities]
u = ["vx", "vy"]
"#;
    let text =
        errors(&format!("{two}[dynamics]\nmass = \"diag(1.0, 0.0)\"\nforce = [\"0\", \"0\"]\n"));
    assert!(
        text.contains(
            "the mass matrix M is not positive definite at the initial state\n  --> bad.toml:11:8"
        ),
        "{text}"
    );
    let text = errors(&format!(
        "{two}[dynamics]\nmass = \"diag(1.0, 1.0)\"\nforce = [\"0\", \"0\"]\n\n[[constraints]]\nname = \"circle\"\nposition = \"x.powi(2) + y.powi(2) - 1.0\"\n\n[initial]\nfixed = [\"x\", \"y\"]\nq = {{ x = 3.0, y = 0.0 }}\n"
    ));
    assert!(
        text.contains("the position constraints cannot be satisfied from the initial coordinates"),
        "{text}"
    );
    assert!(text.contains("hint: check the guesses in [initial] q"), "{text}");
    let text = errors(&format!(
        "{two}[dynamics]\nmass = \"diag(1.0, 1.0)\"\nforce = [\"0\", \"0\"]\n\n[[constraints]]\nname = \"a\"\nvelocity = \"vx\"\n\n[[constraints]]\nname = \"b\"\nvelocity = \"vx - t\"\n\n[modes]\nboth = [\"a\", \"b\"]\n"
    ));
    assert!(
        text.contains("the constraints of mode `both` are inconsistent at the initial state"),
        "{text}"
    );
    assert!(text.contains("(1.3) fails"), "{text}");
}

#[test]
fn a_scene_names_only_declared_invariants() {
    let src = format!(
        "{GOOD_HEAD}force = [\"-k * x\"]\n\n[initial]\nq = {{ x = 1.0 }}\n\n[[invariants]]\nname = \"energy\"\nexpr = \"v.powi(2) / 2.0 + k * x.powi(2) / 2.0\"\ntolerance = 1e-6\n\n[scene]\ninvariants = [\"energy\", \"momentum\"]\n"
    );
    let e = errors(&src);
    assert!(e.contains("the scene names an unknown invariant `momentum`"), "{e}");
    assert!(e.contains("the invariants are: energy"), "{e}");
    assert!(e.contains("bad.toml:26:25"), "{e}");
    assert_eq!(e.matches("error:").count(), 1, "{e}");
    // Without the unknown name the file is fine, and keeps the invariant.
    let good = src.replace(", \"momentum\"", "");
    let checked = mechgen_codegen::load("good.toml", &good).unwrap_or_else(|e| panic!("{e}"));
    let def = checked.model();
    assert_eq!(
        def.invariants
            .iter()
            .map(|i| (i.name.as_str(), i.tolerance, i.absolute))
            .collect::<Vec<_>>(),
        [("energy", 1e-6, false)]
    );
    let none = src.replace("\"energy\", \"momentum\"", "");
    let checked = mechgen_codegen::load("none.toml", &none).unwrap_or_else(|e| panic!("{e}"));
    let def = checked.model();
    assert!(def.invariants.is_empty());
    assert_eq!(def.pruned.invariants, ["energy"]);
}

/// A scene's model file and the build's model folder are read within the bounds of every model
/// file: a FIFO (which would block the reader forever), a directory or a dangling link is
/// refused with what it is.
#[cfg(unix)]
#[test]
fn model_files_that_are_not_regular_files_are_refused_not_read() {
    let dir = std::env::temp_dir().join(format!("mechgen-scene-fifo-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("folder.toml")).unwrap();
    let fifo = dir.join("fifo.toml");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    std::os::unix::fs::symlink(dir.join("nothing.toml"), dir.join("dangling.toml")).unwrap();
    for (model, what) in [
        ("fifo.toml", "is a FIFO (named pipe), not a regular file"),
        ("folder.toml", "is a directory, not a regular file"),
        ("dangling.toml", "is a symbolic link to nothing"),
    ] {
        let scene = format!("name = \"s\"\nmodel = \"{model}\"\n[scene]\n");
        let path = dir.join("scene.toml").display().to_string();
        let e = mechgen_codegen::check_model(&path, &scene).err().expect("refused").to_string();
        assert!(
            e.contains(&format!(
                "cannot read the model file `{}`: it {what}",
                dir.join(model).display()
            )),
            "{e}"
        );
        assert!(e.contains("scene.toml:2:9"), "at `model`: {e}");
    }
    // The build reads its folder's `*.toml` by the same rule.
    std::fs::remove_dir_all(dir.join("folder.toml")).unwrap();
    std::fs::remove_file(dir.join("dangling.toml")).unwrap();
    let e = mechgen_codegen::Config::new()
        .out_dir(dir.join("out"))
        .compile(&dir)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("is a FIFO (named pipe), not a regular file"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A crate may keep its model files beside its manifest: the build's folder is read without its
/// `Cargo.toml` (which is no model file).
#[test]
fn the_build_reads_the_folder_without_its_cargo_toml() {
    let dir = std::env::temp_dir().join(format!("mechgen-cargo-toml-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("Cargo.toml"), "[package]\nname = \"models\"\n").unwrap();
    std::fs::write(dir.join("cart.toml"), mechgen_codegen::family::n_link_cart(1)).unwrap();
    let generated = mechgen_codegen::Config::new()
        .out_dir(dir.join("out"))
        .compile(&dir)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(generated.iter().map(|g| g.name.as_str()).collect::<Vec<_>>(), ["nlink_1"]);
    let registry = std::fs::read_to_string(dir.join("out/mechgen_models.rs")).unwrap();
    assert!(registry.contains("cart.toml") && !registry.contains("Cargo.toml"), "{registry}");
    std::fs::remove_dir_all(&dir).unwrap();
}
