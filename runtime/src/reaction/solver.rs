//! The reaction solver ([`ReactionSolver`]): its storage, the checks of the input, the
//! factorization of `M` and the entry points (`solve`, `solve_in_blocks`, `solve_from`), which
//! hand the rows to the dense path (`dense.rs`, all rows together) or the block path
//! (`blocks.rs`, block by block; `band.rs` for a large block of small bandwidth).

use super::error::ReactionError;
use super::options::ReactionOptions;
use super::rank::PivotMemory;
use super::stats::ReactionStats;
use crate::linalg::band_cholesky::BandCholesky;
use crate::linalg::pivoted_cholesky::{PivotScale, PivotedCholesky};
use crate::model::info::{ModelInfo, RowBlock};
use nalgebra::allocator::Allocator;
use nalgebra::{Cholesky, DefaultAllocator, Dim, OMatrix, OVector, U1};

/// `M` as the caller has it: the matrix, or the diagonal of an `M` diagonal by structure
/// ([`Model::diagonal_mass`](crate::model::Model::diagonal_mass)).
#[derive(Clone, Copy, Debug)]
pub enum MassInput<'a, U: Dim>
where
    DefaultAllocator: Allocator<U, U> + Allocator<U>,
{
    Matrix(&'a OMatrix<f64, U, U>),
    Diagonal(&'a OVector<f64, U>),
}

/// The mode's rows of `A` as the caller has them: the first `m` rows of the matrix, or each
/// block's rows over their patterns, block after block
/// ([`Model::constraint_accel_packed`](crate::model::Model::constraint_accel_packed)).
#[derive(Clone, Copy, Debug)]
pub enum RowsInput<'a, C: Dim, U: Dim>
where
    DefaultAllocator: Allocator<C, U>,
{
    Matrix(&'a OMatrix<f64, C, U>),
    Packed(&'a [f64]),
}

/// Workspace computing the reaction for systems with `U` velocities and up to `C` rows.
/// Construct once; [`ReactionSolver::solve`] does not allocate (for `Dyn` sizes too: `M` is
/// factored in recycled storage), except on its error paths.
///
/// Its storage comes in parts by what uses it: `M` and its factor, the vectors of a solve, `G`
/// and its factorizations, the block path's storage, and the remembered rank decisions.
#[derive(Clone, Debug)]
pub struct ReactionSolver<U: Dim, C: Dim>
where
    DefaultAllocator:
        Allocator<U, U> + Allocator<U> + Allocator<C> + Allocator<C, C> + Allocator<U, C>,
{
    pub options: ReactionOptions,
    /// `M` is diagonal by structure (known at build time): divide instead of factorizing.
    pub diagonal_mass: bool,
    /// Solves in which a pivot below `rank_tol_rel` was kept (nearly dependent constraints).
    pub near_singular: usize,
    /// Blocks solved in band storage ([`takes_band`](super::takes_band)), for reports and tests.
    pub banded: usize,
    pub(crate) mass: MassStorage<U>,
    pub(crate) solution: Solution<U, C>,
    pub(crate) gram: GramWork<U, C>,
    pub(crate) blockwise: BlockStorage<C>,
    pub(crate) memory: RankMemory,
}

/// `M` as the solve keeps it: its factor from the last successful call, storage recycled for
/// the next, and its diagonal where it is diagonal.
#[derive(Clone, Debug)]
pub(crate) struct MassStorage<U: Dim>
where
    DefaultAllocator: Allocator<U, U> + Allocator<U>,
{
    pub(crate) chol: Option<Cholesky<f64, U>>,
    /// Storage for the next factorization of `M` (the previous factor's, recycled), so that
    /// `solve` does not allocate for `Dyn` sizes either.
    pub(crate) spare: Option<OMatrix<f64, U, U>>,
    /// A second buffer, used once: by the second call, when the first factor is still kept.
    pub(crate) reserve: Option<OMatrix<f64, U, U>>,
    /// The diagonal of a diagonal `M` (`diagonal_mass`), and `1/√M_jj` (block solve).
    pub(crate) diag: OVector<f64, U>,
    pub(crate) inv_sqrt: OVector<f64, U>,
}

/// What a solve computes, for the accessors: `a = M⁻¹F`, `c = b − A a`, `λ`, `A'λ`, `u̇`, the
/// rows of the last call, and a vector of work.
#[derive(Clone, Debug)]
pub(crate) struct Solution<U: Dim, C: Dim>
where
    DefaultAllocator: Allocator<U> + Allocator<C>,
{
    pub(crate) a_free: OVector<f64, U>,
    pub(crate) c: OVector<f64, C>,
    pub(crate) lambda: OVector<f64, C>,
    pub(crate) reaction: OVector<f64, U>,
    pub(crate) udot: OVector<f64, U>,
    pub(crate) tmp_u: OVector<f64, U>,
    pub(crate) rows: usize,
}

/// `G = B B'` with `B' = L⁻¹A'`, and the factorizations of it the rank decision makes (the
/// dense path's, and the dense factorization of a block).
#[derive(Clone, Debug)]
pub(crate) struct GramWork<U: Dim, C: Dim>
where
    DefaultAllocator: Allocator<U, C> + Allocator<C, C> + Allocator<C>,
{
    /// `B' = L⁻¹ A'` (first `m` columns).
    pub(crate) bt: OMatrix<f64, U, C>,
    pub(crate) g: OMatrix<f64, C, C>,
    /// The factorization of `G`, pivots measured on the equilibrated system, and one for a
    /// revisited rank decision (`revisit_rank`).
    pub(crate) factor: PivotedCholesky<C>,
    pub(crate) factor_retry: PivotedCholesky<C>,
    /// `λ` of a revisited rank decision.
    pub(crate) lambda_retry: OVector<f64, C>,
    /// Work storage of `GenericRank` (`C` entries, allocated once).
    pub(crate) order: Vec<usize>,
}

/// The storage of the block path ([`solve_in_blocks`](ReactionSolver::solve_in_blocks)).
#[derive(Clone, Debug)]
pub(crate) struct BlockStorage<C: Dim>
where
    DefaultAllocator: Allocator<C>,
{
    /// A block's `c` and `λ` (leading entries).
    pub(crate) c: OVector<f64, C>,
    pub(crate) lambda: OVector<f64, C>,
    /// A block's rows of `B' = L⁻¹A'`, each over its pattern, one after the other
    /// ([`RowBlock::pattern_start`]; sized once for the model's largest block).
    pub(crate) bt_packed: Vec<f64>,
    /// All blocks' rows of `A` over their patterns, block after block (sized once for the
    /// model's mode with the most).
    pub(crate) a_packed: Vec<f64>,
    /// `G` of a large banded block, and its factorization.
    pub(crate) band: BandCholesky,
}

/// The rank decisions remembered from the last call ([`PivotMemory`]).
#[derive(Clone, Debug)]
pub(crate) struct RankMemory {
    /// Of all rows solved together.
    pub(crate) all_rows: PivotMemory,
    /// Per block of [`solve_in_blocks`](ReactionSolver::solve_in_blocks) (sized once for the
    /// model's mode with the most blocks).
    pub(crate) blocks: Vec<PivotMemory>,
}

/// `M` as the solve uses it: its Cholesky factor, or (diagonal by structure) itself.
pub(crate) enum MassFactor<U: Dim>
where
    DefaultAllocator: Allocator<U, U>,
{
    Dense(Cholesky<f64, U>),
    Diagonal,
}

impl<U: Dim> MassFactor<U>
where
    DefaultAllocator: Allocator<U, U> + Allocator<U>,
{
    /// `v ← M⁻¹ v` (`diag`: the diagonal of a diagonal `M`).
    pub(crate) fn solve_m(&self, diag: &OVector<f64, U>, v: &mut OVector<f64, U>) {
        match self {
            MassFactor::Dense(chol) => chol.solve_mut(v),
            MassFactor::Diagonal => {
                for i in 0..v.nrows() {
                    v[i] /= diag[i];
                }
            }
        }
    }

    /// `X ← L⁻¹ X` with `M = L L'` (`L = M^{1/2}` for a diagonal `M`); `false` if singular.
    pub(crate) fn solve_l<C: Dim>(&self, diag: &OVector<f64, U>, x: &mut OMatrix<f64, U, C>) -> bool
    where
        DefaultAllocator: Allocator<U, C>,
    {
        match self {
            MassFactor::Dense(chol) => chol.l_dirty().solve_lower_triangular_mut(x),
            MassFactor::Diagonal => {
                for i in 0..x.nrows() {
                    let s = 1.0 / diag[i].sqrt();
                    for j in 0..x.ncols() {
                        x[(i, j)] *= s;
                    }
                }
                true
            }
        }
    }
}

impl<U: Dim, C: Dim> ReactionSolver<U, C>
where
    DefaultAllocator: Allocator<U, U>
        + Allocator<U>
        + Allocator<C>
        + Allocator<C, C>
        + Allocator<U, C>
        + Allocator<C, U>,
{
    pub fn new(u: U, c: C, options: ReactionOptions) -> Self {
        Self {
            options,
            diagonal_mass: false,
            near_singular: 0,
            banded: 0,
            mass: MassStorage {
                chol: None,
                spare: Some(OMatrix::zeros_generic(u, u)),
                reserve: Some(OMatrix::zeros_generic(u, u)),
                diag: OVector::zeros_generic(u, U1),
                inv_sqrt: OVector::zeros_generic(u, U1),
            },
            solution: Solution {
                a_free: OVector::zeros_generic(u, U1),
                c: OVector::zeros_generic(c, U1),
                lambda: OVector::zeros_generic(c, U1),
                reaction: OVector::zeros_generic(u, U1),
                udot: OVector::zeros_generic(u, U1),
                tmp_u: OVector::zeros_generic(u, U1),
                rows: 0,
            },
            gram: GramWork {
                bt: OMatrix::zeros_generic(u, c),
                g: OMatrix::zeros_generic(c, c),
                factor: PivotedCholesky::with_scale(c, PivotScale::Equilibrated),
                factor_retry: PivotedCholesky::with_scale(c, PivotScale::Equilibrated),
                lambda_retry: OVector::zeros_generic(c, U1),
                order: vec![0; c.value()],
            },
            blockwise: BlockStorage {
                c: OVector::zeros_generic(c, U1),
                lambda: OVector::zeros_generic(c, U1),
                bt_packed: Vec::new(),
                a_packed: Vec::new(),
                band: BandCholesky::new(PivotScale::Equilibrated),
            },
            memory: RankMemory { all_rows: PivotMemory::new(), blocks: Vec::new() },
        }
    }

    /// A solver of sizes `u`, `c` for the model `info` describes, using its structure (a
    /// diagonal `M` is divided, not factored); what
    /// [`for_model`](ReactionSolver::for_model) makes.
    pub(crate) fn for_info(u: U, c: C, info: &ModelInfo, options: ReactionOptions) -> Self {
        let mut solver = Self::new(u, c, options);
        solver.diagonal_mass = info.mass_diagonal;
        if solver.diagonal_mass {
            // A diagonal `M` is divided, never factored: no storage for its factor (`n²`
            // entries each).
            solver.mass.spare = None;
            solver.mass.reserve = None;
        }
        let modes = info.modes;
        let blocks = modes.iter().map(|m| m.blocks.len()).max().unwrap_or(0);
        solver.memory.blocks = vec![PivotMemory::new(); blocks];
        for block in modes.iter().flat_map(|m| m.blocks) {
            solver.reserve_block(block);
        }
        let packed = modes.iter().map(|m| m.packed_len()).max().unwrap_or(0);
        solver.blockwise.a_packed = vec![0.0; packed];
        solver
    }

    /// Computes `λ`, `A'λ` and `u̇` for `M u̇ = F + A'λ`, `A u̇ = b`, using the first `m` rows of
    /// `a_mat` and `b`.
    pub fn solve(
        &mut self,
        m: usize,
        mass: &OMatrix<f64, U, U>,
        force: &OVector<f64, U>,
        a_mat: &OMatrix<f64, C, U>,
        b: &OVector<f64, C>,
    ) -> Result<ReactionStats, ReactionError> {
        self.solve_in_blocks(&[], m, mass, force, a_mat, b)
    }

    /// [`solve`](Self::solve) for a mode whose rows fall into `blocks` that `G = A M⁻¹A'` does not
    /// couple ([`ModeInfo::blocks`](crate::model::ModeInfo::blocks), found at build time from the
    /// structure of `A` and `M`; docs/design/reactions.md#blocks). `G` is formed and factorized
    /// block by block, each row over its own pattern, with the same rank rule, memory and revisit
    /// per block, and one consistency test over all rows: the result is formula (2.5) of the whole
    /// system, in time that grows with the blocks' sizes and bandwidths, not with the mode's. A
    /// block of one row is a division; a large block of small bandwidth is factored in band storage
    /// ([`BandCholesky`]) while its pivots stay above the tolerance. With `blocks` empty (not
    /// known), the dense solve.
    pub fn solve_in_blocks(
        &mut self,
        blocks: &[RowBlock],
        m: usize,
        mass: &OMatrix<f64, U, U>,
        force: &OVector<f64, U>,
        a_mat: &OMatrix<f64, C, U>,
        b: &OVector<f64, C>,
    ) -> Result<ReactionStats, ReactionError> {
        self.solve_from(blocks, m, MassInput::Matrix(mass), force, RowsInput::Matrix(a_mat), b)
    }

    /// [`solve_in_blocks`](Self::solve_in_blocks) from `M` and `A` in the form the caller has
    /// them: a diagonal `M` as its diagonal, and `A` over the blocks' row patterns
    /// ([`RowsInput::Packed`], which needs `blocks`). The same operations on the same numbers
    /// as from the matrices, so the same result bit for bit; a large model then never touches
    /// its `n²` entries of `M` nor its `m n` of `A`.
    pub fn solve_from(
        &mut self,
        blocks: &[RowBlock],
        m: usize,
        mass: MassInput<'_, U>,
        force: &OVector<f64, U>,
        a: RowsInput<'_, C, U>,
        b: &OVector<f64, C>,
    ) -> Result<ReactionStats, ReactionError> {
        assert!(m <= b.nrows(), "ReactionSolver: {m} rows exceed the storage");
        let blocked = !blocks.is_empty();
        if blocked {
            debug_assert_eq!(blocks.iter().map(|b| b.rows.len()).sum::<usize>(), m);
        }
        assert!(
            blocked || matches!(a, RowsInput::Matrix(_)),
            "ReactionSolver: rows of A over row patterns need the mode's blocks"
        );
        let n = force.nrows();
        self.solution.rows = m;
        let diagonal = self.diagonal_mass || matches!(mass, MassInput::Diagonal(_));
        // A diagonal `M` by structure has zeros off the diagonal: its diagonal is what to check.
        // Its diagonal is read once, into a vector: a large `Dyn` `M` has its diagonal entries
        // a page apart.
        let mass_finite = match mass {
            MassInput::Diagonal(d) => {
                self.mass.diag.copy_from(d);
                self.mass.diag.iter().all(|m| m.is_finite())
            }
            MassInput::Matrix(mass) if diagonal => {
                for i in 0..n {
                    self.mass.diag[i] = mass[(i, i)];
                }
                self.mass.diag.iter().all(|m| m.is_finite())
            }
            MassInput::Matrix(mass) => all_finite(mass, n),
        };
        if !mass_finite {
            return Err(ReactionError::NonFinite { quantity: "M" });
        }
        if !force.iter().all(|v| v.is_finite()) {
            return Err(ReactionError::NonFinite { quantity: "F" });
        }
        let a_finite = match a {
            RowsInput::Packed(packed) => self.load_packed_a(blocks, packed),
            // Each row's pattern of `A`, read once into packed storage, where the blocks' loop
            // reads it: the entries of a row of a large `Dyn` `A` lie a page apart.
            RowsInput::Matrix(a_mat) if blocked => self.gather_a(blocks, a_mat),
            RowsInput::Matrix(a_mat) => all_finite(a_mat, m),
        };
        if !a_finite {
            return Err(ReactionError::NonFinite { quantity: "A" });
        }
        if !(0..m).all(|i| b[i].is_finite()) {
            return Err(ReactionError::NonFinite { quantity: "b" });
        }

        let chol = match mass {
            MassInput::Matrix(mass) if !diagonal => {
                // M = L L', factored in recycled storage (a clone only if an error path, or a
                // solver made for a diagonal `M`, left none).
                let mut work = self
                    .mass
                    .spare
                    .take()
                    .or_else(|| self.mass.reserve.take())
                    .unwrap_or_else(|| mass.clone());
                work.copy_from(mass);
                MassFactor::Dense(
                    Cholesky::new(work).ok_or(ReactionError::MassNotPositiveDefinite)?,
                )
            }
            _ => {
                if !self.mass.diag.iter().all(|&m| m > 0.0) {
                    return Err(ReactionError::MassNotPositiveDefinite);
                }
                if blocked {
                    // `L⁻¹ = M^{-1/2}` for the blocks' `B'`, in one pass over a contiguous
                    // vector.
                    for (s, &m) in self.mass.inv_sqrt.iter_mut().zip(self.mass.diag.iter()) {
                        *s = 1.0 / m.sqrt();
                    }
                }
                MassFactor::Diagonal
            }
        };
        // a = M⁻¹ F
        self.solution.a_free.copy_from(force);
        chol.solve_m(&self.mass.diag, &mut self.solution.a_free);
        self.solution.lambda.fill(0.0);
        self.solution.reaction.fill(0.0);

        if m == 0 {
            self.solution.udot.copy_from(&self.solution.a_free);
            self.store_cholesky(chol);
            return Ok(ReactionStats::UNCONSTRAINED);
        }
        let stats = match a {
            RowsInput::Matrix(a_mat) if !blocked => self.solve_dense(m, &chol, a_mat, b)?,
            _ => self.solve_blocks(blocks, m, &chol, b)?,
        };
        self.solution.tmp_u.copy_from(&self.solution.reaction);
        chol.solve_m(&self.mass.diag, &mut self.solution.tmp_u);
        self.solution.udot.copy_from(&self.solution.a_free);
        self.solution.udot += &self.solution.tmp_u;
        if !self.solution.udot.iter().all(|v| v.is_finite()) {
            return Err(ReactionError::NonFinite { quantity: "u̇" });
        }
        self.store_cholesky(chol);
        Ok(stats)
    }

    /// Keeps `chol` as the last successful factor; the previous one's storage becomes the spare.
    /// (A diagonal `M` has no factor to keep.)
    pub(crate) fn store_cholesky(&mut self, chol: MassFactor<U>) {
        let MassFactor::Dense(chol) = chol else { return };
        if let Some(old) = self.mass.chol.replace(chol) {
            self.mass.spare = Some(old.unpack_dirty());
        }
    }

    /// `u̇` of the last successful [`solve`](Self::solve).
    pub fn udot(&self) -> &OVector<f64, U> {
        &self.solution.udot
    }
    /// The generalized reaction `A'λ` (unique, whatever the rank).
    pub fn reaction(&self) -> &OVector<f64, U> {
        &self.solution.reaction
    }
    /// `λ` (first `rows()` entries; a basic solution: zero outside the pivot rows when rank-deficient).
    pub fn lambda(&self) -> &OVector<f64, C> {
        &self.solution.lambda
    }
    /// Free accelerations `a = M⁻¹F`.
    pub fn free_acceleration(&self) -> &OVector<f64, U> {
        &self.solution.a_free
    }
    /// `c = b − A a` (first `rows()` entries).
    pub fn c(&self) -> &OVector<f64, C> {
        &self.solution.c
    }
    /// `G = A M⁻¹ A'` (leading `rows() × rows()` block).
    pub fn g(&self) -> &OMatrix<f64, C, C> {
        &self.gram.g
    }
    /// The rank decision [`ReactionMethod::Auto`](super::ReactionMethod::Auto) remembers from the
    /// last call.
    pub fn pivot_memory(&self) -> &PivotMemory {
        &self.memory.all_rows
    }
    /// The rank decision block `k` of the last [`solve_in_blocks`](Self::solve_in_blocks)
    /// remembers: its pivot order (indices into the block's rows) and rank; `None` when it
    /// remembers none (a block of one row solved by division, or of more than
    /// [`REMEMBERED_ROWS`](super::REMEMBERED_ROWS) rows).
    pub fn block_decision(&self, k: usize) -> Option<(Vec<usize>, usize)> {
        self.memory.blocks.get(k).and_then(PivotMemory::decision)
    }
    /// Rows of the last call.
    pub fn rows(&self) -> usize {
        self.solution.rows
    }
    /// The Cholesky factor of `M` from the last successful call (`None` with `diagonal_mass`,
    /// which divides instead).
    pub fn mass_cholesky(&self) -> Option<&Cholesky<f64, U>> {
        self.mass.chol.as_ref()
    }
}

fn all_finite<R: Dim, C: Dim>(a: &OMatrix<f64, R, C>, rows: usize) -> bool
where
    DefaultAllocator: Allocator<R, C>,
{
    (0..a.ncols()).all(|j| (0..rows).all(|i| a[(i, j)].is_finite()))
}
