//! `[quasi_velocities]`: the paper's kinematic form `u = P(t,q) q̇ + h(t,q)`, each `u_k` an
//! expression over `t`, `q`, parameters and the coordinate rates named in `[coordinates]`.
//!
//! The rates the rest of mechgen works with, `q̇ = W u + w`, follow with `W = P⁻¹` and
//! `w = −P⁻¹ h`, solved symbolically (`expr::linsolve`): exact, and free for an identity,
//! permutation or triangular `P`. `P` must be square and must not depend on the rates (linear
//! `u`); it must be nonsingular at the initial state, which `check` verifies with the pivots kept
//! here.

use std::collections::HashMap;
use std::ops::Range;

use toml::Spanned;

use super::lowerer::Lowerer;
use super::raw::{Ordered, RawExpr};
use super::scope::{Allowed, Name};
use crate::expr::linsolve::{self, Structure};
use crate::expr::{NodeId, Var};

/// What the P-form leaves for reports and checks.
#[derive(Clone, Debug)]
pub struct PForm {
    /// The structure of `P`.
    pub structure: Structure,
    /// The elimination's pivots over `t, q, p`: all nonzero where `P` is invertible.
    pub pivots: Vec<NodeId>,
    /// `[quasi_velocities]`, for errors at the initial state.
    pub span: Range<usize>,
    /// `P = ∂u/∂q̇` itself (over `t, q, p`): the energy form's `y = P' ∂T*/∂u`.
    pub p: Vec<Vec<NodeId>>,
}

impl Lowerer<'_> {
    /// The rates `q̇ = P⁻¹ (u − h)` from `[quasi_velocities]` (over `nq` coordinates).
    pub(crate) fn quasi_velocity_rates(
        &mut self,
        qv: &Spanned<Ordered<Spanned<RawExpr>>>,
        nq: usize,
    ) -> Option<(Vec<NodeId>, PForm)> {
        let entries = &qv.get_ref().0;
        let n = entries.len();
        // u_k over the rates, which are the placeholders Var::U(i).
        let mut exprs = Vec::with_capacity(n);
        for (k, e) in entries {
            let x = self.scalar(e, Allowed::Rates, "a quasi-velocity")?;
            let mut linear = true;
            for i in 0..nq {
                let d = self.graph.diff(x, Var::U(i));
                if self.graph.depends(d).u {
                    linear = false;
                }
            }
            if !linear {
                self.error(
                    format!(
                        "quasi-velocity `{}` is not linear in the coordinate rates",
                        k.get_ref()
                    ),
                    e.span(),
                    Some("the paper's form is u = P(t,q) q̇ + h(t,q)"),
                );
                return None;
            }
            exprs.push((x, e.span()));
        }
        if n != nq {
            self.error(
                format!("[quasi_velocities] defines {n} quasi-velocities for {nq} coordinates"),
                qv.span(),
                Some("P must be square (one quasi-velocity per coordinate) to be inverted"),
            );
            return None;
        }
        let p: Vec<Vec<NodeId>> = exprs
            .iter()
            .map(|&(x, _)| (0..nq).map(|i| self.graph.diff(x, Var::U(i))).collect())
            .collect();
        let zero = self.graph.zero();
        let to_zero: HashMap<Var, NodeId> = (0..nq).map(|i| (Var::U(i), zero)).collect();
        // u − h, with the real quasi-velocities now.
        let rhs: Vec<NodeId> = exprs
            .iter()
            .enumerate()
            .map(|(k, &(x, _))| {
                let h = self.graph.substitute(x, &to_zero);
                let u = self.graph.var(Var::U(k));
                self.graph.sub(u, h)
            })
            .collect();
        let structure = Structure::of(&self.graph, &p);
        match linsolve::solve(&mut self.graph, &p, &rhs) {
            Ok((rates, pivots)) => Some((rates, PForm { structure, pivots, span: qv.span(), p })),
            Err(col) => {
                let name = self
                    .names
                    .iter()
                    .find(|(_, (k, _))| matches!(k, Name::Rate(i) if *i == col))
                    .map(|(n, _)| n.clone())
                    .unwrap_or_default();
                self.error(
                    format!("P = ∂u/∂q̇ is singular by structure: no quasi-velocity determines the rate `{name}`"),
                    qv.span(),
                    Some("every coordinate rate must enter some quasi-velocity, independently of the others"),
                );
                None
            }
        }
    }
}
