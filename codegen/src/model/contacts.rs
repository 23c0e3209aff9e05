//! `[[contacts]]` (constraints that hold or release together) and the `[[reactions]]` that
//! act at them.

use std::collections::HashMap;

use toml::Spanned;

use super::ir::{ConstraintDef, ContactDef, ReactionDef};
use super::lowerer::Lowerer;
use super::raw::{RawContact, RawReaction};
use super::scope::Allowed;
use crate::expr::{Value, Var};

/// What a contact does when its gap closes.
struct ImpactLaw {
    restitution: f64,
    closes: Vec<usize>,
    capture_velocity: Option<f64>,
}

impl Lowerer<'_> {
    /// The contacts; each constraint belongs to at most one, so that releasing a contact is
    /// well defined.
    pub(crate) fn contacts(
        &mut self,
        raw: &[Spanned<RawContact>],
        constraints: &[ConstraintDef],
    ) -> Vec<ContactDef> {
        let mut contacts: Vec<ContactDef> = Vec::new();
        let mut owner: HashMap<usize, String> = HashMap::new();
        for c in raw {
            let c = c.get_ref();
            let cname = c.name.get_ref().clone();
            self.valid_identifier(&cname, c.name.span());
            if contacts.iter().any(|d| d.name == cname) {
                self.error(format!("contact `{cname}` is declared twice"), c.name.span(), None);
            }
            let idx =
                self.constraint_list(constraints, &c.constraints, &format!("contact `{cname}`"));
            for (&i, name) in idx.iter().zip(&c.constraints) {
                if let Some(other) = owner.insert(i, cname.clone()) {
                    self.error(
                        format!(
                            "constraint `{}` belongs to contacts `{other}` and `{cname}`",
                            name.get_ref()
                        ),
                        name.span(),
                        Some("each constraint belongs to at most one contact"),
                    );
                }
            }
            if c.constraints.is_empty() {
                self.error(format!("contact `{cname}` has no constraints"), c.name.span(), None);
            }
            let gap =
                c.gap.as_ref().and_then(|g| self.scalar(g, Allowed::NoVelocity, "a gap function"));
            if let (Some(id), Some(g)) = (gap, &c.gap) {
                // Such a gap never closes with the motion: its contact cannot act, and a body
                // would pass through where the contact was meant to stop it.
                if !self.graph.depends(id).q {
                    self.error(
                        format!(
                            "the gap of contact `{cname}` does not depend on the coordinates: it \
                             cannot close or open as the system moves"
                        ),
                        g.span(),
                        Some(
                            "a gap is the distance between the contact's surfaces as a function \
                             of the coordinates, e.g. `y - r` for a ball of radius r above the \
                             floor y = 0",
                        ),
                    );
                }
            }
            let impact = self.impact_law(c, &cname, &idx, constraints);
            contacts.push(ContactDef {
                name: cname,
                constraints: idx,
                gap,
                gap_rate: None,
                restitution: impact.restitution,
                closes: impact.closes,
                capture_velocity: impact.capture_velocity,
            });
        }
        contacts
    }

    /// The impact law of contact `cname` (constraints `idx`): `restitution`, `closes` and
    /// `capture_velocity`, which only a contact with a gap can use (only a gap closes).
    fn impact_law(
        &mut self,
        c: &RawContact,
        cname: &str,
        idx: &[usize],
        constraints: &[ConstraintDef],
    ) -> ImpactLaw {
        let mut law = ImpactLaw { restitution: 0.0, closes: idx.to_vec(), capture_velocity: None };
        if c.gap.is_none() {
            let keys = [
                ("restitution", c.restitution.as_ref().map(|v| v.span())),
                ("closes", c.closes.as_ref().map(|v| v.span())),
                ("capture_velocity", c.capture_velocity.as_ref().map(|v| v.span())),
            ];
            for (key, span) in keys {
                if let Some(span) = span {
                    self.error(
                        format!("contact `{cname}` has `{key}` but no `gap`"),
                        span,
                        Some("an impact happens where a gap closes: declare the contact's `gap`"),
                    );
                }
            }
            return law;
        }
        if let Some(e) = &c.restitution {
            let v = *e.get_ref();
            if (0.0..=1.0).contains(&v) {
                law.restitution = v;
            } else {
                self.error(
                    format!("restitution of contact `{cname}` is {v}, outside [0, 1]"),
                    e.span(),
                    Some("Newton's coefficient: 0 is plastic (the contact is captured), 1 elastic"),
                );
            }
        }
        if let Some(v) = &c.capture_velocity {
            let x = *v.get_ref();
            if x.is_finite() && x >= 0.0 {
                law.capture_velocity = Some(x);
            } else {
                self.error(
                    format!("capture_velocity of contact `{cname}` is {x}"),
                    v.span(),
                    Some("a speed: finite and at least 0"),
                );
            }
        }
        if let Some(list) = &c.closes {
            let closes = self.constraint_list(
                constraints,
                list.get_ref(),
                &format!("`closes` of contact `{cname}`"),
            );
            let mut own = true;
            for (i, name) in closes.iter().zip(list.get_ref()) {
                if !idx.contains(i) {
                    own = false;
                    self.error(
                        format!("constraint `{}` is not one of contact `{cname}`", name.get_ref()),
                        name.span(),
                        Some("a contact closes with some or all of its own constraints"),
                    );
                }
            }
            if list.get_ref().is_empty() {
                self.error(
                    format!("`closes` of contact `{cname}` is empty"),
                    list.span(),
                    Some("leave `closes` out to impose all of the contact's constraints"),
                );
            } else if own && closes.len() == list.get_ref().len() {
                law.closes = closes;
            }
        }
        law
    }

    /// The reactions: the force of a contact while a given subset of its constraints is active.
    /// A reaction whose contact, `at` or `direction` has errors is left out: it cannot be built,
    /// and its errors already stop the model.
    pub(crate) fn reactions(
        &mut self,
        raw: &[Spanned<RawReaction>],
        constraints: &[ConstraintDef],
        contacts: &[ContactDef],
    ) -> Vec<ReactionDef> {
        let mut reactions: Vec<ReactionDef> = Vec::new();
        for r in raw {
            if let Some(reaction) = self.reaction(r.get_ref(), constraints, contacts, &reactions) {
                reactions.push(reaction);
            }
        }
        reactions
    }

    /// One reaction, after the `earlier` ones.
    fn reaction(
        &mut self,
        r: &RawReaction,
        constraints: &[ConstraintDef],
        contacts: &[ContactDef],
        earlier: &[ReactionDef],
    ) -> Option<ReactionDef> {
        let rname = r.name.get_ref().clone();
        self.valid_identifier(&rname, r.name.span());
        // A reaction is a name in its own `holds` condition, so it must not shadow another name.
        if self.names.contains_key(&rname) || earlier.iter().any(|d| d.name == rname) {
            self.error(format!("`{rname}` is declared twice"), r.name.span(), Some("reaction names share the namespace of parameters, coordinates, velocities and definitions"));
        }
        let Some(contact) = contacts.iter().position(|c| &c.name == r.contact.get_ref()) else {
            let names: Vec<String> = contacts.iter().map(|c| c.name.clone()).collect();
            self.error(
                format!("reaction `{rname}` names an unknown contact `{}`", r.contact.get_ref()),
                r.contact.span(),
                Some(&format!("the contacts are: {}", names.join(", "))),
            );
            return None;
        };
        let idx = self.constraint_list(constraints, &r.constraints, &format!("reaction `{rname}`"));
        for (i, name) in idx.iter().zip(&r.constraints) {
            if !contacts[contact].constraints.contains(i) {
                self.error(
                    format!(
                        "constraint `{}` is not one of contact `{}`",
                        name.get_ref(),
                        contacts[contact].name
                    ),
                    name.span(),
                    None,
                );
            }
        }
        let at = match self.expr(&r.at, Allowed::All)? {
            Value::Vector(v) => v,
            Value::Scalar(s) => vec![s],
            other => {
                self.error(
                    format!("`at` must be a velocity (a vector), found {}", other.describe()),
                    r.at.span(),
                    None,
                );
                return None;
            }
        };
        let direction = match &r.direction {
            None => None,
            Some(d) => match self.expr(d, Allowed::All).and_then(|v| v.flatten())? {
                d if d.len() == at.len() => Some(d),
                d => {
                    self.error(
                        format!(
                            "direction has {} components, the velocity `at` has {}",
                            d.len(),
                            at.len()
                        ),
                        r.direction.as_ref().expect("some").span(),
                        None,
                    );
                    return None;
                }
            },
        };
        // The unknown components as the condition sees them: one magnitude along a direction,
        // else one per component of `at`.
        let own = if direction.is_some() || at.len() == 1 {
            Value::Scalar(self.graph.var(Var::Reaction(0)))
        } else {
            Value::Vector((0..at.len()).map(|j| self.graph.var(Var::Reaction(j))).collect())
        };
        let condition = r.holds.as_ref().and_then(|h| self.condition(h, (&rname, own)));
        Some(ReactionDef { name: rname, contact, constraints: idx, at, direction, condition })
    }
}
