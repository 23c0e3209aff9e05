//! How the generator scales over a model family (`mechgen_codegen::family`): for each size N,
//! the time of parse + derive, of the initial-state checks and of the emission, the peak memory
//! of the whole generation, the generated lines, the operations per call as emitted, and the
//! `rustc` time of the generated module.
//!
//! ```sh
//! cargo run --release -p mechgen-codegen --example scaling                          # n_link_cart, N = 1 2 5 10 20 50
//! cargo run --release -p mechgen-codegen --example scaling -- --family pendulums 100 200 500 1000
//! cargo run --release -p mechgen-codegen --example scaling -- --family loop_chain --no-rustc 10 100
//! ```
//!
//! Families: `n_link_cart`, `pendulums`, `redundant_pendulum`, `loop_chain`. Every size is
//! generated in a process of its own (this example, run again with `--one FAMILY N`), so that
//! the peak memory (`VmHWM` of `/proc/self/status`, Linux) is that size's alone; parse, derive,
//! checks and emission are timed inside the library as `mechgen check` times them, the best of
//! [`REPEATS`] runs. For `rustc`, each generated module becomes
//! the `lib.rs` of a scratch crate `target/scaling/FAMILY_N` with a path dependency on
//! `runtime/` (mechgen-runtime); all of them share one target dir, `target/scaling/target`,
//! so nalgebra and the runtime are built once, first, by an empty crate. Then each model crate's
//! `lib.rs` is touched and `cargo build --release` of it is timed: that rebuilds the model crate
//! only. The commands are printed. Numbers are from one run; nothing asserts them.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Instant, SystemTime};

use mechgen_codegen::family;

/// Runs per n of the generation; the fastest is reported.
const REPEATS: usize = 3;

/// What one member of the family costs.
struct Row {
    n: usize,
    coordinates: usize,
    rows: usize,
    derive_s: f64,
    check_s: f64,
    emit_s: f64,
    peak_mb: f64,
    lines: usize,
    ops: usize,
    graph_nodes: usize,
    rustc_s: Option<f64>,
}

/// The model file of member `n` of `family`.
fn member(family: &str, n: usize) -> String {
    match family {
        "n_link_cart" => family::n_link_cart(n),
        "pendulums" => family::pendulums(n),
        "redundant_pendulum" => family::redundant_pendulum(n),
        "loop_chain" => family::loop_chain(n),
        other => fail(&format!(
            "unknown family {other} (n_link_cart, pendulums, redundant_pendulum, loop_chain)"
        )),
    }
}

