//! The quantities of the paper derived from a checked model (docs/design/derivation.md#constraints-to-a-b):
//! constraints at velocity level `a(t,q,u)`, `A = ∂a/∂u`, `b = −(∂a/∂q) q̇ − ∂a/∂t`, and for
//! position constraints also `φ` and `∂φ/∂q`.

use crate::expr::{Graph, NodeId, Var};

use crate::blocks::{row_blocks, RowBlock};
use crate::kernel::{kernel_rows, mass_form, KernelRows, MassForm, ModeSystem};
use crate::model::ModelDef;

/// The rows one constraint contributes.
#[derive(Clone, Debug)]
pub struct ConstraintRows {
    /// `a(t,q,u)`: the constraint itself (velocity level) or `φ_q q̇ + φ_t` (position level).
    pub velocity_form: Vec<NodeId>,
    /// `A`, one row per scalar constraint, `n` columns.
    pub a: Vec<Vec<NodeId>>,
    /// `b` of `A u̇ = b`.
    pub b: Vec<NodeId>,
    /// `φ(t,q)` (empty for velocity constraints).
    pub phi: Vec<NodeId>,
    /// `∂φ/∂q`, `nq` columns.
    pub phi_q: Vec<Vec<NodeId>>,
}

/// Everything derived from a model, per constraint and per reaction (modes select and
/// concatenate them).
pub struct Derivatives {
    pub constraints: Vec<ConstraintRows>,
    /// Per reaction: its columns of `H`, each of length `n`: `(∂v_P/∂u)'` (one column per
    /// component) for free components, `(∂v_P/∂u)' d` along a direction.
    pub reaction_columns: Vec<Vec<Vec<NodeId>>>,
    /// Per mode: `(reaction, g)` for each active reaction with a condition, `g` over
    /// `Var::Reaction(i)` with `i` the column of the component in the mode's `H`.
    pub mode_conditions: Vec<Vec<(usize, NodeId)>>,
    /// How `M⁻¹` is applied symbolically, if it can be (diagonal or constant `M`).
    pub mass_form: Option<MassForm>,
    /// Per mode: its reaction kernel (with `mass_form` only).
    pub kernel: Vec<Option<KernelRows>>,
    /// Per mode: the blocks of its rows that `G` does not couple ([`crate::blocks`]).
    pub blocks: Vec<Vec<RowBlock>>,
}

/// The rows of one mode: its constraints' quantities concatenated in mode order, its reactions'
/// columns of `H`, its conditions.
pub struct ModeRows {
    pub a: Vec<Vec<NodeId>>,
    pub b: Vec<NodeId>,
    /// Velocity forms `a(t,q,u)`.
    pub vf: Vec<NodeId>,
    pub phi: Vec<NodeId>,
    pub phi_q: Vec<Vec<NodeId>>,
    /// `H`, `n` rows, one column per unknown reaction component.
    pub h: Vec<Vec<NodeId>>,
    pub conditions: Vec<(usize, NodeId)>,
    /// `G`, `c`, `M⁻¹F`, `M⁻¹A'` built symbolically (diagonal or constant `M`).
    pub kernel: Option<KernelRows>,
    /// The blocks of the rows that `G` does not couple.
    pub blocks: Vec<RowBlock>,
}

impl ModeRows {
    /// The blocks the runtime solves one by one (`ModeInfo::blocks`): all of them when there
    /// are two or more, or one the runtime factors in band storage (large, of small bandwidth:
    /// `mechgen_runtime::reaction::takes_band`); none for another single block, which is the dense solve.
    pub fn solved_blocks(&self) -> &[RowBlock] {
        if self.blocks.len() >= 2
            || self.blocks.first().is_some_and(|b| {
                mechgen_runtime::reaction::takes_band_shape(b.rows.len(), b.bandwidth)
            })
        {
            &self.blocks
        } else {
            &[]
        }
    }
}

impl Derivatives {
    /// How many matrix entries the generated code computes (structural zeros not counted):
    /// every mode's rows of `A`, `b`,
    /// `φ`, `∂φ/∂q`, its columns of `H`, and its reaction kernel. Counted without building
    /// [`ModeRows`], so that a model too large to emit is refused cheaply.
    pub fn emitted_entries(&self, model: &ModelDef) -> usize {
        // Structural zeros are not computed: only the entries that are not the node 0 count.
        let g = &model.graph;
        let nonzero = |row: &[NodeId]| row.iter().filter(|&&x| !g.is_zero(x)).count();
        let rows = |m: &[Vec<NodeId>]| m.iter().map(|r| nonzero(r)).sum::<usize>();
        let mut total = 0usize;
        for (k, m) in model.modes.iter().enumerate() {
            for &c in &m.constraints {
                let d = &self.constraints[c];
                total = total.saturating_add(
                    rows(&d.a) + d.b.len() + d.velocity_form.len() + d.phi.len() + rows(&d.phi_q),
                );
            }
            total = total
                .saturating_add(m.reactions.iter().map(|&r| rows(&self.reaction_columns[r])).sum());
            if let Some(r) = &self.kernel[k] {
                total = total.saturating_add(rows(&r.g) + r.c.len() + r.a_free.len() + rows(&r.k));
            }
        }
        total
    }

