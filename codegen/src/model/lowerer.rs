//! The state of lowering one model file ([`Lowerer`]): the graph being built, the declared names,
//! the definitions read so far and the errors found. `lower` drives it through the sections;
//! every other file of `model` that reads a section adds the methods for it.

use std::collections::HashMap;
use std::ops::Range;

use super::scope::Name;
use crate::diag::Diagnostic;
use crate::expr::{Graph, Value};

/// The state of checking one file. Errors are collected, not returned, so that a file reports
/// all of them at once; a part with errors still yields a placeholder where later parts need one.
pub(crate) struct Lowerer<'s> {
    pub(crate) source: &'s str,
    pub(crate) graph: Graph,
    /// Every declared name (parameters, coordinates, velocities, definitions) and where.
    pub(crate) names: HashMap<String, (Name, Range<usize>)>,
    /// The values of the definitions read so far.
    pub(crate) defs: HashMap<String, Value>,
    pub(crate) diags: Vec<Diagnostic>,
}

impl<'s> Lowerer<'s> {
    /// Lowering of the model file `source`, before its first section.
    pub(crate) fn new(source: &'s str) -> Lowerer<'s> {
        Lowerer {
            source,
            graph: Graph::new(),
            names: HashMap::new(),
            defs: HashMap::new(),
            diags: Vec::new(),
        }
    }

    /// Reports an error at the bytes `span` of the file.
    pub(crate) fn error(
        &mut self,
        message: impl Into<String>,
        span: Range<usize>,
        hint: Option<&str>,
    ) {
        let mut d = Diagnostic::new(message, span);
        d.hint = hint.map(str::to_string);
        self.diags.push(d);
    }
}