fn main() {
    let mut sizes: Vec<usize> = Vec::new();
    let mut rustc = true;
    let mut family = "n_link_cart".to_string();
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--no-rustc" => rustc = false,
            "--family" => family = args.next().unwrap_or_else(|| fail("--family needs a name")),
            "--one" => {
                let (f, n) = (args.next(), args.next().and_then(|n| n.parse().ok()));
                let (Some(f), Some(n)) = (f, n) else { fail("--one needs FAMILY N") };
                return one(&f, n);
            }
            "-h" | "--help" => {
                println!("usage: scaling [--family NAME] [--no-rustc] [N ...]   (default: n_link_cart, N = 1 2 5 10 20 50)");
                return;
            }
            n => sizes.push(n.parse().unwrap_or_else(|_| fail(&format!("not a size: {n}")))),
        }
    }
    if sizes.is_empty() {
        sizes = vec![1, 2, 5, 10, 20, 50];
    }
    if cfg!(debug_assertions) {
        eprintln!("warning: a debug build; generation times are meant from --release");
    }

    let scratch = target_dir().join("scaling");
    let runtime = Path::new(env!("CARGO_MANIFEST_DIR")).join("../runtime");
    let runtime =
        runtime.canonicalize().unwrap_or_else(|e| fail(&format!("{}: {e}", runtime.display())));
    let lock = Path::new(env!("CARGO_MANIFEST_DIR")).join("../Cargo.lock");
    let shared_target = scratch.join("target");
    if rustc {
        println!(
            "scratch crates in {}, shared target dir {}",
            scratch.display(),
            shared_target.display()
        );
        // nalgebra and the runtime, once, through an empty crate with the same dependency.
        let deps = scratch_crate(&scratch, "deps", "", &runtime, &lock);
        let (cmd, shown) = build_command(&deps, &shared_target);
        println!("dependencies: {shown}");
        let s = timed(cmd);
        println!("  built in {s:.1} s");
    }

    let exe = std::env::current_exe().unwrap_or_else(|e| fail(&format!("own executable: {e}")));
    let mut rows = Vec::new();
    for &n in &sizes {
        let out = Command::new(&exe)
            .args(["--one", &family, &n.to_string()])
            .output()
            .unwrap_or_else(|e| fail(&format!("cannot run {}: {e}", exe.display())));
        if !out.status.success() {
            fail(&format!("{family} {n}: {}", String::from_utf8_lossy(&out.stderr)));
        }
        let line = String::from_utf8_lossy(&out.stdout);
        let f: Vec<f64> = line.split_whitespace().filter_map(|x| x.parse().ok()).collect();
        let [coordinates, rows_, derive_s, check_s, emit_s, peak_mb, lines, ops, graph_nodes] =
            f[..]
        else {
            fail(&format!("{family} {n}: unexpected report {line:?}"))
        };
        let mut row = Row {
            n,
            coordinates: coordinates as usize,
            rows: rows_ as usize,
            derive_s,
            check_s,
            emit_s,
            peak_mb,
            lines: lines as usize,
            ops: ops as usize,
            graph_nodes: graph_nodes as usize,
            rustc_s: None,
        };
        println!(
            "{family}_{n}: derive {:.4} s, check {:.4} s, emit {:.4} s, peak {:.0} MB, {} lines, {} ops, {} graph nodes",
            row.derive_s, row.check_s, row.emit_s, row.peak_mb, row.lines, row.ops, row.graph_nodes
        );
        if rustc {
            let text = member(&family, n);
            let path = format!("{family}_{n}.toml");
            let generated =
                mechgen_codegen::generate(&path, &text).unwrap_or_else(|e| fail(&e.to_string()));
            let name = format!("{family}_{n}");
            let dir = scratch_crate(&scratch, &name, &generated.source, &runtime, &lock);
            // A fresh mtime: cargo rebuilds this crate (and only this one) even if it is unchanged.
            let lib = dir.join("src/lib.rs");
            std::fs::File::options()
                .append(true)
                .open(&lib)
                .and_then(|f| f.set_modified(SystemTime::now()))
                .unwrap_or_else(|e| fail(&format!("{}: {e}", lib.display())));
            let (cmd, shown) = build_command(&dir, &shared_target);
            println!("  touch {} && {shown}", lib.display());
            let s = timed(cmd);
            println!("  rustc (cargo build --release of the model crate) {s:.2} s");
            row.rustc_s = Some(s);
        }
        rows.push(row);
    }

    println!();
    println!("| N | coordinates | constraint rows | parse + derive | checks | emission | peak memory | generated lines | operations (as emitted) | graph nodes | rustc (release) |");
    println!("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |");
    for r in &rows {
        let rustc = r.rustc_s.map_or("-".to_string(), |s| format!("{s:.2} s"));
        println!(
            "| {} | {} | {} | {} | {} | {} | {:.0} MB | {} | {} | {} | {} |",
            r.n,
            r.coordinates,
            r.rows,
            seconds(r.derive_s),
            seconds(r.check_s),
            seconds(r.emit_s),
            r.peak_mb,
            r.lines,
            r.ops,
            r.graph_nodes,
            rustc
        );
    }
}

/// Generates member `n` of `family` [`REPEATS`] times in this process and prints, on one line:
/// coordinates, constraint rows of the largest mode, the best parse + derive, checks and
/// emission times (s), the peak memory (MB), generated lines, operations and graph nodes.
fn one(family: &str, n: usize) {
    let text = member(family, n);
    let path = format!("{family}_{n}.toml");
    let (mut derive_s, mut check_s, mut emit_s) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut report = None;
    for _ in 0..REPEATS {
        let r = mechgen_codegen::check_model(&path, &text).unwrap_or_else(|e| fail(&e.to_string()));
        derive_s = derive_s.min(r.timings.parse + r.timings.derive);
        check_s = check_s.min(r.timings.check);
        emit_s = emit_s.min(r.timings.emit);
        report = Some(r);
    }
    let r = report.expect("at least one run");
    let rows = r.modes.iter().map(|m| m.rows).max().unwrap_or(0);
    println!(
        "{} {} {derive_s} {check_s} {emit_s} {} {} {} {}",
        r.nq,
        rows,
        peak_mb(),
        r.generated_lines,
        r.ops_emitted,
        r.graph_nodes
    );
}

