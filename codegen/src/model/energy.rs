//! The energy form of `[dynamics]`: `M` and `F` derived from the kinetic energy `T*(t,q,u)` in
//! arbitrary linear quasi-velocities (Boltzmann–Hamel, docs/design/derivation.md#energy-form).
//!
//! With `p = ∂T*/∂u`, `M = ∂p/∂u`, the coordinate rates `Y = W u + w`, the columns `X_j = W[:, j]`
//! and `y` the solution of `W' y = p`:
//!
//! `F_j = Q_j − (∂p_j/∂q) Y − ∂p_j/∂t + X_j·∂T*/∂q − y·([X_j, Y] − ∂X_j/∂t)`,
//! `[X_j, Y] = (∂Y/∂q) X_j − (∂X_j/∂q) Y`, `Q_j = X_j·(Q^q − ∂V/∂q) + Q*_j`.
//!
//! It follows from `d/dt p_j = M_j· u̇ + (∂p_j/∂q) q̇ + ∂p_j/∂t`, so `M u̇ = F` holds with the
//! constraint reactions added as usual. `W' y = p` is solved symbolically (`expr::linsolve`):
//! exact, singular only where `W` is, and free for the common cases (identity, permutation,
//! triangular), where the graph's simplification leaves only the substitutions that are needed.

// Index loops mirror the formulas (sums over coordinates and quasi-velocities).
#![allow(clippy::needless_range_loop)]

use crate::expr::linsolve::{self, Structure};
use crate::expr::{Graph, NodeId, Var};

/// How `W' y = p` was solved, for `mechgen check`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WSolve {
    /// Solved (`expr::linsolve`) for a `W` of this structure.
    Solved(Structure),
    /// `[quasi_velocities]` gave `P = W⁻¹`: `y = P' p`, no solve at all.
    FromP,
}

impl WSolve {
    pub fn describe(self) -> &'static str {
        match self {
            WSolve::Solved(Structure::Identity) => "W = I: y = p",
            WSolve::Solved(Structure::Permutation) => "W is a (scaled) permutation: y read off p",
            WSolve::Solved(Structure::Triangular) => "W is triangular: y by substitution",
            WSolve::Solved(Structure::General) => "W general: y by Cramer's rule per block of up to 8, larger state-dependent blocks inverted at run time",
            WSolve::FromP => "u = P q̇ + h given: y = P' p, no solve",
        }
    }
}

/// Why the energy form cannot be derived.
#[derive(Clone, Debug, PartialEq)]
pub enum EnergyError {
    /// `∂²T*/∂u²` depends on `u`: `T*` is not quadratic in the quasi-velocities.
    NotQuadratic { row: usize, col: usize },
    /// `W' y = p` has no structural pivot in column `col`: `W` is singular by structure.
    SingularW { col: usize },
}

/// `M` (`n × n`) and `F` (`n`) of the energy form.
pub struct EnergyForm {
    pub mass: Vec<Vec<NodeId>>,
    pub force: Vec<NodeId>,
    pub w_solve: WSolve,
}

