//! The settings of the reaction solve: which formula ([`ReactionMethod`]) and the tolerances of
//! the rank decision and the consistency test ([`ReactionOptions`]).

/// Which formula to use for `λ`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ReactionMethod {
    /// The previous call's rank decision first ([`PivotMemory`](super::PivotMemory): the identity
    /// order at full rank, (2.6), when there is none), the greedy pivoted factorization (2.5) when
    /// it no longer holds.
    #[default]
    Auto,
    /// (2.6) only: an error ([`ReactionError::RankDeficient`](super::ReactionError::RankDeficient))
    /// if `G` is (numerically) singular.
    FullRank,
    /// (2.5) always, through the pivoted Cholesky.
    PseudoInverse,
}

/// Tolerances and method of the reaction computation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReactionOptions {
    /// Pivots of the equilibrated `G` (unit diagonal,
    /// [`PivotScale::Equilibrated`](crate::linalg::PivotScale::Equilibrated)) at or below
    /// `rank_tol_rel` are treated as zero (rank decision).
    ///
    /// Default `1e-12`. Why: forming `G = B B'` and eliminating costs a relative round-off of
    /// about `m · ε ≈ 1e-15` of `max G_ii`, which is what a truly dependent row leaves as its Schur
    /// pivot; `1e-12` keeps three orders of margin above that. Pivots of `G` are squares of those of
    /// `B` (`cond G = cond B²`), so a row is declared dependent when its independent part relative
    /// to the others is below about `1e-6`: a constraint set that close to redundancy is redundant for
    /// all practical purposes, and treating it as independent would produce a `λ` amplified by 1e12.
    pub rank_tol_rel: f64,
    /// A backward error of the solve
    /// ([`ReactionStats::residual_rel`](super::ReactionStats::residual_rel)) above this is reported
    /// as [`ReactionError::Inconsistent`](super::ReactionError::Inconsistent). Default `1e-8`.
    pub consistency_tol_rel: f64,
    pub method: ReactionMethod,
}

impl Default for ReactionOptions {
    fn default() -> Self {
        Self { rank_tol_rel: 1e-12, consistency_tol_rel: 1e-8, method: ReactionMethod::Auto }
    }
}
