//! `[[invariants]]`: quantities the model declares must hold along the motion, each a scalar
//! expression with a tolerance on its deviation from the initial value (relative to the initial
//! magnitude, or `absolute`). Invariant names are their own namespace (they never appear in
//! expressions); the runtime's `InvariantCheck` tracks them.

use toml::Spanned;

use super::ir::InvariantDef;
use super::lowerer::Lowerer;
use super::raw::RawInvariant;
use super::scope::Allowed;

impl Lowerer<'_> {
    pub(crate) fn invariants(&mut self, raw: &[Spanned<RawInvariant>]) -> Vec<InvariantDef> {
        let mut invariants: Vec<InvariantDef> = Vec::new();
        let mut names: Vec<&str> = Vec::new();
        for inv in raw {
            let inv = inv.get_ref();
            let name = inv.name.get_ref();
            self.valid_identifier(name, inv.name.span());
            if names.contains(&name.as_str()) {
                self.error(
                    format!("invariant `{name}` is declared twice"),
                    inv.name.span(),
                    Some("invariant names must be unique"),
                );
            }
            names.push(name);
            let tolerance = *inv.tolerance.get_ref();
            let tolerance_ok = tolerance.is_finite() && tolerance > 0.0;
            if !tolerance_ok {
                self.error(
                    format!("the tolerance of invariant `{name}` must be finite and > 0, found {tolerance:?}"),
                    inv.tolerance.span(),
                    Some("the largest allowed deviation from the initial value, e.g. `tolerance = 1e-6` (relative; `absolute = true` for an absolute one)"),
                );
            }
            let absolute = inv.absolute.as_ref().is_some_and(|a| *a.get_ref());
            if let Some(x) = self.scalar(&inv.expr, Allowed::All, "an invariant expression") {
                if tolerance_ok {
                    invariants.push(InvariantDef {
                        name: name.clone(),
                        expr: x,
                        tolerance,
                        absolute,
                        span: inv.expr.span(),
                    });
                }
            }
        }
        invariants
    }
}
