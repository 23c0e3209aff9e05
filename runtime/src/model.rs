//! The interface between a model (generated at build time, or later interpreted) and the runtime.
//!
//! Notation follows the paper: coordinates `q` (length `nq`), quasi-velocities `u` (length `n`),
//! `q̇ = W(t,q) u + w(t,q)`, equations of motion `M u̇ = F + A'λ`, constraints at acceleration
//! level `A u̇ = b`.
//!
//! Every size is a nalgebra dimension, so that a generated model uses `Const<N>` (stack storage,
//! no allocation on the hot path) while an interpreted model with sizes known only at run time
//! can use `Dyn` through the same trait.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector};

/// The storage every runtime algorithm needs for a model with coordinate dimension `Q`,
/// velocity dimension `U`, at most `C` constraint rows per mode and state dimension `X = Q + U`.
///
/// A bound `DefaultAllocator: ModelAllocator<Q, U, C, X>` implies all of its supertraits, which
/// keeps the `where` clauses of generic code to one line.
pub trait ModelAllocator<Q: Dim, U: Dim, C: Dim, X: Dim>:
    Allocator<Q>
    + Allocator<U>
    + Allocator<C>
    + Allocator<X>
    + Allocator<U, U>
    + Allocator<C, U>
    + Allocator<U, C>
    + Allocator<C, C>
    + Allocator<C, Q>
    + Allocator<Q, C>
{
}

impl<Q: Dim, U: Dim, C: Dim, X: Dim, T> ModelAllocator<Q, U, C, X> for T where
    T: Allocator<Q>
        + Allocator<U>
        + Allocator<C>
        + Allocator<X>
        + Allocator<U, U>
        + Allocator<C, U>
        + Allocator<U, C>
        + Allocator<C, C>
        + Allocator<C, Q>
        + Allocator<Q, C>
{
}

/// The four dimensions of a model, as values (needed to build `Dyn`-sized storage).
#[derive(Clone, Copy, Debug)]
pub struct Dims<Q, U, C, X> {
    /// Coordinates `q`.
    pub q: Q,
    /// Quasi-velocities `u`.
    pub u: U,
    /// The largest number of constraint rows of any mode (at least 1, so storage is never empty).
    pub c: C,
    /// State `x = (q, u)`, `nq + n`.
    pub x: X,
}

/// Whether a constraint is given at position level `φ(t,q) = 0` or velocity level `a(t,q,u) = 0`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConstraintKind {
    Position,
    Velocity,
}

/// One named constraint of the model file (one or more scalar rows).
#[derive(Clone, Copy, Debug)]
pub struct ConstraintInfo {
    pub name: &'static str,
    pub kind: ConstraintKind,
    pub rows: usize,
}

/// Rows of a mode that `G = A M⁻¹A'` couples only among themselves: `G_ik = 0` for a row `i`
/// of the block and a row `k` outside it, by the structure of `A` and `M` (for every state).
/// Found at build time (docs/design/reactions.md#blocks);
/// [`ReactionSolver::solve_in_blocks`](crate::ReactionSolver::solve_in_blocks) solves each by
/// itself.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RowBlock {
    /// Indices into the mode's rows, ascending.
    pub rows: &'static [usize],
    /// The velocities (columns of `A`) of the component of `M` these rows use, ascending; every
    /// other entry of the rows is a structural zero.
    pub columns: &'static [usize],
    /// Each row's own columns, as offsets (one per row, and the end) into `row_columns`: the
    /// columns of the components of `M` its nonzeros lie in, ascending, which are the columns
    /// where its row of `B' = L⁻¹A'` may be nonzero. Empty when not known: then every row has
    /// all of `columns`.
    pub row_starts: &'static [usize],
    pub row_columns: &'static [usize],
    /// The largest distance, in the order of `rows`, between two rows that share a column:
    /// `G` of the block is zero beyond it, by structure (`rows.len() − 1` when not known).
    pub bandwidth: usize,
}

impl RowBlock {
    /// A block whose rows each may use all of `columns` (no row patterns, full bandwidth).
    pub const fn dense(rows: &'static [usize], columns: &'static [usize]) -> RowBlock {
        RowBlock {
            rows,
            columns,
            row_starts: &[],
            row_columns: &[],
            bandwidth: rows.len().saturating_sub(1),
        }
    }

