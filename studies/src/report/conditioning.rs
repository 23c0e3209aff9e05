//! How accurate the reaction formulas of the seed paper (§2) are against the condition number.
//!
//! With free accelerations `a = M⁻¹F`, residual `c = b − A a` and `G = A M⁻¹ A'`, the generalized
//! reaction `A'λ` is computed for families of inputs `(M, F, A, b)` that approach a singular or
//! badly scaled configuration in a controlled way:
//!
//! - (2.6) `A' G⁻¹ c`: `G` formed in `f64` (as `B B'` with `B' = L⁻¹A'`, exactly as the runtime
//!   forms it, so that (2.6) and the runtime differ only in how `G` is solved), an unpivoted
//!   Cholesky of `G` with no rank decision;
//! - (2.5) `A' G⁺ c` as the runtime computes it: [`ReactionSolver`] with default options
//!   ([`ReactionMethod::Auto`]), and again with [`ReactionMethod::PseudoInverse`] forced;
//! - (2.4) `L B⁺ c` with `M = L L'`, `B = A L^{-T}`: `B⁺c` is the minimum-norm solution of
//!   `B x = c` from a Householder QR of `B'` with column pivoting, whose rank decision cuts at
//!   `|R_kk| ≤ 1e-12 |R_11|` (see [`B_RANK_TOL`]);
//! - the reference: the same (2.6) computation in double-double ([`Dd`]) from the same `f64`
//!   inputs (which are taken as exact), `G` of full row rank by construction, no rank decision,
//!   rounded to `f64` at the end. It is cross-checked against (2.4) in double-double
//!   ("ref Δ" in the table); both have an error of about `cond · 1e-32`.
//!
//! Every row reports `cond₂(G) = cond₂(B)²` and `cond₂(Ĝ)` of the equilibrated `Ĝ` (unit
//! diagonal; what governs a Cholesky, which is blind to a scaling of rows), both from singular
//! values of `B` computed in double-double; the exact smallest pivot of `G` relative to
//! `max G_ii`, pivoted and in the natural order (the numbers the runtime compares with
//! `rank_tol_rel` in its two factorizations); the relative error `|A'λ − ref| / |ref|` of each
//! formula; the rank the runtime decided, and its consistency residual or error.
//!
//! Where the runtime's rank decision changes inside a family's grid, the parameter where it
//! switches is located by bisection and the two bracketing values are added as rows.
//!
//! The parts, one file each under `conditioning/`: `families.rs` (the inputs), `formulas.rs`
//! ((2.4), (2.6) and the reference), `study.rs` (running every family through them and the
//! runtime) and `prose.rs` (the table and the findings); the linear algebra they run in both
//! precisions is `report/linalg.rs`.
//!
//! [`ReactionSolver`]: mechgen_runtime::reaction::ReactionSolver
//! [`ReactionMethod::Auto`]: mechgen_runtime::reaction::ReactionMethod::Auto
//! [`ReactionMethod::PseudoInverse`]: mechgen_runtime::reaction::ReactionMethod::PseudoInverse
//! [`Dd`]: super::double_double::Dd

// `mechgen stress` runs this study (its section "Dependent constraint gradients", through
// [`study`] and [`markdown_table`]), and so does tests/it/reaction_conditioning.rs.

mod families;
mod formulas;
mod prose;
mod study;

pub use families::{
    four_bar, four_bar_rotated, light_coupler, light_differential, redundant_levers, FourBar,
    Problem,
};
pub use formulas::{reference_reaction, B_RANK_TOL};
pub use prose::{findings, markdown_table, EPS};
pub use study::{study, ConditioningRow, RuntimeOutcome};