/// Derives `M` and `F` from `T*`, the potential `V`, generalized forces per quasi-velocity
/// `u_forces` (`Q*`, length `n` or empty) and per coordinate `q_forces` (`Q^q`, length `nq` or
/// empty), for rates `Y = W u + w` with `nq = n`; `p_matrix`: `P = W⁻¹` when the model gave it
/// (`[quasi_velocities]`), so that `y = P' p` needs no solve.
pub fn boltzmann_hamel(
    g: &mut Graph,
    kinetic: NodeId,
    potential: Option<NodeId>,
    u_forces: &[NodeId],
    q_forces: &[NodeId],
    rates: &[NodeId],
    p_matrix: Option<&[Vec<NodeId>]>,
) -> Result<EnergyForm, EnergyError> {
    let (nq, n) = (rates.len(), rates.len());
    let p: Vec<NodeId> = (0..n).map(|j| g.diff(kinetic, Var::U(j))).collect();
    let mut mass = vec![vec![g.zero(); n]; n];
    for j in 0..n {
        for k in 0..n {
            let m = g.diff(p[j], Var::U(k));
            if g.depends(m).u {
                return Err(EnergyError::NotQuadratic { row: j, col: k });
            }
            mass[j][k] = m;
        }
    }
    // X_j = ∂Y/∂u_j (the rates are linear in u, checked when they were read).
    let x: Vec<Vec<NodeId>> =
        (0..n).map(|j| rates.iter().map(|&y| g.diff(y, Var::U(j))).collect()).collect();
    let (y, w_solve) = match p_matrix {
        // W' y = p with W = P⁻¹: y = P' p.
        Some(pm) => {
            let y = (0..nq)
                .map(|i| {
                    let terms: Vec<NodeId> = (0..n).map(|k| g.mul(pm[k][i], p[k])).collect();
                    g.sum(&terms)
                })
                .collect();
            (y, WSolve::FromP)
        }
        None => solve_wt(g, &x, &p)?,
    };

    // Applied forces: Q^q − ∂V/∂q, per coordinate.
    let mut qq: Vec<NodeId> =
        (0..nq).map(|i| q_forces.get(i).copied().unwrap_or_else(|| g.zero())).collect();
    if let Some(v) = potential {
        for (i, qi) in qq.iter_mut().enumerate() {
            let dv = g.diff(v, Var::Q(i));
            *qi = g.sub(*qi, dv);
        }
    }
    let dt_dq: Vec<NodeId> = (0..nq).map(|i| g.diff(kinetic, Var::Q(i))).collect();
    // ∂Y_i/∂q_k, shared by every bracket.
    let dy_dq: Vec<Vec<NodeId>> =
        rates.iter().map(|&yi| (0..nq).map(|k| g.diff(yi, Var::Q(k))).collect()).collect();
    let mut force = Vec::with_capacity(n);
    for j in 0..n {
        let mut terms = Vec::new();
        // Q_j = X_j·(Q^q − ∂V/∂q) + Q*_j
        for i in 0..nq {
            terms.push(g.mul(x[j][i], qq[i]));
        }
        if let Some(&qs) = u_forces.get(j) {
            terms.push(qs);
        }
        // − (∂p_j/∂q) Y − ∂p_j/∂t
        for i in 0..nq {
            let d = g.diff(p[j], Var::Q(i));
            let t = g.mul(d, rates[i]);
            terms.push(g.neg(t));
        }
        let dpt = g.diff(p[j], Var::Time);
        terms.push(g.neg(dpt));
        // + X_j·∂T*/∂q
        for i in 0..nq {
            terms.push(g.mul(x[j][i], dt_dq[i]));
        }
        // − y·([X_j, Y] − ∂X_j/∂t)
        for i in 0..nq {
            let mut bracket = Vec::new();
            for k in 0..nq {
                bracket.push(g.mul(dy_dq[i][k], x[j][k]));
                let dx = g.diff(x[j][i], Var::Q(k));
                let t = g.mul(dx, rates[k]);
                bracket.push(g.neg(t));
            }
            let dxt = g.diff(x[j][i], Var::Time);
            bracket.push(g.neg(dxt));
            let b = g.sum(&bracket);
            let t = g.mul(y[i], b);
            terms.push(g.neg(t));
        }
        force.push(g.sum(&terms));
    }
    Ok(EnergyForm { mass, force, w_solve })
}

