//! The equations of motion: the rates `q̇ = W u + w` of `[coordinates]` and `M u̇ = F + A'λ`
//! of `[dynamics]`.

use toml::Spanned;

use super::lower::Lowerer;
use super::raw::{Ordered, RawExpr, RawMatrix, RawVector};
use super::scope::Allowed;
use crate::expr::{NodeId, Value, Var};

impl Lowerer<'_> {
    /// The rate of each coordinate of `[coordinates]`, which must be linear in the `n`
    /// quasi-velocities (the generated code relies on `q̇ = W(t,q) u + w(t,q)`).
    pub(super) fn rates(&mut self, coords: &Ordered<Spanned<RawExpr>>, n: usize) -> Vec<NodeId> {
        let mut rates = Vec::new();
        for (k, v) in &coords.0 {
            let Some(r) = self.scalar(v, Allowed::All, "a coordinate rate") else { continue };
            for j in 0..n {
                let d = self.graph.diff(r, Var::U(j));
                if self.depends_on_u(d) {
                    self.error(
                        format!("the rate of `{}` is not linear in the quasi-velocities", k.get_ref()),
                        v.span(),
                        Some("rates have the form q̇ = W(t,q) u + w(t,q)"),
                    );
                    break;
                }
            }
            rates.push(r);
        }
        rates
    }

    /// The mass matrix: `n × n`, symmetric, over `t` and `q` only.
    pub(super) fn mass(&mut self, m: &Spanned<RawMatrix>, n: usize) -> Option<Vec<Vec<NodeId>>> {
        let rows: Vec<Vec<NodeId>> = match m.get_ref() {
            RawMatrix::One(e) => match self.expr(&Spanned::new(m.span(), e.clone()), Allowed::NoVelocity)? {
                Value::Matrix(rows) => rows,
                other => {
                    self.error(format!("mass must be a matrix, found {}", other.describe()), m.span(), Some("write `diag(m, m, J)` or an array of rows"));
                    return None;
                }
            },
            RawMatrix::Rows(rows) => {
                let mut out = Vec::new();
                for r in rows {
                    out.push(self.vector(r, Allowed::NoVelocity, "a mass matrix row")?);
                }
                out
            }
        };
        if rows.len() != n || rows.iter().any(|r| r.len() != n) {
            let shape = format!("{}×{}", rows.len(), rows.first().map_or(0, |r| r.len()));
            self.error(format!("mass is {shape}, the model has {n} quasi-velocities (needs {n}×{n})"), m.span(), None);
            return None;
        }
        for (i, row) in rows.iter().enumerate() {
            for (j, &mij) in row.iter().enumerate().take(i) {
                let d = self.graph.sub(mij, rows[j][i]);
                if !self.graph.is_zero(d) {
                    self.error(format!("mass is not symmetric: entry ({i},{j}) differs from ({j},{i})"), m.span(), Some("M is the matrix of the kinetic energy's quadratic form; it is symmetric"));
                    return None;
                }
            }
        }
        // The scope already hides the velocities; this catches anything that slips through.
        for r in &rows {
            for &x in r {
                if self.depends_on_u(x) {
                    self.error("mass depends on the quasi-velocities", m.span(), Some("M = M(t, q)"));
                    return None;
                }
            }
        }
        Some(rows)
    }

    /// The force vector: one entry per quasi-velocity. (A wrong length is reported but the
    /// vector kept; the error alone stops the model.)
    pub(super) fn force(&mut self, f: &Spanned<RawVector>, n: usize) -> Option<Vec<NodeId>> {
        let force = self.vector(f, Allowed::All, "force");
        if let Some(entries) = &force {
            if entries.len() != n {
                self.error(format!("force has {} entries, the model has {n} quasi-velocities", entries.len()), f.span(), None);
            }
        }
        force
    }
}