/// The peak resident memory of this process in MB (`VmHWM`), or NaN where it is not known.
fn peak_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// `12.3 ms` below one second, `1.23 s` above.
fn seconds(s: f64) -> String {
    if s < 1.0 {
        format!("{:.1} ms", s * 1e3)
    } else {
        format!("{s:.2} s")
    }
}

/// The workspace's target dir: where this example's executable lives (`<target>/release/examples/`),
/// else `$CARGO_TARGET_DIR`, else `target/` beside the workspace manifest.
fn target_dir() -> PathBuf {
    if let Ok(exe) = std::env::current_exe() {
        if let Some(t) = exe
            .ancestors()
            .nth(3)
            .filter(|t| exe.parent().is_some_and(|p| p.ends_with("examples")) && t.is_dir())
        {
            return t.to_path_buf();
        }
    }
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(t) => PathBuf::from(t),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../target"),
    }
}

/// Writes the crate `<scratch>/<name>` (its own workspace, the workspace's `Cargo.lock` copied so
/// that the same dependency versions are used) with `source` as its `lib.rs`; files are written
/// only when they change.
fn scratch_crate(scratch: &Path, name: &str, source: &str, runtime: &Path, lock: &Path) -> PathBuf {
    let dir = scratch.join(name);
    let io = |what: &Path, e: std::io::Error| -> ! { fail(&format!("{}: {e}", what.display())) };
    std::fs::create_dir_all(dir.join("src")).unwrap_or_else(|e| io(&dir, e));
    let manifest = format!(
        "# Written by codegen/examples/scaling.rs: the generated module alone, to time rustc.\n\
         [package]\nname = \"scaling_{name}\"\nversion = \"0.0.0\"\nedition = \"2021\"\npublish = false\n\n\
         [lib]\npath = \"src/lib.rs\"\n\n\
         [dependencies]\nmechgen-runtime = {{ path = {:?} }}\n\n\
         # Not a member of the mechgen workspace above it.\n[workspace]\n",
        runtime.display().to_string()
    );
    let lib = format!("#![allow(clippy::all, unused)]\n{source}");
    for (file, text) in [(dir.join("Cargo.toml"), manifest), (dir.join("src/lib.rs"), lib)] {
        mechgen_codegen::write_if_changed(&file, &text).unwrap_or_else(|e| io(&file, e));
    }
    let dest = dir.join("Cargo.lock");
    if !dest.exists() {
        if let Err(e) = std::fs::copy(lock, &dest) {
            eprintln!(
                "note: {} not copied ({e}); cargo resolves the dependencies afresh",
                lock.display()
            );
        }
    }
    dir
}

/// `cargo build --release` of the crate in `dir` into `target`, and how to type it.
fn build_command(dir: &Path, target: &Path) -> (Command, String) {
    let manifest = dir.join("Cargo.toml");
    let mut cmd = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()));
    cmd.args(["build", "--release", "--quiet", "--manifest-path"])
        .arg(&manifest)
        .arg("--target-dir")
        .arg(target);
    // Not inherited from `cargo run`: the scratch crates use their own release profile.
    for var in ["CARGO_TARGET_DIR", "RUSTFLAGS", "CARGO_ENCODED_RUSTFLAGS", "CARGO_BUILD_RUSTFLAGS"]
    {
        cmd.env_remove(var);
    }
    let shown = format!(
        "cargo build --release --manifest-path {} --target-dir {}",
        manifest.display(),
        target.display()
    );
    (cmd, shown)
}

/// Runs `cmd`, failing on a failure; the wall time in seconds.
fn timed(mut cmd: Command) -> f64 {
    let t0 = Instant::now();
    let status = cmd.status().unwrap_or_else(|e| fail(&format!("cannot run cargo: {e}")));
    let s = t0.elapsed().as_secs_f64();
    if !status.success() {
        fail(&format!("{cmd:?} failed: {status}"));
    }
    s
}

fn fail(msg: &str) -> ! {
    eprintln!("scaling: {msg}");
    std::process::exit(1);
}