/// `y` with `W' y = p`, where row `j` of `W'` is `X_j` (`expr::linsolve`: singular only where
/// `W` is).
fn solve_wt(
    g: &mut Graph,
    x: &[Vec<NodeId>],
    p: &[NodeId],
) -> Result<(Vec<NodeId>, WSolve), EnergyError> {
    let kind = WSolve::Solved(Structure::of(g, x));
    let (y, _) = linsolve::solve(g, x, p).map_err(|col| EnergyError::SingularW { col })?;
    Ok((y, kind))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::eval::Env;
    use crate::expr::Func;

    /// The hand check of docs/design/derivation.md#energy-form: a planar body, `q = (x, y, θ)`, body-frame `u = (u1, u2, ω)`,
    /// `T* = m(u1² + u2²)/2 + Jω²/2`, forces `(F1, F2, τ)` per quasi-velocity:
    /// `m u̇1 = F1 + m u2 ω`, `m u̇2 = F2 − m u1 ω`, `J ω̇ = τ`.
    #[test]
    fn planar_body_in_body_frame_velocities() {
        let mut g = Graph::new();
        let th = g.var(Var::Q(2));
        let (u1, u2, w) = (g.var(Var::U(0)), g.var(Var::U(1)), g.var(Var::U(2)));
        let (m, j) = (g.var(Var::Param(0)), g.var(Var::Param(1)));
        let (c, s) = (g.call(Func::Cos, th), g.call(Func::Sin, th));
        let (u1c, u2s, u1s, u2c) = (g.mul(u1, c), g.mul(u2, s), g.mul(u1, s), g.mul(u2, c));
        let rates = vec![g.sub(u1c, u2s), g.add(u1s, u2c), w];
        let half = g.constant(0.5);
        let (a, b, cc) = (g.mul(u1, u1), g.mul(u2, u2), g.mul(w, w));
        let ab = g.add(a, b);
        let t1 = g.product(&[half, m, ab]);
        let t2 = g.product(&[half, j, cc]);
        let kinetic = g.add(t1, t2);
        let forces: Vec<NodeId> = (0..3).map(|i| g.var(Var::Param(2 + i))).collect();
        let e = boltzmann_hamel(&mut g, kinetic, None, &forces, &[], &rates, None).unwrap();
        assert_eq!(e.w_solve, WSolve::Solved(Structure::General));
        let (pm, pj, f1, f2, tau) = (1.7, 0.3, 0.4, -1.1, 0.25);
        let env = Env {
            t: 0.0,
            q: &[0.3, -0.2, 0.9],
            u: &[0.5, -0.8, 1.3],
            p: &[pm, pj, f1, f2, tau],
            r: &[],
        };
        let f = g.eval_many(&e.force, &env);
        let expected = [f1 + pm * -0.8 * 1.3, f2 - pm * 0.5 * 1.3, tau];
        for i in 0..3 {
            assert!(
                (f[i] - expected[i]).abs() < 1e-14,
                "F[{i}] = {}, expected {}",
                f[i],
                expected[i]
            );
        }
        let mm: Vec<f64> = g.eval_many(&e.mass.concat(), &env);
        assert_eq!(mm, vec![pm, 0.0, 0.0, 0.0, pm, 0.0, 0.0, 0.0, pj]);
    }

    /// `u = q̇`: Lagrange's equations; a pendulum in its angle, `T = m l² θ̇²/2`, `V = −m g l cos θ`:
    /// `F = −m g l sin θ`, and `W = I` is recognized.
    #[test]
    fn lagrange_for_identity_w() {
        let mut g = Graph::new();
        let (th, w) = (g.var(Var::Q(0)), g.var(Var::U(0)));
        let half = g.constant(0.5);
        let ww = g.mul(w, w);
        let kinetic = g.product(&[half, ww]);
        let c = g.call(Func::Cos, th);
        let v = g.scale(-9.81, c);
        let e = boltzmann_hamel(&mut g, kinetic, Some(v), &[], &[], &[w], None).unwrap();
        assert_eq!(e.w_solve, WSolve::Solved(Structure::Identity));
        let env = Env { t: 0.0, q: &[0.7], u: &[2.0], p: &[], r: &[] };
        assert!((g.eval_many(&e.force, &env)[0] + 9.81 * 0.7f64.sin()).abs() < 1e-14);
    }

    #[test]
    fn not_quadratic_and_singular_w() {
        let mut g = Graph::new();
        let (q0, u0) = (g.var(Var::Q(0)), g.var(Var::U(0)));
        let cube = g.powi(u0, 3);
        assert_eq!(
            boltzmann_hamel(&mut g, cube, None, &[], &[], &[u0], None).err(),
            Some(EnergyError::NotQuadratic { row: 0, col: 0 })
        );
        let sq = g.mul(u0, u0);
        // Rates (u0, u0): W has a zero column for u1.
        let u1 = g.var(Var::U(1));
        let sq1 = g.mul(u1, u1);
        let t = g.add(sq, sq1);
        let _ = q0;
        assert_eq!(
            boltzmann_hamel(&mut g, t, None, &[], &[], &[u0, u0], None).err(),
            Some(EnergyError::SingularW { col: 1 })
        );
    }
}
