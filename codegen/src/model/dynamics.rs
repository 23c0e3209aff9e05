//! The equations of motion: the rates `q̇ = W u + w` of `[coordinates]` and `M u̇ = F + A'λ`
//! of `[dynamics]`.

use toml::Spanned;

use std::ops::Range;

use super::energy::{boltzmann_hamel, EnergyError, WSolve};
use super::lowerer::Lowerer;
use super::raw::{Ordered, RawDynamics, RawExpr, RawMatrix, RawVector};
use super::scope::Allowed;
use crate::expr::{NodeId, Value, Var};

/// What `[dynamics]` gives: `M`, `F`, the spans checks point at for them, and (energy form) how
/// `W' y = p` was solved.
pub(crate) type Dynamics =
    (Option<Vec<Vec<NodeId>>>, Option<Vec<NodeId>>, (Range<usize>, Range<usize>), Option<WSolve>);

impl Lowerer<'_> {
    /// The rate of each coordinate of `[coordinates]`, which must be linear in the `n`
    /// quasi-velocities (the generated code relies on `q̇ = W(t,q) u + w(t,q)`).
    pub(crate) fn rates(&mut self, coords: &Ordered<Spanned<RawExpr>>, n: usize) -> Vec<NodeId> {
        let mut rates = Vec::new();
        for (k, v) in &coords.0 {
            let Some(r) = self.scalar(v, Allowed::All, "a coordinate rate") else { continue };
            for j in 0..n {
                let d = self.graph.diff(r, Var::U(j));
                if self.depends_on_u(d) {
                    self.error(
                        format!(
                            "the rate of `{}` is not linear in the quasi-velocities",
                            k.get_ref()
                        ),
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
    pub(crate) fn mass(&mut self, m: &Spanned<RawMatrix>, n: usize) -> Option<Vec<Vec<NodeId>>> {
        let rows: Vec<Vec<NodeId>> = match m.get_ref() {
            RawMatrix::One(e) => {
                match self.expr(&Spanned::new(m.span(), e.clone()), Allowed::NoVelocity)? {
                    Value::Matrix(rows) => rows,
                    other => {
                        self.error(
                            format!("mass must be a matrix, found {}", other.describe()),
                            m.span(),
                            Some("write `diag(m, m, J)` or an array of rows"),
                        );
                        return None;
                    }
                }
            }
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
            self.error(
                format!("mass is {shape}, the model has {n} quasi-velocities (needs {n}×{n})"),
                m.span(),
                None,
            );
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
                    self.error(
                        "mass depends on the quasi-velocities",
                        m.span(),
                        Some("M = M(t, q)"),
                    );
                    return None;
                }
            }
        }
        Some(rows)
    }

    /// The force vector: one entry per quasi-velocity. (A wrong length is reported but the
    /// vector kept; the error alone stops the model.)
    pub(crate) fn force(&mut self, f: &Spanned<RawVector>, n: usize) -> Option<Vec<NodeId>> {
        let force = self.vector(f, Allowed::All, "force");
        if let Some(entries) = &force {
            if entries.len() != n {
                self.error(
                    format!(
                        "force has {} entries, the model has {n} quasi-velocities",
                        entries.len()
                    ),
                    f.span(),
                    None,
                );
            }
        }
        force
    }

    /// `M` and `F` from `[dynamics]`, explicit or energy form; the byte spans that checks at the
    /// initial state point at for `M` and for `F`; how `W' y = p` was solved (energy form).
    pub(crate) fn dynamics(
        &mut self,
        d: &Spanned<RawDynamics>,
        rates: &[NodeId],
        n: usize,
        rates_known: bool,
        p_matrix: Option<&[Vec<NodeId>]>,
    ) -> Dynamics {
        let raw = d.get_ref();
        let energy_keys = [
            raw.potential.as_ref().map(|x| x.span()),
            raw.forces.as_ref().map(|x| x.span()),
            raw.coordinate_forces.as_ref().map(|x| x.span()),
        ];
        match (&raw.mass, &raw.force, &raw.kinetic_energy) {
            (Some(m), Some(f), None) => {
                if let Some(span) = energy_keys.iter().flatten().next() {
                    self.error("`potential`, `forces` and `coordinate_forces` belong to the energy form", span.clone(), Some("with `mass` and `force` (explicit form), write every force into `force`"));
                }
                (self.mass(m, n), self.force(f, n), (m.span(), f.span()), None)
            }
            (None, None, Some(t)) => {
                let span = t.span();
                if !rates_known {
                    return (None, None, (span.clone(), span), None);
                }
                match self.energy(raw, t, rates, n, p_matrix) {
                    Some((mass, force, w)) => {
                        (Some(mass), Some(force), (span.clone(), span), Some(w))
                    }
                    None => (None, None, (span.clone(), span), None),
                }
            }
            (_, _, Some(t)) => {
                self.error("[dynamics] has both the energy form (`kinetic_energy`) and the explicit form (`mass`, `force`)", t.span(), Some("keep one: `kinetic_energy` (M and F are derived) or `mass` and `force`"));
                (None, None, (d.span(), d.span()), None)
            }
            (m, f, None) => {
                let missing = if m.is_none() { "mass" } else { "force" };
                let span = m
                    .as_ref()
                    .map(|x| x.span())
                    .or(f.as_ref().map(|x| x.span()))
                    .unwrap_or(d.span());
                let _ = f;
                self.error(format!("[dynamics] has no `{missing}`"), span, Some("write `mass` and `force` (explicit form), or `kinetic_energy` (energy form: M and F are derived)"));
                (None, None, (d.span(), d.span()), None)
            }
        }
    }

    /// The energy form: `T*`, `V`, `Q*`, `Q^q` read, then Boltzmann–Hamel.
    fn energy(
        &mut self,
        raw: &RawDynamics,
        t: &Spanned<RawExpr>,
        rates: &[NodeId],
        n: usize,
        p_matrix: Option<&[Vec<NodeId>]>,
    ) -> Option<(Vec<Vec<NodeId>>, Vec<NodeId>, WSolve)> {
        let kinetic = self.scalar(t, Allowed::All, "kinetic_energy");
        let potential = match &raw.potential {
            Some(v) => Some(self.scalar(v, Allowed::NoVelocity, "potential")?),
            None => None,
        };
        let nq = rates.len();
        let mut u_forces = Vec::new();
        if let Some(f) = &raw.forces {
            u_forces = self.vector(f, Allowed::All, "forces")?;
            if u_forces.len() != n {
                self.error(format!("forces has {} entries, the model has {n} quasi-velocities", u_forces.len()), f.span(), Some("`forces` are per quasi-velocity; per coordinate, write `coordinate_forces`"));
                return None;
            }
        }
        let mut q_forces = Vec::new();
        if let Some(f) = &raw.coordinate_forces {
            q_forces = self.vector(f, Allowed::All, "coordinate_forces")?;
            if q_forces.len() != nq {
                self.error(
                    format!(
                        "coordinate_forces has {} entries, the model has {nq} coordinates",
                        q_forces.len()
                    ),
                    f.span(),
                    None,
                );
                return None;
            }
        }
        let kinetic = kinetic?;
        if nq != n {
            self.error(
                format!("the energy form needs as many coordinates as quasi-velocities (here {nq} and {n})"),
                t.span(),
                Some("W' y = ∂T*/∂u must have a unique solution; add the coordinates, or give `mass` and `force` explicitly"),
            );
            return None;
        }
        match boltzmann_hamel(
            &mut self.graph,
            kinetic,
            potential,
            &u_forces,
            &q_forces,
            rates,
            p_matrix,
        ) {
            Ok(e) => Some((e.mass, e.force, e.w_solve)),
            Err(EnergyError::NotQuadratic { row, col }) => {
                self.error(format!("kinetic_energy is not quadratic in the quasi-velocities: ∂²T*/∂u{row}∂u{col} depends on them"), t.span(), Some("T* = u'M(t,q)u/2 + p0(t,q)'u + T0(t,q)"));
                None
            }
            Err(EnergyError::SingularW { col }) => {
                self.error(format!("the coordinate rates do not determine quasi-velocity {col}: W = ∂q̇/∂u is singular by structure"), t.span(), Some("every quasi-velocity must enter some coordinate rate"));
                None
            }
        }
    }
}