    /// The columns of the block's `k`-th row, ascending.
    #[inline(always)]
    pub fn row_pattern(&self, k: usize) -> &'static [usize] {
        if self.row_starts.is_empty() {
            self.columns
        } else {
            &self.row_columns[self.row_starts[k]..self.row_starts[k + 1]]
        }
    }

    /// Where the `k`-th row's entries start when all rows' patterns are stored one after the
    /// other ([`pattern_len`](Self::pattern_len) entries in all).
    #[inline(always)]
    pub fn pattern_start(&self, k: usize) -> usize {
        if self.row_starts.is_empty() {
            k * self.columns.len()
        } else {
            self.row_starts[k]
        }
    }

    /// The entries of all rows' patterns together.
    pub fn pattern_len(&self) -> usize {
        self.pattern_start(self.rows.len())
    }
}

/// A named set of active constraints.
#[derive(Clone, Copy, Debug)]
pub struct ModeInfo {
    pub name: &'static str,
    /// Indices into [`ModelInfo::constraints`], in row order.
    pub constraints: &'static [usize],
    /// Rows of `A u̇ = b` (all constraints of the mode).
    pub rows: usize,
    /// Rows of `φ(t,q) = 0` (the position constraints of the mode only).
    pub position_rows: usize,
    /// Reactions whose constraints are exactly the mode's constraints of their contact, in the
    /// column order of [`Model::reaction_basis`] (indices into [`ModelInfo::reactions`]).
    pub reactions: &'static [usize],
    /// Unknown reaction components of the mode: the sum of the reactions' `columns`.
    pub reaction_columns: usize,
    /// One entry per unilateral condition of the mode, in the order of [`Model::conditions`]:
    /// the index of the reaction (into [`ModelInfo::reactions`]) whose `holds` it is.
    pub conditions: &'static [usize],
    /// `(contact, mode)`: releasing `contact` (removing all its constraints) leads to `mode`.
    /// One entry per contact that has constraints active in this mode.
    pub releases: &'static [(usize, usize)],
    /// `(contact, mode)`: closing `contact` (it has a gap and no constraint active here) with
    /// its [`ContactInfo::closes`] constraints leads to `mode`. One entry per such contact.
    pub closures: &'static [(usize, usize)],
    /// `true` for a mode the generator added because a release or a closure leads to it.
    pub implicit: bool,
    /// `true` if [`Model::kernel_accel`] has a kernel for this mode (generated code, `M`
    /// diagonal or constant).
    pub kernel: bool,
    /// The blocks of the rows that `G` does not couple, ordered by their first row; empty
    /// when not known (a hand-written model): then all rows are solved together.
    pub blocks: &'static [RowBlock],
}

impl ModeInfo {
    /// The entries of the mode's rows of `A` over its blocks' row patterns, all blocks together
    /// ([`Model::constraint_accel_packed`]).
    pub fn packed_len(&self) -> usize {
        self.blocks.iter().map(|b| b.pattern_len()).sum()
    }
}

/// How the unknown components of a physical reaction force are described.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReactionKind {
    /// A free 3-vector `R` (three unknowns), e.g. the force of a rolling contact.
    Free,
    /// `R = μ d` along a given direction `d` (one unknown `μ`), e.g. a frictionless contact.
    Direction,
}

/// A physical reaction force (or couple) acting where the velocity `v_P(t,q,u)` is declared; its
/// generalized force is `(∂v_P/∂u)' R` (docs/design/reactions.md#physical-reactions).
#[derive(Clone, Copy, Debug)]
pub struct ReactionInfo {
    pub name: &'static str,
    /// Index into [`ModelInfo::contacts`].
    pub contact: usize,
    pub kind: ReactionKind,
    /// Unknowns: 3 for [`ReactionKind::Free`], 1 for [`ReactionKind::Direction`].
    pub columns: usize,
    /// The constraints whose reaction this force is (indices into [`ModelInfo::constraints`]).
    /// It is active in a mode when exactly these constraints of its contact are active.
    pub constraints: &'static [usize],
    /// Whether it has a unilateral condition (`holds`).
    pub has_condition: bool,
}

