//! `[initial]`: the initial state, which coordinates of it are prescribed (`fixed`), and the
//! initial velocities. Anything not given starts at zero.

use toml::Spanned;

use super::lowerer::Lowerer;
use super::raw::{self, RawInitial};
use super::scope::Allowed;
use crate::expr::NodeId;

/// The initial state of a model, one entry per coordinate or quasi-velocity.
pub(crate) struct InitialValues {
    /// Over parameters only.
    pub(crate) q: Vec<NodeId>,
    pub(crate) fixed: Vec<bool>,
    /// Over `t`, `q` and parameters.
    pub(crate) u: Vec<NodeId>,
}

impl Lowerer<'_> {
    pub(crate) fn initial(
        &mut self,
        raw: Option<&Spanned<RawInitial>>,
        coordinates: &[String],
        velocities: &[String],
    ) -> InitialValues {
        let default_initial = raw::RawInitial::default();
        let init = raw.map_or(&default_initial, |i| i.get_ref());
        let mut fixed = vec![false; coordinates.len()];
        for f in &init.fixed {
            match coordinates.iter().position(|c| c == f.get_ref()) {
                Some(i) => fixed[i] = true,
                None => self.error(
                    format!("`{}` in `fixed` is not a coordinate", f.get_ref()),
                    f.span(),
                    None,
                ),
            }
        }
        let zero = self.graph.zero();
        let mut initial_q = vec![zero; coordinates.len()];
        for (k, v) in &init.q.0 {
            let value = self.scalar(v, Allowed::Params, "an initial coordinate");
            match coordinates.iter().position(|c| c == k.get_ref()) {
                Some(i) => initial_q[i] = value.unwrap_or(zero),
                None => self.error(
                    format!("`{}` in [initial.q] is not a coordinate", k.get_ref()),
                    k.span(),
                    None,
                ),
            }
        }
        let mut initial_u = vec![zero; velocities.len()];
        for (k, v) in &init.u.0 {
            let value = self.scalar(v, Allowed::All, "an initial velocity");
            // Read with every name in scope, so that a velocity gets this error, which says
            // what an initial velocity may use, rather than a bare `cannot be used here`.
            if let Some(x) = value {
                if self.depends_on_u(x) {
                    self.error(
                        "an initial velocity cannot depend on velocities",
                        v.span(),
                        Some("use coordinates, parameters and definitions of them"),
                    );
                }
            }
            match velocities.iter().position(|c| c == k.get_ref()) {
                Some(i) => initial_u[i] = value.unwrap_or(zero),
                None => self.error(
                    format!("`{}` in [initial.u] is not a quasi-velocity", k.get_ref()),
                    k.span(),
                    None,
                ),
            }
        }
        InitialValues { q: initial_q, fixed, u: initial_u }
    }
}
