//! `[[events]]`: user-declared events, each a zero of a scalar expression. Event names are their
//! own namespace (they never appear in expressions).

use toml::Spanned;

use super::ir::EventDef;
use super::lowerer::Lowerer;
use super::raw::RawEvent;
use super::scope::Allowed;

impl Lowerer<'_> {
    pub(crate) fn events(&mut self, raw: &[Spanned<RawEvent>]) -> Vec<EventDef> {
        let mut events = Vec::new();
        for e in raw {
            let e = e.get_ref();
            self.valid_identifier(e.name.get_ref(), e.name.span());
            if events.iter().any(|d: &EventDef| &d.name == e.name.get_ref()) {
                self.error(
                    format!("event `{}` is declared twice", e.name.get_ref()),
                    e.name.span(),
                    None,
                );
            }
            if let Some(x) = self.scalar(&e.expr, Allowed::All, "an event expression") {
                events.push(EventDef { name: e.name.get_ref().clone(), expr: x, stop: e.stop });
            }
        }
        events
    }
}
