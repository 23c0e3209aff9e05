//! The symbolic core: expression graph, differentiation, parsing, numeric evaluation, and
//! square linear systems solved symbolically.

mod algebra;
mod calls;
pub mod depends;
pub mod diff;
pub mod eval;
pub mod graph;
pub mod linsolve;
pub mod node;
pub mod parse;
pub mod suggest;
pub mod syntax;

pub use eval::Env;
pub use graph::{Graph, OverBudget};
pub use node::{Func, Func2, Node, NodeId, Var};
pub use parse::{parse_condition, parse_expr, ExprError, Scope, Value};
