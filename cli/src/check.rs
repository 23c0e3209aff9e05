//! `mechgen check FILE`: parse, derive and check a model file (at its initial state, with the
//! runtime's algorithms), and report sizes, ranks, sparsity, operation counts and times. Errors
//! are the generator's located diagnostics, exit code 2.

#[cfg(feature = "check")]
use mechgen_driver::model_file;
use mechgen_driver::CliError;
#[cfg(feature = "check")]
use std::fmt::Write as _;

pub(crate) const CHECK_LONG_ABOUT: &str = "\
Parses, derives and checks a model file (or a scene file) as the build does, without compiling
anything: names, sizes and dependencies, then every declared mode at its consistent initial state
with the runtime's own algorithms (M positive definite, the position constraints solvable from
the guesses, the constraints consistent, nothing non-finite, the declared reactions able to
produce the constraint force). Prints the sizes, each mode's rows and rank at the initial state,
the sparsity of M and A, the reaction kernel, operation counts, generated lines and times.

Errors are reported as file:line:col with the line, a caret under the offending text and a hint,
all errors of the file together.";

/// `mechgen check`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Exit codes: 0 the model passes, 2 bad input (errors in the file, or it cannot \
                  be read)."
)]
pub(crate) struct CheckCli {
    /// The model file; - reads the model from standard input (named <stdin>)
    #[arg(value_name = "FILE")]
    pub(crate) file: String,
}

