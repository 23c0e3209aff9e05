//! Physical reactions from the generalized reaction (the paper's (3.3); docs/design/reactions.md#physical-reactions).
//!
//! A mode's declared reactions give `H` (`n × k`, [`Model::reaction_basis`]): column `j` is the
//! generalized force of unknown component `x_j`. The physical reactions solve `H x = A'λ`, where
//! `A'λ` is the (unique) generalized reaction of the same state ([`ReactionSolver::reaction`]).
//!
//! The minimum-norm solution is `x = H' z` with `(H H') z = A'λ` (the paper's (1.2):
//! `D⁺ = D'(D D')⁺`): every solution `z` of a consistent `(H H') z = y` gives the same `H' z`
//! (if `H H' d = 0` then `|H' d|² = 0`), and `x ∈ range(H')` is orthogonal to `null(H)`, hence of
//! minimum norm. So basic solutions of rank-revealing pivoted Cholesky factorizations (relative
//! pivot tolerance, as for `G`) are enough; no pseudo-inverse is formed. The right-hand side is
//! first projected on `range(H)` through the normal equations, so that an `A'λ` the declared forces
//! cannot produce still gets the least-squares `x = H⁺ A'λ` (see `min_norm_least_squares`).
//!
//! - `rank H < k`: the reactions are *indeterminate* (the seed's S1): `x` is one of a family
//!   `x + N c`, with `N` an orthonormal basis of `null(H)` ([`ForceSolver::null_space`]).
//! - `|H x − A'λ|` large: the declared forces cannot produce `A'λ` (a reaction missing from the
//!   model file, a wrong `at` or `direction`); always reported, and a run fails on it
//!   ([`ContactForces`](crate::contact::ContactForces), per contact).
//! - Which conditions can be checked when `rank H < k`: those that do not change along
//!   `null(H)` ([`ForceSolver::checkable`]).
//!
//! [`ReactionSolver::reaction`]: crate::reaction::ReactionSolver::reaction

#![allow(clippy::needless_range_loop)] // index loops over several parallel buffers

use crate::linalg::{LinalgError, PivotedCholesky};
use crate::model::{Model, ModelAllocator, ModelInfo};
use nalgebra::{DMatrix, DVector, DefaultAllocator, Dim, Dyn, OVector};
use std::fmt;

/// Settings of [`ForceSolver`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceOptions {
    /// Pivots of `H H'` below `rank_tol_rel · max_i (H H')_ii` count as zero (rank decision).
    /// Default `1e-12`, the same reasoning as
    /// [`ReactionOptions::rank_tol_rel`](crate::reaction::ReactionOptions::rank_tol_rel): a column
    /// whose independent part is below about `1e-6` of the others is treated as dependent.
    pub rank_tol_rel: f64,
    /// A run fails when the declared reactions of a contact reproduce the constraint force that
    /// contact exerts worse than this, relative to it, at a checked state
    /// ([`ContactForces`](crate::contact::ContactForces)). Default `1e-6`: a right declaration fits
    /// to round-off (measured below 1e-12 on every model in `models/`), a wrong `at` or `direction`
    /// to about 1e-2 … 1; the build rejects a declaration above 1e-8 at the initial states.
    pub fit_tol_rel: f64,
}

impl Default for ForceOptions {
    fn default() -> Self {
        Self { rank_tol_rel: 1e-12, fit_tol_rel: 1e-6 }
    }
}

/// Failures of the decomposition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ForceError {
    /// NaN/inf in `"H"`, `"A'λ"` or `"conditions"`.
    NonFinite { quantity: &'static str },
}

impl fmt::Display for ForceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ForceError::NonFinite { quantity } => write!(f, "non-finite value in {quantity}"),
        }
    }
}

impl std::error::Error for ForceError {}

/// Figures of one decomposition `H x = A'λ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceStats {
    /// Unknown components `k` (columns of `H`).
    pub columns: usize,
    /// Numerical rank of `H`.
    pub rank: usize,
    /// `rank == columns`: the physical reactions are unique.
    pub determinate: bool,
    /// `|H x − A'λ|₂`.
    pub residual: f64,
    /// `|H x − A'λ|₂ / |A'λ|₂` (0 when both are 0).
    pub residual_rel: f64,
    /// Conditions written by [`Model::conditions`] (0 from [`ForceSolver::decompose`]).
    pub conditions: usize,
    /// Conditions that depend on what `H x = A'λ` leaves undetermined, so that their value at the
    /// minimum-norm `x` says nothing ([`ForceSolver::checkable`]); 0 when determinate.
    pub unchecked: usize,
}

