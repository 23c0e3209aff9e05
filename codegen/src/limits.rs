//! The generator's budget: how large a model it takes, so that a hostile or mistaken model file
//! gets a located error in seconds instead of exhausting the machine. The same limits hold in
//! a build script and in `mechgen check` / `mechgen run FILE`.

/// How deeply operations may nest in one expression: parentheses, brackets, the arguments of
/// a call or a method call, a method call on the result of another, indexing and the operand
/// of a unary minus each add a level. `sin(sin(x))` is 2 levels; a flat sum of any length is 1.
pub const MAX_NESTING: usize = 100;

/// The generator's budget for one model's graph: at most this many nodes ...
pub const MAX_NODES: usize = 1_000_000;
/// ... with at most this many operands in all (the terms of sums, the factors of products,
/// the arguments of calls), the size of the emitted code: emitting it took 0.5 to 2.5 KB per
/// operand (docs/validation.md#hostile-input) ...
pub const MAX_OPERANDS: usize = 2_000_000;
/// ... and no chain of operands longer than this. Differentiation, substitution and emission
/// recurse along such chains; the generator runs them on a thread with a stack sized for it
/// ([`GENERATOR_STACK_BYTES`]).
pub const MAX_DEPTH: u32 = 2_000;

/// Stack of the thread the generator runs on: differentiation,
/// substitution and emission recurse along chains of operations, up to
/// [`MAX_DEPTH`] deep, with frames of a few hundred bytes.
pub const GENERATOR_STACK_BYTES: usize = 256 << 20;

/// The most matrix entries (of `A`, `b`, `φ`, `∂φ/∂q`, `H`, and of each mode's reaction kernel
/// `G`, `c`, `M⁻¹F`, `M⁻¹A'`) the generated code of one model may compute; structural zeros,
/// which it does not compute, are not counted. (A mode of more than 32 rows has no kernel, so
/// that 2,000 redundant constraints are not a symbolic `G` of 4 million entries.)
pub const MAX_EMITTED_ENTRIES: usize = 250_000;

/// The most coordinates, and the most quasi-velocities, of one model: `M` and `A` are stored
/// dense, `n × n` and `m × n`, in the checks at the initial state and in a run (4,000
/// velocities: 128 MB for `M` alone). With the derivation's dependency ranges and the block
/// solve, 1,000 independent pendulums (2,000 coordinates) are checked and emitted in 1.5 s and
/// 275 MB (BENCHMARKS.md#scaling-with-the-constraints).
pub const MAX_DIMENSION: usize = 4_000;

/// The most modes a model may reach by releases and closures from its declared modes: each is
/// generated code (its rows of `A`, `b`, `φ`, `H` and its kernel). `k` contacts that open and
/// close independently reach `2^k` modes; 256 is eight of them.
pub const MAX_MODES: usize = 256;