/// A group of constraints that hold or release together.
#[derive(Clone, Copy, Debug)]
pub struct ContactInfo {
    pub name: &'static str,
    /// Indices into [`ModelInfo::constraints`].
    pub constraints: &'static [usize],
    /// Whether a gap function is declared (`> 0` when apart; its return to 0 is a closure, an
    /// impact).
    pub has_gap: bool,
    /// Newton's coefficient of restitution `e` of its impacts, `0 ≤ e ≤ 1` (0: plastic).
    pub restitution: f64,
    /// The constraints imposed when it closes (indices into [`ModelInfo::constraints`]; all of
    /// [`Self::constraints`] unless the model file says `closes = [...]`).
    pub closes: &'static [usize],
    /// A closure approaching slower than this is captured (treated as plastic); `None`: the
    /// run's [`SimOptions::capture_velocity`](crate::SimOptions).
    pub capture_velocity: Option<f64>,
}

/// A user-declared event: a zero of an expression over `t, q, u`.
#[derive(Clone, Copy, Debug)]
pub struct EventInfo {
    pub name: &'static str,
    /// Stop the run at this event (otherwise it is only recorded).
    pub stop: bool,
}

/// A quantity the model file declares must hold along the motion (`[[invariants]]`): its value
/// may deviate from its initial value by at most `tolerance`, relative to the initial value's
/// magnitude or, with `absolute`, in the quantity's own units. [`crate::InvariantCheck`] tracks it.
#[derive(Clone, Copy, Debug)]
pub struct InvariantInfo {
    pub name: &'static str,
    /// Finite and `> 0` (checked at build time).
    pub tolerance: f64,
    /// `true`: `|value − initial| <= tolerance`; `false`: `|value − initial| <= tolerance ·
    /// |initial|`, which needs an initial value other than 0.
    pub absolute: bool,
}

/// A run-time parameter with its default from the model file.
#[derive(Clone, Copy, Debug)]
pub struct ParamInfo {
    pub name: &'static str,
    pub default: f64,
}

/// Everything about a model that is known at build time and is not a number crunched per call.
#[derive(Clone, Copy, Debug)]
pub struct ModelInfo {
    pub name: &'static str,
    pub doc: &'static str,
    pub coordinates: &'static [&'static str],
    pub velocities: &'static [&'static str],
    pub parameters: &'static [ParamInfo],
    pub constraints: &'static [ConstraintInfo],
    pub modes: &'static [ModeInfo],
    pub default_mode: usize,
    /// The model file says `default_mode = "auto"`: a run that names no mode starts in the one
    /// [`select_mode`](crate::select_mode) picks from the initial state (`default_mode` is the
    /// first mode then).
    pub default_mode_auto: bool,
    pub outputs: &'static [&'static str],
    /// Per coordinate: `true` if its initial value is prescribed, `false` if it is only a guess
    /// to be corrected by consistent initialization.
    pub fixed_coordinates: &'static [bool],
    pub reactions: &'static [ReactionInfo],
    pub contacts: &'static [ContactInfo],
    pub events: &'static [EventInfo],
    /// The declared invariants, in the order of [`Model::invariants`].
    pub invariants: &'static [InvariantInfo],
    /// The largest [`ModeInfo::reaction_columns`] of any mode.
    pub max_reaction_columns: usize,
    /// `M` is diagonal by structure (known at build time): the reaction solver divides by its
    /// diagonal instead of factorizing it.
    pub mass_diagonal: bool,
}

impl ModelInfo {
    /// The index of the mode called `name`.
    pub fn mode_index(&self, name: &str) -> Option<usize> {
        self.modes.iter().position(|m| m.name == name)
    }
}

