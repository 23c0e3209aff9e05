//! What an expression depends on ([`Depends`]), kept per node by the graph as it is built.

use super::node::Var;

/// The kinds of input an expression depends on, and the range of the coordinates and of the
/// quasi-velocities among them.
///
/// Why the ranges: differentiation asks `∂e/∂q_i` for every `i`, and in a model of many
/// bodies most constraints and forces involve a few neighbouring coordinates. A derivative
/// with respect to a variable outside `e`'s range is 0 without a visit of `e`
/// ([`Graph::diff`](crate::expr::Graph::diff)), so that the Jacobians of `m` rows over `n`
/// coordinates cost the entries that can be nonzero, not `m · n` traversals.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Depends {
    pub t: bool,
    pub q: bool,
    pub u: bool,
    pub p: bool,
    /// Reaction components.
    pub r: bool,
    /// The smallest and largest `i` of the `Var::Q(i)` it depends on (`(u32::MAX, 0)`: none).
    q_range: (u32, u32),
    /// The same of the `Var::U(j)`.
    u_range: (u32, u32),
}

impl Default for Depends {
    fn default() -> Depends {
        Depends {
            t: false,
            q: false,
            u: false,
            p: false,
            r: false,
            q_range: (u32::MAX, 0),
            u_range: (u32::MAX, 0),
        }
    }
}

impl Depends {
    /// The dependencies of the input `v` alone (not of a `Var::Aux`, which depends on what its
    /// matrix depends on).
    pub(crate) fn of(v: Var) -> Depends {
        let mut d = Depends::default();
        // Indices beyond u32 (never, at MAX_DIMENSION) would only widen the range.
        let at = |i: usize| u32::try_from(i).unwrap_or(u32::MAX);
        match v {
            Var::Time => d.t = true,
            Var::Q(i) => (d.q, d.q_range) = (true, (at(i), at(i))),
            Var::U(j) => (d.u, d.u_range) = (true, (at(j), at(j))),
            Var::Param(_) => d.p = true,
            Var::Reaction(_) => d.r = true,
            // Registered with its matrix's dependencies (see `intern`).
            Var::Aux(_) => unreachable!("Var::Aux depends on what its matrix depends on"),
        }
        d
    }

    /// The dependencies of an expression of two operands with these dependencies.
    pub(crate) fn union(self, o: Depends) -> Depends {
        let span = |a: (u32, u32), b: (u32, u32)| (a.0.min(b.0), a.1.max(b.1));
        Depends {
            t: self.t || o.t,
            q: self.q || o.q,
            u: self.u || o.u,
            p: self.p || o.p,
            r: self.r || o.r,
            q_range: span(self.q_range, o.q_range),
            u_range: span(self.u_range, o.u_range),
        }
    }

    /// Whether an expression with these dependencies may depend on `v`: `false` means
    /// `∂/∂v` is 0. (`Var::Aux` is never ruled out.)
    pub fn may_depend_on(self, v: Var) -> bool {
        let within = |(lo, hi): (u32, u32), i: usize| (lo as usize) <= i && i <= (hi as usize);
        match v {
            Var::Time => self.t,
            Var::Q(i) => self.q && within(self.q_range, i),
            Var::U(j) => self.u && within(self.u_range, j),
            Var::Param(_) => self.p,
            Var::Reaction(_) => self.r,
            Var::Aux(_) => true,
        }
    }

    /// Depends on parameters (or nothing) only: computable once per parameter set.
    pub fn params_only(self) -> bool {
        !self.t && !self.q && !self.u && !self.r
    }
}