/// Workspace of the decomposition `H x = A'λ` for models with `n` velocities and at most
/// `max_columns` reaction components. Construct once; [`ForceSolver::solve`] does not allocate.
#[derive(Clone, Debug)]
pub struct ForceSolver {
    pub options: ForceOptions,
    n: usize,
    /// `H`, `n × max_columns` (first `columns` meaningful).
    h: DMatrix<f64>,
    /// `H H'`, `n × n`.
    hht: DMatrix<f64>,
    factor: PivotedCholesky<Dyn>,
    /// `H'H`, `max_columns × max_columns`, its factorization, `H'y`, `w`.
    hth: DMatrix<f64>,
    factor_k: PivotedCholesky<Dyn>,
    hty: DVector<f64>,
    w: DVector<f64>,
    yhat: DVector<f64>,
    y: DVector<f64>,
    z: DVector<f64>,
    x: Vec<f64>,
    g: Vec<f64>,
    /// A basis of `null(H)` (first `columns − rank` columns), from the factorization of `H'H`.
    null: DMatrix<f64>,
    /// Reaction components and conditions at a displaced `x` (the checkability test).
    x_moved: Vec<f64>,
    g_moved: Vec<f64>,
    /// Per condition: whether it depends only on what `H x = A'λ` determines.
    checkable: Vec<bool>,
    stats: ForceStats,
}

/// A condition that moves by more than this fraction of `|g| + |x|` when `x` moves by `|x|`
/// along `null(H)` depends on the undetermined part of the reactions
/// ([`ForceSolver::checkable`]). A condition that does not depend on it moves by round-off only
/// (about `1e-16` of the same), one that does by the order of `|x|` itself: `1e-9` is far from
/// both.
pub const CHECKABLE_TOL_REL: f64 = 1e-9;

fn is_within(x: f64, tol: f64) -> bool {
    matches!(x.partial_cmp(&tol), Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal))
}

/// `x ≥ lo`, false for NaN (a NaN never passes a check).
pub(crate) fn at_least(x: f64, lo: f64) -> bool {
    matches!(x.partial_cmp(&lo), Some(std::cmp::Ordering::Greater | std::cmp::Ordering::Equal))
}

impl ForceSolver {
    /// Storage for `n` velocities, `max_columns` components, `max_conditions` conditions.
    pub fn with_sizes(
        n: usize,
        max_columns: usize,
        max_conditions: usize,
        options: ForceOptions,
    ) -> Self {
        Self {
            options,
            n,
            h: DMatrix::zeros(n, max_columns),
            hht: DMatrix::zeros(n, n),
            factor: PivotedCholesky::new(Dyn(n)),
            hth: DMatrix::zeros(max_columns, max_columns),
            factor_k: PivotedCholesky::new(Dyn(max_columns)),
            hty: DVector::zeros(max_columns),
            w: DVector::zeros(max_columns),
            yhat: DVector::zeros(n),
            y: DVector::zeros(n),
            z: DVector::zeros(n),
            x: vec![0.0; max_columns],
            g: vec![0.0; max_conditions],
            null: DMatrix::zeros(max_columns, max_columns),
            x_moved: vec![0.0; max_columns],
            g_moved: vec![0.0; max_conditions],
            checkable: vec![true; max_conditions],
            stats: ForceStats {
                columns: 0,
                rank: 0,
                determinate: true,
                residual: 0.0,
                residual_rel: 0.0,
                conditions: 0,
                unchecked: 0,
            },
        }
    }