#[cfg(feature = "check")]
pub fn check(file: &str) -> Result<String, CliError> {
    let source = model_file::read(file)?;
    let file = model_file::display_name(file);
    let r = mechgen_codegen::check_model(file, &source)
        .map_err(|e| CliError::diagnostics(e.to_string()))?;
    let mut s = String::new();
    let mut line = |k: &str, v: String| {
        let _ = writeln!(s, "{k:<16}{v}");
    };
    line("model", format!("{} ({file})", r.name));
    line("sizes", format!("nq = {}, n = {}, {} parameters", r.nq, r.n, r.params));
    line(
        "kinematics",
        match r.p_form {
            Some(p) => format!(
                "[quasi_velocities] u = P q̇ + h: W = P⁻¹, w = −P⁻¹h derived (P {})",
                p.describe()
            ),
            None => "rates q̇ = W u + w as written in [coordinates]".to_string(),
        },
    );
    if !r.run_time_inverses.is_empty() {
        let sizes: Vec<String> = r.run_time_inverses.iter().map(|n| format!("{n} × {n}")).collect();
        line(
            "inverse",
            format!("{} inverted numerically at every call (Gauss–Jordan; derivatives by ∂(P⁻¹) = −P⁻¹(∂P)P⁻¹)", sizes.join(", ")),
        );
    }
    line(
        "dynamics",
        match r.energy {
            Some(w) => format!(
                "energy form: M = ∂²T*/∂u², F by Boltzmann–Hamel; W' y = ∂T*/∂u: {}",
                w.describe()
            ),
            None => "explicit: mass and force as written".to_string(),
        },
    );
    line("M", format!("{} of {} entries structurally non-zero", r.m_nonzeros, r.n * r.n));
    for (i, m) in r.modes.iter().enumerate() {
        let rank = match (m.implicit, m.rank) {
            (true, _) => "reached by releases or closures".to_string(),
            (false, Some(rank)) => format!("rank {rank} at the initial state"),
            (false, None) => "not satisfied by the initial state".to_string(),
        };
        line(
            if i == 0 { "modes" } else { "" },
            format!(
                "{:<14} {:>2} row{}, {rank}, A: {} of {} entries non-zero{}",
                m.name,
                m.rows,
                if m.rows == 1 { "" } else { "s" },
                m.a_nonzeros,
                m.rows * r.n,
                mode_solve(m)
            ),
        );
    }
    if r.contacts > 0 {
        line("reactions", format!("{} physical reactions in {} contacts", r.reactions, r.contacts));
        // The largest residual of the reaction checks (both tests, every mode with reactions).
        if let Some(worst) =
            r.reaction_fits.iter().max_by(|a, b| a.largest().total_cmp(&b.largest()))
        {
            line(
                "",
                format!(
                    "they produce the constraint force in {} mode{} to {:.1e} relative at most (mode {}; limit {:.0e})",
                    r.reaction_fits.len(),
                    if r.reaction_fits.len() == 1 { "" } else { "s" },
                    worst.largest(),
                    worst.mode,
                    mechgen_codegen::report::REACTION_FIT_TOL
                ),
            );
        }
    }
    let kernels = r.modes.iter().filter(|m| m.kernel).count();
    line(
        "reaction",
        match r.mass_form {
            Some(form) if kernels == r.modes.len() => format!("kernel generated for every mode: G = A M⁻¹A', c = b − A M⁻¹F built symbolically, M {}", form.describe()),
            Some(form) if kernels == 0 => format!(
                "no kernel: M {}, but every mode has more than {} rows; the generic solve takes each mode's blocks",
                form.describe(),
                mechgen_codegen::report::KERNEL_MAX_ROWS
            ),
            Some(form) => format!(
                "kernel generated for {kernels} of {} modes (M {}); the other modes have more than {} rows and take the generic solve",
                r.modes.len(),
                form.describe(),
                mechgen_codegen::report::KERNEL_MAX_ROWS
            ),
            None => "no kernel: M depends on the state and is factorized (Cholesky) at every call".to_string(),
        },
    );
    {
        use mechgen_codegen::limits::{MAX_DEPTH, MAX_NODES, MAX_OPERANDS};
        line(
            "graph",
            format!(
                "{} nodes, {} operands, {} deep (budget: {MAX_NODES}, {MAX_OPERANDS}, {MAX_DEPTH})",
                r.graph_nodes, r.graph_operands, r.graph_depth
            ),
        );
    }
    let p = &r.pruned;
    let mut left_out = Vec::new();
    if !p.modes.is_empty() {
        left_out.push(format!("modes {}", p.modes.join(", ")));
    }
    if !p.outputs.is_empty() {
        left_out.push(format!("outputs {}", p.outputs.join(", ")));
    }
    if !p.coordinates.is_empty() {
        left_out.push(format!("coordinates {}", p.coordinates.join(", ")));
    }
    if !p.constraints.is_empty() {
        left_out.push(format!("constraints {}", p.constraints.join(", ")));
    }
    if p.reactions {
        left_out.push("physical reactions and releases".to_string());
    }
    if !left_out.is_empty() {
        line("scene", format!("left out: {}", left_out.join("; ")));
    }
    line(
        "pruned",
        format!(
            "{} structural zeros of M, A, H never computed; each mode computes only its own rows",
            r.structural_zeros
        ),
    );
    line(
        "operations",
        format!(
            "{} as trees, {} with each subexpression once, {} as emitted (per function, after CSE); {} parameter-only parts hoisted",
            r.ops_tree, r.ops_shared, r.ops_emitted, r.hoisted
        ),
    );
    line("generated", format!("{} lines", r.generated_lines));
    line(
        "time",
        format!(
            "parse {:.2} ms, derive {:.2} ms, initial-state checks {:.2} ms, emit {:.2} ms",
            r.timings.parse * 1e3,
            r.timings.derive * 1e3,
            r.timings.check * 1e3,
            r.timings.emit * 1e3
        ),
    );
    Ok(s)
}

#[cfg(not(feature = "check"))]
pub fn check(_file: &str) -> Result<String, CliError> {
    Err(CliError::usage("this mechgen was built without the `check` feature"))
}

/// How a mode's rows are solved: for a mode with a kernel and blocks, that the kernel takes
/// them one by one (`"; kernel by blocks: 3, the largest of 2 rows"`); for a mode without a
/// kernel, the blocks the generic solve takes (`"; 40 blocks, the largest of 1 row"`,
/// `"; one block, bandwidth 3: band storage"`).
fn mode_solve(m: &mechgen_codegen::report::ModeCheck) -> String {
    if m.rows == 0 || (m.kernel && m.blocks < 2) {
        return String::new();
    }
    let largest = format!(
        "the largest of {} row{}",
        m.largest_block,
        if m.largest_block == 1 { "" } else { "s" }
    );
    if m.kernel {
        return format!("; kernel by blocks: {}, {largest}", m.blocks);
    }
    let band = m.band.map(|w| format!(", bandwidth {w}: band storage")).unwrap_or_default();
    match m.blocks {
        0 | 1 => format!("; one block{band}"),
        k => format!("; {k} blocks, {largest}{band}"),
    }
}
