//! The symbolic core: expression graph, differentiation, parsing, numeric evaluation, and
//! square linear systems solved symbolically.

pub mod diff;
pub mod eval;
pub mod graph;
pub mod linsolve;
pub mod parse;
pub mod syntax;

pub use eval::Env;
pub use graph::{Func, Func2, Graph, Node, NodeId, OverBudget, Var};
pub use parse::{parse_condition, parse_expr, ExprError, Scope, Value};
