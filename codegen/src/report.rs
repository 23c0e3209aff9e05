//! What `mechgen check` reports about a model: sizes, ranks, sparsity, operation counts, the
//! time of every stage ([`crate::Verified::report`]).

use crate::derive::{Derivatives, ModeRows};
use crate::generated::Generated;
use crate::model::ModelDef;
use crate::timings::Timings;

pub use crate::check::{ModeCheck, RankDecision, ReactionFit, REACTION_FIT_TOL};
pub use crate::expr::linsolve::Structure as PStructure;
pub use crate::kernel::MassForm;
pub use crate::kernel::KERNEL_MAX_ROWS;
pub use crate::model::energy::WSolve;
pub use crate::model::ir::Pruned;

/// What `mechgen check` reports about a model file.
pub struct CheckReport {
    pub name: String,
    pub nq: usize,
    pub n: usize,
    pub params: usize,
    pub modes: Vec<ModeCheck>,
    /// Structural non-zeros of `M` (of `n²`).
    pub m_nonzeros: usize,
    pub reactions: usize,
    pub contacts: usize,
    /// Per mode with declared reactions: how well they produce the constraint force at the
    /// initial state ([`REACTION_FIT_TOL`]).
    pub reaction_fits: Vec<ReactionFit>,
    pub graph_nodes: usize,
    /// The longest chain of operations in the graph.
    pub graph_depth: u32,
    /// Operands of all nodes of the graph.
    pub graph_operands: usize,
    /// Operations of every emitted quantity evaluated as trees (no sharing at all).
    pub ops_tree: u128,
    /// ... with every distinct subexpression once (the graph's sharing).
    pub ops_shared: usize,
    /// ... as emitted: per function after CSE, parameter-only parts hoisted.
    pub ops_emitted: usize,
    pub hoisted: usize,
    pub generated_lines: usize,
    /// What the model's `[scene]` left out.
    pub pruned: Pruned,
    /// Structural zeros of `M` and of every mode's `A` and `H`: known at build time, never computed.
    pub structural_zeros: usize,
    /// How the reaction kernel applies `M⁻¹` (diagonal or constant `M`); `None`: no kernel, `M`
    /// is factorized at every call by the runtime.
    pub mass_form: Option<MassForm>,
    /// Energy form: how `W' y = ∂T*/∂u` was solved; `None`: explicit `mass` and `force`.
    pub energy: Option<WSolve>,
    /// `[quasi_velocities]`: the structure of `P` (`W = P⁻¹` solved symbolically); `None`:
    /// rates given in `[coordinates]`.
    pub p_form: Option<PStructure>,
    /// Sizes of the matrices inverted numerically at every call (coupled blocks of `P` or `W'`
    /// larger than Cramer's rule takes).
    pub run_time_inverses: Vec<usize>,
    /// The time of every stage.
    pub timings: Timings,
}

pub(crate) fn report(
    model: &ModelDef,
    derivatives: &Derivatives,
    rows: &[ModeRows],
    decisions: &[Option<RankDecision>],
    reaction_fits: &[ReactionFit],
    generated: &Generated,
) -> CheckReport {
    let g = &model.graph;
    let mut roots: Vec<crate::expr::NodeId> = model
        .rates
        .iter()
        .chain(model.mass.iter().flatten())
        .chain(&model.force)
        .copied()
        .collect();
    for r in rows {
        roots.extend(
            r.a.iter()
                .flatten()
                .chain(&r.b)
                .chain(&r.phi)
                .chain(r.phi_q.iter().flatten())
                .chain(r.h.iter().flatten()),
        );
    }
    let modes = model
        .modes
        .iter()
        .zip(rows)
        .zip(decisions)
        .map(|((m, r), decision)| ModeCheck {
            name: m.name.clone(),
            rows: r.b.len(),
            rank: decision.as_ref().map(|d| d.rank),
            a_nonzeros: r.a.iter().flatten().filter(|&&x| !g.is_zero(x)).count(),
            implicit: m.implicit,
            kernel: r.kernel.is_some(),
            blocks: r.blocks.len(),
            largest_block: r.blocks.iter().map(|b| b.rows.len()).max().unwrap_or(0),
            band: r
                .solved_blocks()
                .iter()
                .filter(|b| mechgen_runtime::reaction::takes_band_shape(b.rows.len(), b.bandwidth))
                .max_by_key(|b| b.rows.len())
                .map(|b| b.bandwidth),
        })
        .collect();
    CheckReport {
        name: model.name.clone(),
        nq: model.coordinates.len(),
        n: model.velocities.len(),
        params: model.params.len(),
        modes,
        m_nonzeros: model.mass.iter().flatten().filter(|&&x| !g.is_zero(x)).count(),
        reactions: model.reactions.len(),
        contacts: model.contacts.len(),
        reaction_fits: reaction_fits.to_vec(),
        graph_nodes: g.len(),
        graph_depth: g.max_depth(),
        graph_operands: g.operands(),
        ops_tree: crate::check::ops_without_sharing(g, &roots),
        ops_shared: crate::check::ops_with_sharing(g, &roots),
        ops_emitted: generated.ops,
        hoisted: generated.hoisted,
        generated_lines: generated.source.lines().count(),
        pruned: model.pruned.clone(),
        mass_form: derivatives.mass_form,
        energy: model.energy,
        p_form: model.p_form.as_ref().map(|p| p.structure),
        run_time_inverses: g.inverses().iter().map(|b| b.matrix.len()).collect(),
        structural_zeros: model
            .mass
            .iter()
            .flatten()
            .chain(rows.iter().flat_map(|r| r.a.iter().flatten().chain(r.h.iter().flatten())))
            .filter(|&&x| g.is_zero(x))
            .count(),
        timings: generated.timings,
    }
}
