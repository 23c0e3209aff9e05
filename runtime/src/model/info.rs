//! The static description of a model ([`ModelInfo`]): its names, constraints, modes and their row
//! blocks, contacts, reactions, events, invariants and parameters, everything known at build time
//! and not computed per call. It depends on nothing else of the runtime, so that every stage (the
//! reaction solve included) can read it.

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

/// Rows of a mode that `G = A M⁻¹A'` couples only among themselves: `G_ik = 0` for a row `i` of the
/// block and a row `k` outside it, by the structure of `A` and `M` (for every state). Found at
/// build time (docs/design/reactions.md#blocks);
/// [`ReactionSolver::solve_in_blocks`](crate::reaction::ReactionSolver::solve_in_blocks) solves
/// each by itself.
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
    /// column order of [`Model::reaction_basis`](super::Model::reaction_basis) (indices into
    /// [`ModelInfo::reactions`]).
    pub reactions: &'static [usize],
    /// Unknown reaction components of the mode: the sum of the reactions' `columns`.
    pub reaction_columns: usize,
    /// One entry per unilateral condition of the mode, in the order of
    /// [`Model::conditions`](super::Model::conditions): the index of the reaction (into
    /// [`ModelInfo::reactions`]) whose `holds` it is.
    pub conditions: &'static [usize],
    /// `(contact, mode)`: releasing `contact` (removing all its constraints) leads to `mode`.
    /// One entry per contact that has constraints active in this mode.
    pub releases: &'static [(usize, usize)],
    /// `(contact, mode)`: closing `contact` (it has a gap and no constraint active here) with
    /// its [`ContactInfo::closes`] constraints leads to `mode`. One entry per such contact.
    pub closures: &'static [(usize, usize)],
    /// `true` for a mode the generator added because a release or a closure leads to it.
    pub implicit: bool,
    /// `true` if [`Model::kernel_accel`](super::Model::kernel_accel) has a kernel for this mode
    /// (generated code, `M` diagonal or constant).
    pub kernel: bool,
    /// The blocks of the rows that `G` does not couple, ordered by their first row; empty
    /// when not known (a hand-written model): then all rows are solved together.
    pub blocks: &'static [RowBlock],
}

impl ModeInfo {
    /// The entries of the mode's rows of `A` over its blocks' row patterns, all blocks together
    /// ([`Model::constraint_accel_packed`](super::Model::constraint_accel_packed)).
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

/// A quantity the model file declares must hold along the motion (`[[invariants]]`): its value may
/// deviate from its initial value by at most `tolerance`, relative to the initial value's magnitude
/// or, with `absolute`, in the quantity's own units. [`crate::invariants::InvariantCheck`] tracks
/// it.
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
    /// The declared invariants, in the order of [`Model::invariants`](super::Model::invariants).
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