    /// Per mode of `model`, its rows.
    pub fn mode_rows(&self, model: &ModelDef) -> Vec<ModeRows> {
        let n = model.velocities.len();
        model
            .modes
            .iter()
            .enumerate()
            .map(|(k, m)| {
                let mut r = ModeRows {
                    a: vec![],
                    b: vec![],
                    vf: vec![],
                    phi: vec![],
                    phi_q: vec![],
                    h: vec![vec![]; n],
                    conditions: self.mode_conditions[k].clone(),
                    kernel: self.kernel[k].clone(),
                    blocks: self.blocks[k].clone(),
                };
                for &re in &m.reactions {
                    for col in &self.reaction_columns[re] {
                        for (j, &x) in col.iter().enumerate() {
                            r.h[j].push(x);
                        }
                    }
                }
                for &c in &m.constraints {
                    let d = &self.constraints[c];
                    r.a.extend(d.a.iter().cloned());
                    r.b.extend(d.b.iter().cloned());
                    r.vf.extend(d.velocity_form.iter().cloned());
                    r.phi.extend(d.phi.iter().cloned());
                    r.phi_q.extend(d.phi_q.iter().cloned());
                }
                r
            })
            .collect()
    }
}

/// The total time derivative along the motion with `u` frozen: `(∂e/∂q) q̇ + ∂e/∂t`.
fn along_motion(g: &mut Graph, e: NodeId, rates: &[NodeId]) -> NodeId {
    let mut terms = Vec::new();
    for (i, &r) in rates.iter().enumerate() {
        // Most coordinates are not in `e` (a constraint of one body of many): skip their zeros.
        let d = g.diff(e, Var::Q(i));
        if !g.is_zero(d) {
            terms.push(g.mul(d, r));
        }
    }
    terms.push(g.diff(e, Var::Time));
    g.sum(&terms)
}

pub fn derive(model: &mut ModelDef) -> Derivatives {
    let n = model.velocities.len();
    let nq = model.coordinates.len();
    let rates = model.rates.clone();
    let g = &mut model.graph;
    let constraints: Vec<ConstraintRows> = model
        .constraints
        .iter()
        .map(|c| {
            let (phi, phi_q, velocity_form) = if c.position {
                let phi_q: Vec<Vec<NodeId>> = c
                    .rows
                    .iter()
                    .map(|&p| (0..nq).map(|i| g.diff(p, Var::Q(i))).collect())
                    .collect();
                let vf = c.rows.iter().map(|&p| along_motion(g, p, &rates)).collect();
                (c.rows.clone(), phi_q, vf)
            } else {
                (Vec::new(), Vec::new(), c.rows.clone())
            };
            let a: Vec<Vec<NodeId>> = velocity_form
                .iter()
                .map(|&r| (0..n).map(|j| g.diff(r, Var::U(j))).collect())
                .collect();
            let b = velocity_form
                .iter()
                .map(|&r| {
                    let d = along_motion(g, r, &rates);
                    g.neg(d)
                })
                .collect();
            ConstraintRows { velocity_form, a, b, phi, phi_q }
        })
        .collect();
    // The normal velocity of a contact, which an impact reverses (docs/design/variable-structure.md#impacts).
    for c in &mut model.contacts {
        c.gap_rate = c.gap.map(|gap| along_motion(g, gap, &rates));
    }
    let reaction_columns = model
        .reactions
        .iter()
        .map(|r| {
            // Partial velocities ∂v_P[k]/∂u_j.
            let partial: Vec<Vec<NodeId>> =
                r.at.iter().map(|&v| (0..n).map(|j| g.diff(v, Var::U(j))).collect()).collect();
            match &r.direction {
                None => partial,
                Some(d) => {
                    let col = (0..n)
                        .map(|j| {
                            let terms: Vec<NodeId> =
                                partial.iter().zip(d).map(|(p, &dk)| g.mul(p[j], dk)).collect();
                            g.sum(&terms)
                        })
                        .collect();
                    vec![col]
                }
            }
        })
        .collect();
    let mode_conditions = model
        .modes
        .iter()
        .map(|m| {
            let mut offset = 0;
            let mut out = Vec::new();
            for &r in &m.reactions {
                let def = &model.reactions[r];
                if let Some(c) = def.condition {
                    let map = (0..def.columns())
                        .map(|j| (Var::Reaction(j), g.var(Var::Reaction(offset + j))))
                        .collect();
                    out.push((r, g.substitute(c, &map)));
                }
                offset += def.columns();
            }
            out
        })
        .collect();
    let mode_a: Vec<Vec<Vec<NodeId>>> = model
        .modes
        .iter()
        .map(|m| m.constraints.iter().flat_map(|&c| constraints[c].a.iter().cloned()).collect())
        .collect();
    let blocks: Vec<Vec<RowBlock>> =
        mode_a.iter().map(|a| row_blocks(&model.graph, &model.mass, a)).collect();
    let form = mass_form(&model.graph, &model.mass);
    let kernel = match form {
        None => vec![None; model.modes.len()],
        Some(form) => {
            let b: Vec<Vec<NodeId>> = model
                .modes
                .iter()
                .map(|m| {
                    m.constraints.iter().flat_map(|&c| constraints[c].b.iter().cloned()).collect()
                })
                .collect();
            let refs: Vec<ModeSystem<'_>> = mode_a
                .iter()
                .zip(&b)
                .zip(&blocks)
                .map(|((a, b), blocks)| (a.as_slice(), b.as_slice(), blocks.as_slice()))
                .collect();
            kernel_rows(&mut model.graph, &model.mass, &model.force, form, &refs)
        }
    };
    Derivatives { constraints, reaction_columns, mode_conditions, mass_form: form, kernel, blocks }
}
