//! `[outputs]`: named quantities recorded along a trajectory.

use toml::Spanned;

use super::lowerer::Lowerer;
use super::raw::{Ordered, RawExpr};
use super::scope::Allowed;
use crate::expr::{NodeId, Value};

impl Lowerer<'_> {
    /// Outputs: scalars, or vectors written as `name[i]`. Their names become CSV and JSON column
    /// names, so they are plain identifiers too (no commas or quotes to escape), and distinct from
    /// the columns every trajectory has.
    pub(crate) fn outputs(
        &mut self,
        raw: &Ordered<Spanned<RawExpr>>,
        coordinates: &[String],
        velocities: &[String],
    ) -> Vec<(String, NodeId)> {
        let mut outputs: Vec<(String, NodeId)> = Vec::new();
        for (k, v) in &raw.0 {
            self.valid_identifier(k.get_ref(), k.span());
            if outputs
                .iter()
                .any(|(n, _)| n == k.get_ref() || n.starts_with(&format!("{}[", k.get_ref())))
            {
                self.error(format!("output `{}` is declared twice", k.get_ref()), k.span(), None);
            } else if coordinates.contains(k.get_ref())
                || velocities.contains(k.get_ref())
                || k.get_ref() == "t"
            {
                self.error(
                    format!("output `{}` has the name of a coordinate, a velocity or time", k.get_ref()),
                    k.span(),
                    Some("trajectories already have a column of that name; call the output something else"),
                );
            }
            match self.expr(v, Allowed::All) {
                Some(Value::Scalar(s)) => outputs.push((k.get_ref().clone(), s)),
                Some(Value::Vector(xs)) => outputs.extend(
                    xs.iter().enumerate().map(|(i, &x)| (format!("{}[{i}]", k.get_ref()), x)),
                ),
                Some(other) => self.error(
                    format!("an output must be a scalar or a vector, found {}", other.describe()),
                    v.span(),
                    None,
                ),
                None => {}
            }
        }
        outputs
    }
}