/// A mechanical system `M u̇ = F + A'λ`, `A u̇ = b`, `q̇ = W u + w`.
///
/// Functions that fill constraint rows write the rows of the mode's constraints at the top of the
/// output, in mode order, and return how many rows they wrote; rows below are left untouched.
/// No function allocates.
///
/// `Clone + Send`: a batch of runs ([`crate::batch`]) gives each worker thread its own copy of
/// the model, whose parameters it sets case by case.
pub trait Model: Clone + Send
where
    DefaultAllocator: ModelAllocator<Self::Q, Self::U, Self::C, Self::X>,
{
    type Q: Dim;
    type U: Dim;
    type C: Dim;
    type X: Dim;

    fn info(&self) -> &'static ModelInfo;
    fn dims(&self) -> Dims<Self::Q, Self::U, Self::C, Self::X>;

    /// The current value of parameter `index` (order of [`ModelInfo::parameters`]).
    fn param(&self, index: usize) -> f64;
    /// Sets parameter `index` and recomputes everything that depends on parameters only.
    fn set_param(&mut self, index: usize, value: f64);

    /// `q̇ = W(t,q) u + w(t,q)`.
    fn rates(
        &self,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        qdot: &mut OVector<f64, Self::Q>,
    );
    /// The mass matrix `M(t,q)` (symmetric positive definite).
    fn mass(&self, t: f64, q: &OVector<f64, Self::Q>, m: &mut OMatrix<f64, Self::U, Self::U>);

    /// [`mass`](Self::mass) into a buffer that holds zeros at every structural zero of `M`
    /// (a buffer made zero and written by this method only): generated code then skips
    /// zeroing them, which for a model of many bodies is most of the work (`n²` entries for
    /// `n` nonzeros). The default writes all of `M`.
    fn mass_nonzeros(
        &self,
        t: f64,
        q: &OVector<f64, Self::Q>,
        m: &mut OMatrix<f64, Self::U, Self::U>,
    ) {
        self.mass(t, q, m);
    }

    /// [`constraint_accel`](Self::constraint_accel) of `mode` into buffers that hold zeros at
    /// every structural zero of the mode's rows of `A` (made zero and written by this method
    /// for this mode only), as [`mass_nonzeros`](Self::mass_nonzeros). The default writes all
    /// of the rows.
    fn constraint_accel_nonzeros(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        a: &mut OMatrix<f64, Self::C, Self::U>,
        b: &mut OVector<f64, Self::C>,
    ) -> usize {
        self.constraint_accel(mode, t, q, u, a, b)
    }
    /// The diagonal of `M` into `d`, for a model whose `M` is diagonal by structure
    /// ([`ModelInfo::mass_diagonal`]): all that the reaction solve reads of it, without the `n²`
    /// entries of a matrix. `false` when the model does not provide it (the default; generated
    /// and interpreted models do for a diagonal `M`): then callers use [`mass`](Self::mass).
    fn diagonal_mass(
        &self,
        t: f64,
        q: &OVector<f64, Self::Q>,
        d: &mut OVector<f64, Self::U>,
    ) -> bool {
        let _ = (t, q, d);
        false
    }

    /// `A` and `b` of `mode` as the block solve reads them
    /// ([`ReactionSolver::solve_from`](crate::ReactionSolver::solve_from)): each block's rows
    /// over their patterns, block after block ([`ModeInfo::blocks`], [`RowBlock::pattern_start`]),
    /// every one of the [`ModeInfo::packed_len`] entries written (structural zeros included), and
    /// `b` as [`constraint_accel`](Self::constraint_accel) writes it; returns the rows. `None`
    /// when the model does not provide it (the default, and a mode without blocks): then callers
    /// use `constraint_accel`.
    fn constraint_accel_packed(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        a: &mut [f64],
        b: &mut OVector<f64, Self::C>,
    ) -> Option<usize> {
        let _ = (mode, t, q, u, a, b);
        None
    }

    /// The applied and inertial forces `F(t,q,u)`.
    fn force(
        &self,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        f: &mut OVector<f64, Self::U>,
    );

    /// `A(t,q,u)` and `b(t,q,u)` of `A u̇ = b` for `mode`.
    fn constraint_accel(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        a: &mut OMatrix<f64, Self::C, Self::U>,
        b: &mut OVector<f64, Self::C>,
    ) -> usize;

    /// `φ(t,q)` of the mode's position constraints.
    fn position_residual(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        phi: &mut OVector<f64, Self::C>,
    ) -> usize;

    /// `∂φ/∂q` of the mode's position constraints.
    fn position_jacobian(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        jac: &mut OMatrix<f64, Self::C, Self::Q>,
    ) -> usize;

    /// The velocity-level form of every constraint of the mode: `a(t,q,u)` for velocity
    /// constraints, `(∂φ/∂q)(W u + w) + ∂φ/∂t` for position constraints. Its `u`-Jacobian is `A`.
    fn velocity_residual(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        r: &mut OVector<f64, Self::C>,
    ) -> usize;

    /// The `[outputs]` of the model file; `out.len() == info().outputs.len()`.
    fn outputs(
        &self,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        out: &mut [f64],
    );

    /// `H`, whose columns are the generalized forces of the mode's unknown reaction components:
    /// `(∂v_P/∂u)'` (three columns) for a free reaction, `(∂v_P/∂u)' d` for one along `d`, in the
    /// order of [`ModeInfo::reactions`]. `H x = A'λ` gives the physical reactions `x`. Writes the
    /// first `n` rows of the first `reaction_columns` columns of `h` (at least `n × max columns`)
    /// and returns the number of columns.
    fn reaction_basis(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        h: &mut nalgebra::DMatrix<f64>,
    ) -> usize;

    /// The mode's unilateral conditions at reaction components `x` (as solved from `H x = A'λ`),
    /// written as `g ≥ 0` while the condition holds (`a <= b` becomes `g = b − a`). Returns the
    /// number written (= `ModeInfo::conditions.len()`).
    fn conditions(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        x: &[f64],
        g: &mut [f64],
    ) -> usize;

    /// Gap function of every contact (`> 0` apart); `NaN` for a contact without one.
    fn gaps(&self, t: f64, q: &OVector<f64, Self::Q>, g: &mut [f64]);

    /// The rate of every contact's gap, `dg/dt = (∂g/∂q) q̇ + ∂g/∂t` (negative while the contact
    /// approaches; affine in `u`); `NaN` for a contact without a gap. Generated models derive it
    /// symbolically; this default, for hand-written models, takes a central difference of
    /// [`Self::gaps`] along `q̇` (accurate to about `1e-8` relative; it allocates, and is only
    /// called at impacts).
    fn gap_rates(
        &self,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        out: &mut [f64],
    ) {
        let mut qdot = q.clone_owned();
        self.rates(t, q, u, &mut qdot);
        let scale = q.iter().chain(qdot.iter()).fold(1.0f64, |a, v| a.max(v.abs()));
        let h = 1e-6 / scale;
        let mut qa = q.clone_owned();
        let mut qb = q.clone_owned();
        qa.axpy(-h, &qdot, 1.0);
        qb.axpy(h, &qdot, 1.0);
        let mut ga = vec![0.0; out.len()];
        self.gaps(t - h, &qa, &mut ga);
        self.gaps(t + h, &qb, out);
        for (o, a) in out.iter_mut().zip(&ga) {
            *o = (*o - a) / (2.0 * h);
        }
    }

    /// The user-declared event expressions, one per [`ModelInfo::events`].
    fn events(&self, t: f64, q: &OVector<f64, Self::Q>, u: &OVector<f64, Self::U>, e: &mut [f64]);

    /// The declared invariants, one per [`ModelInfo::invariants`]. The default, for models that
    /// declare none (hand-written ones), writes nothing.
    fn invariants(
        &self,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        out: &mut [f64],
    ) {
        let _ = (t, q, u, out);
    }

    /// Initial coordinates from the model file: values for fixed coordinates, guesses for the rest.
    fn initial_coordinates(&self, q: &mut OVector<f64, Self::Q>);
    /// Initial velocities from the model file, evaluated at the (consistent) initial coordinates.
    fn initial_velocities(&self, t: f64, q: &OVector<f64, Self::Q>, u: &mut OVector<f64, Self::U>);

    /// `u̇` and `A'λ` of `mode` through a reaction kernel specialized at build time, where the
    /// model has one ([`ModeInfo::kernel`]): `G = A M⁻¹ A'` and `c = b − A M⁻¹ F` formed from
    /// the structure of `A` and a diagonal or constant `M`, then
    /// [`solve_kernel`](crate::kernel::solve_kernel). Same formula, options and rank decision
    /// as [`ReactionSolver::solve`](crate::ReactionSolver::solve) on `mass`, `force` and
    /// `constraint_accel`. `None`: no kernel for this mode (the default), use the generic solver.
    #[allow(clippy::too_many_arguments)]
    fn kernel_accel(
        &self,
        mode: usize,
        t: f64,
        q: &OVector<f64, Self::Q>,
        u: &OVector<f64, Self::U>,
        ctx: &mut crate::kernel::KernelContext,
        udot: &mut OVector<f64, Self::U>,
        reaction: &mut OVector<f64, Self::U>,
    ) -> Option<Result<crate::ReactionStats, crate::ReactionError>> {
        let _ = (mode, t, q, u, ctx, udot, reaction);
        None
    }
}