    /// Storage sized for every mode of `model`.
    pub fn new<M: Model>(model: &M, options: ForceOptions) -> Self
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let info = model.info();
        let max_columns = info
            .max_reaction_columns
            .max(info.modes.iter().map(|m| m.reaction_columns).max().unwrap_or(0));
        let max_conditions = info.modes.iter().map(|m| m.conditions.len()).max().unwrap_or(0);
        Self::with_sizes(model.dims().u.value(), max_columns, max_conditions, options)
    }

    /// `H` storage (`n × max_columns`), to fill by hand before [`decompose`](Self::decompose).
    pub fn basis_mut(&mut self) -> &mut DMatrix<f64> {
        &mut self.h
    }
    /// `H` of the last call (first [`ForceStats::columns`] columns meaningful).
    pub fn basis(&self) -> &DMatrix<f64> {
        &self.h
    }

    /// `H` from `model.reaction_basis`, the minimum-norm `x`, then `model.conditions` at `x` and
    /// which of them can be checked ([`checkable`](Self::checkable)). `y` is the force of the same
    /// state the declared reactions stand for: `A'λ`, or its covered part
    /// ([`ContactForces`](crate::contact::ContactForces) gives it).
    #[allow(clippy::too_many_arguments)]
    pub fn solve<M: Model>(
        &mut self,
        model: &M,
        mode: usize,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &OVector<f64, M::U>,
        y: &OVector<f64, M::U>,
    ) -> Result<ForceStats, ForceError>
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let k = model.reaction_basis(mode, t, q, u, &mut self.h);
        let mut stats = self.decompose(k, y.as_slice())?;
        let nc = model.info().modes[mode].conditions.len();
        assert!(nc <= self.g.len(), "ForceSolver: {nc} conditions exceed the storage");
        let written = model.conditions(mode, t, q, u, &self.x[..k], &mut self.g[..nc]);
        debug_assert_eq!(written, nc, "Model::conditions wrote {written} of {nc} conditions");
        let written = written.min(nc);
        if !self.g[..written].iter().all(|v| v.is_finite()) {
            return Err(ForceError::NonFinite { quantity: "conditions" });
        }
        stats.conditions = written;
        for c in self.checkable.iter_mut() {
            *c = true;
        }
        if !stats.determinate && written > 0 {
            stats.unchecked = self.find_unchecked(model, mode, t, q, u, k, written);
        }
        self.stats = stats;
        Ok(stats)
    }

    /// Marks in `checkable` the conditions whose value changes along `null(H)`, and returns
    /// their number.
    ///
    /// Every `x + N c` solves `H x = A'λ` as well as the minimum-norm `x` does, so a condition
    /// can be checked exactly when it takes the same value on that whole family: when it depends
    /// only on the combinations of `x` that `H` determines. For a condition linear in `x` (a
    /// normal component, `μ`) that is "its gradient is orthogonal to `null(H)`". The test moves
    /// `x` along each basis vector of `null(H)` by `±|x|` and `±10⁻³|x|` (`|x|` of 0 taken as 1)
    /// and compares the values, which also covers conditions that are not differentiable at `x`
    /// (a friction cone at zero tangential force). A condition is unchecked when a move changes
    /// it by more than [`CHECKABLE_TOL_REL`] of `|g| + |x|`.
    ///
    /// The seed's S1: `R1, R2` are known up to `k·C1C2`, and `dot(ρ1, R1)` changes along it, so
    /// both conditions are unchecked; a planar model written with 3-vectors has a zero column
    /// for each `z` component, along which its conditions do not change: they are checked.
    #[allow(clippy::too_many_arguments)]
    fn find_unchecked<M: Model>(
        &mut self,
        model: &M,
        mode: usize,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &OVector<f64, M::U>,
        k: usize,
        nc: usize,
    ) -> usize
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let dim = self.null_basis(k);
        let x_norm = self.x[..k].iter().map(|v| v * v).sum::<f64>().sqrt();
        let size = if x_norm > 0.0 { x_norm } else { 1.0 };
        for j in 0..dim {
            let n_norm = (0..k).map(|i| self.null[(i, j)] * self.null[(i, j)]).sum::<f64>().sqrt();
            for s in [1.0, -1.0, 1e-3, -1e-3] {
                let step = s * size / n_norm;
                for i in 0..k {
                    self.x_moved[i] = self.x[i] + step * self.null[(i, j)];
                }
                model.conditions(mode, t, q, u, &self.x_moved[..k], &mut self.g_moved[..nc]);
                for c in 0..nc {
                    let (g0, g1) = (self.g[c], self.g_moved[c]);
                    let bound = CHECKABLE_TOL_REL * (g0.abs() + size * s.abs());
                    if !is_within((g1 - g0).abs(), bound) {
                        self.checkable[c] = false;
                    }
                }
            }
        }
        self.checkable[..nc].iter().filter(|&&c| !c).count()
    }

    /// A basis of `null(H)` for the first `k` columns, from the factorization of `H'H` of the last
    /// decomposition, in the first `k − rank` columns of `self.null`; returns that dimension.
    /// Allocation-free. For each column `j` left out of the pivot set, `H w = h_j` with `w` the
    /// basic solution of `(H'H) w = H'h_j` (zero off the pivot set; consistent, `h_j` lies in the
    /// span of the pivot columns), so `e_j − w` is in `null(H)`; the `k − rank` vectors are
    /// independent (each has its own unit entry), hence a basis.
    fn null_basis(&mut self, k: usize) -> usize {
        let rank = self.factor_k.rank();
        for (col, idx) in (rank..k).enumerate() {
            let j = self.factor_k.perm()[idx];
            for i in 0..k {
                self.hty[i] = self.hth[(i, j)];
            }
            self.factor_k.solve_basic(&self.hty, &mut self.w);
            for i in 0..k {
                self.null[(i, col)] = if i == j { 1.0 } else { 0.0 } - self.w[i];
            }
        }
        k - rank
    }

    /// Per condition of the last [`solve`](Self::solve): whether it can be checked (it does not
    /// change along `null(H)`; all `true` when the reactions are determinate).
    pub fn checkable(&self) -> &[bool] {
        &self.checkable[..self.stats.conditions]
    }

    /// Minimum-norm solution of `H x = y` with the first `columns` columns of
    /// [`basis_mut`](Self::basis_mut) (`y.len() == n`). Allocation-free.
    pub fn decompose(&mut self, columns: usize, y: &[f64]) -> Result<ForceStats, ForceError> {
        let n = self.n;
        assert!(
            columns <= self.h.ncols() && self.h.nrows() == n,
            "ForceSolver: H exceeds the storage"
        );
        assert_eq!(y.len(), n, "ForceSolver: y has {} entries, n = {n}", y.len());
        let k = columns;
        if !(0..k).all(|j| (0..n).all(|i| self.h[(i, j)].is_finite())) {
            return Err(ForceError::NonFinite { quantity: "H" });
        }
        if !y.iter().all(|v| v.is_finite()) {
            return Err(ForceError::NonFinite { quantity: "A'λ" });
        }
        for i in 0..n {
            self.y[i] = y[i];
        }
        let y_norm = self.y.norm();
        let rank = if k == 0 {
            for v in self.x.iter_mut() {
                *v = 0.0;
            }
            0
        } else {
            self.min_norm_least_squares(k)?
        };
        // Residual |H x − y|.
        let mut r2 = 0.0;
        for i in 0..n {
            let mut s = -self.y[i];
            for c in 0..k {
                s += self.h[(i, c)] * self.x[c];
            }
            r2 += s * s;
        }
        let residual = f64::sqrt(r2);
        let residual_rel = if y_norm > 0.0 {
            residual / y_norm
        } else if residual == 0.0 {
            0.0
        } else {
            f64::INFINITY
        };
        let stats = ForceStats {
            columns: k,
            rank,
            determinate: rank == k,
            residual,
            residual_rel,
            conditions: 0,
            unchecked: 0,
        };
        self.stats = stats;
        Ok(stats)
    }

    /// `x = H⁺ y` for the first `k` columns (`y` in `self.y`); returns the rank of `H`.
    ///
    /// 1. `w`: basic solution of the normal equations `(H'H) w = H'y` (always consistent; a
    ///    least-squares solution; the rank of `H` is the rank of this factorization);
    /// 2. full column rank: `x = w`, unique;
    /// 3. otherwise `x = H' z` with `(H H') z = H w`: consistent (`H w ∈ range H`), so `H' z` is the
    ///    same for every solution `z`, lies in `range(H') ⊥ null(H)`, and is the minimum-norm
    ///    solution, the paper's `D⁺ = D'(D D')⁺`. When `y ∈ range(H)` (the normal case) `H w = y`
    ///    and this is exactly `(H H') z = y`; when it is not, `x` is still `H⁺ y` (least squares,
    ///    minimum norm), and the residual `|H x − y|` says how far `A'λ` is from what the declared
    ///    forces can produce.
    fn min_norm_least_squares(&mut self, k: usize) -> Result<usize, ForceError> {
        let n = self.n;
        let tol = self.options.rank_tol_rel;
        let nonfinite = |_: LinalgError| ForceError::NonFinite { quantity: "H" };
        for a in 0..k {
            for b in 0..=a {
                let mut s = 0.0;
                for i in 0..n {
                    s += self.h[(i, a)] * self.h[(i, b)];
                }
                self.hth[(a, b)] = s;
                self.hth[(b, a)] = s;
            }
            let mut s = 0.0;
            for i in 0..n {
                s += self.h[(i, a)] * self.y[i];
            }
            self.hty[a] = s;
        }
        let rank = self.factor_k.factor_pivoted(&self.hth, k, tol).map_err(nonfinite)?;
        self.factor_k.solve_basic(&self.hty, &mut self.w);
        if rank == k {
            for c in 0..k {
                self.x[c] = self.w[c];
            }
            return Ok(rank);
        }
        // ŷ = H w (in self.z as scratch, then copied), H H', z, x = H' z.
        for i in 0..n {
            let mut s = 0.0;
            for c in 0..k {
                s += self.h[(i, c)] * self.w[c];
            }
            self.yhat[i] = s;
            for j in 0..=i {
                let mut s = 0.0;
                for c in 0..k {
                    s += self.h[(i, c)] * self.h[(j, c)];
                }
                self.hht[(i, j)] = s;
                self.hht[(j, i)] = s;
            }
        }
        self.factor.factor_pivoted(&self.hht, n, tol).map_err(nonfinite)?;
        self.factor.solve_basic(&self.yhat, &mut self.z);
        for c in 0..k {
            let mut s = 0.0;
            for i in 0..n {
                s += self.h[(i, c)] * self.z[i];
            }
            self.x[c] = s;
        }
        Ok(rank)
    }

    /// The figures of the last call.
    pub fn stats(&self) -> ForceStats {
        self.stats
    }
    /// The reaction components `x` of the last call (`columns` entries, in the order of
    /// [`ModeInfo::reactions`](crate::ModeInfo)).
    pub fn x(&self) -> &[f64] {
        &self.x[..self.stats.columns]
    }
    /// The conditions `g` (≥ 0 while they hold) of the last [`solve`](Self::solve).
    pub fn conditions(&self) -> &[f64] {
        &self.g[..self.stats.conditions]
    }

    /// An orthonormal basis of `null(H)` of the last call: `columns − rank` vectors of length
    /// `columns` (empty when determinate). The eigenvectors of `H'H` for its `columns − rank`
    /// smallest eigenvalues. Allocates (reporting path).
    pub fn null_space(&self) -> Vec<Vec<f64>> {
        let (k, r) = (self.stats.columns, self.stats.rank);
        if r >= k {
            return Vec::new();
        }
        let h = self.h.columns(0, k);
        let hth = h.transpose() * h;
        // nalgebra's eigensolver may not return on non-finite input (docs/design/reactions.md#why-not-a-pseudo-inverse): never call it so.
        if !hth.iter().all(|x| x.is_finite()) {
            return Vec::new();
        }
        let eig = nalgebra::SymmetricEigen::new(hth);
        let mut order: Vec<usize> = (0..k).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        order[..k - r]
            .iter()
            .map(|&j| eig.eigenvectors.column(j).iter().copied().collect())
            .collect()
    }

    /// Whether the last decomposition reproduced `A'λ` to `tol_rel`.
    pub fn is_consistent(&self, tol_rel: f64) -> bool {
        is_within(self.stats.residual_rel, tol_rel)
    }
}

/// Whether any constraint of `contact` is active in `mode`.
pub fn contact_active(info: &ModelInfo, mode: usize, contact: usize) -> bool {
    let m = &info.modes[mode];
    info.contacts[contact].constraints.iter().any(|c| m.constraints.contains(c))
}
