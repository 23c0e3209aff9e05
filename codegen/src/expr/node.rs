//! The vocabulary of the expression graph: node ids, the inputs ([`Var`]), the functions of the
//! model language ([`Func`], [`Func2`]) and the nodes themselves ([`Node`]), in the canonical
//! form that [`crate::expr::Graph`] keeps them in.

/// The largest `|k|` of a power `x^k` in the graph: 2^20. Larger powers over- or underflow `f64`
/// for every base but ±1 and 0, and the bound keeps `k − 1` (a derivative) and sums of exponents
/// (merged products) in range of `i32`.
pub const MAX_POWI_EXPONENT: i32 = 1 << 20;

/// Index of a node in its [`Graph`](crate::expr::Graph).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub u32);

/// An input of the generated functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Var {
    Time,
    Q(usize),
    U(usize),
    Param(usize),
    /// Component `j` of the physical reaction whose condition is being written (the runtime
    /// solves `H x = A'λ` for these).
    Reaction(usize),
    /// Entry `k` of the matrices inverted at run time
    /// ([`Graph::inverse`](crate::expr::Graph::inverse)): entry `(i, j)` of block `b` is
    /// `Aux(offset_b + i·n_b + j)`.
    Aux(usize),
}

/// Unary functions of the model language.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Func {
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Sinh,
    Cosh,
    Tanh,
    Exp,
    Ln,
    Sqrt,
    Abs,
    /// `sign(x)`: the derivative of `abs`; not in the model language.
    Signum,
}

impl Func {
    pub fn from_name(name: &str) -> Option<Func> {
        Some(match name {
            "sin" => Func::Sin,
            "cos" => Func::Cos,
            "tan" => Func::Tan,
            "asin" => Func::Asin,
            "acos" => Func::Acos,
            "atan" => Func::Atan,
            "sinh" => Func::Sinh,
            "cosh" => Func::Cosh,
            "tanh" => Func::Tanh,
            "exp" => Func::Exp,
            "ln" => Func::Ln,
            "sqrt" => Func::Sqrt,
            "abs" => Func::Abs,
            _ => return None,
        })
    }

    /// The name of the `f64` method that evaluates it.
    pub fn method(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Asin => "asin",
            Func::Acos => "acos",
            Func::Atan => "atan",
            Func::Sinh => "sinh",
            Func::Cosh => "cosh",
            Func::Tanh => "tanh",
            Func::Exp => "exp",
            Func::Ln => "ln",
            Func::Sqrt => "sqrt",
            Func::Abs => "abs",
            Func::Signum => "signum",
        }
    }

    pub fn apply(self, x: f64) -> f64 {
        match self {
            Func::Sin => x.sin(),
            Func::Cos => x.cos(),
            Func::Tan => x.tan(),
            Func::Asin => x.asin(),
            Func::Acos => x.acos(),
            Func::Atan => x.atan(),
            Func::Sinh => x.sinh(),
            Func::Cosh => x.cosh(),
            Func::Tanh => x.tanh(),
            Func::Exp => x.exp(),
            Func::Ln => x.ln(),
            Func::Sqrt => x.sqrt(),
            Func::Abs => x.abs(),
            // `f64::signum(0.0)` is 1; the derivative of |x| at 0 is taken as 0.
            Func::Signum => {
                if x == 0.0 {
                    0.0
                } else {
                    x.signum()
                }
            }
        }
    }
}

/// Binary functions of the model language.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Func2 {
    Atan2,
    Powf,
    Min,
    Max,
}

impl Func2 {
    pub fn method(self) -> &'static str {
        match self {
            Func2::Atan2 => "atan2",
            Func2::Powf => "powf",
            Func2::Min => "min",
            Func2::Max => "max",
        }
    }

    pub fn apply(self, x: f64, y: f64) -> f64 {
        match self {
            Func2::Atan2 => x.atan2(y),
            Func2::Powf => x.powf(y),
            Func2::Min => x.min(y),
            Func2::Max => x.max(y),
        }
    }
}

/// A node. Sums and products are n-ary with operands in canonical (sorted) order.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// A constant, stored by its bits (never `-0.0`, never NaN).
    Const(u64),
    Var(Var),
    /// `Σ cᵢ·xᵢ + c₀`: terms `(coefficient bits, operand)` sorted by operand, and a constant.
    Add(Box<[(u64, NodeId)]>, u64),
    /// `c · Π xᵢ`: factors sorted, none of them a constant, a product or a power of the same base.
    Mul(u64, Box<[NodeId]>),
    /// `x^k`, integer `k ∉ {0, 1}`.
    Pow(NodeId, i32),
    Call(Func, NodeId),
    Call2(Func2, NodeId, NodeId),
}

/// The bits a constant is stored by in a [`Node`].
pub(crate) fn bits(x: f64) -> u64 {
    // One zero, so that `0.0` and `-0.0` hash alike.
    if x == 0.0 {
        0
    } else {
        x.to_bits()
    }
}
