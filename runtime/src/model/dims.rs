//! The sizes of a model: its four dimensions as values ([`Dims`]) and the storage bound every
//! runtime algorithm needs for them ([`ModelAllocator`]).

use nalgebra::allocator::Allocator;
use nalgebra::Dim;

/// The storage every runtime algorithm needs for a model with coordinate dimension `Q`,
/// velocity dimension `U`, at most `C` constraint rows per mode and state dimension `X = Q + U`.
///
/// A bound `DefaultAllocator: ModelAllocator<Q, U, C, X>` implies all of its supertraits, which
/// keeps the `where` clauses of generic code to one line.
pub trait ModelAllocator<Q: Dim, U: Dim, C: Dim, X: Dim>:
    Allocator<Q>
    + Allocator<U>
    + Allocator<C>
    + Allocator<X>
    + Allocator<U, U>
    + Allocator<C, U>
    + Allocator<U, C>
    + Allocator<C, C>
    + Allocator<C, Q>
    + Allocator<Q, C>
{
}

impl<Q: Dim, U: Dim, C: Dim, X: Dim, T> ModelAllocator<Q, U, C, X> for T where
    T: Allocator<Q>
        + Allocator<U>
        + Allocator<C>
        + Allocator<X>
        + Allocator<U, U>
        + Allocator<C, U>
        + Allocator<U, C>
        + Allocator<C, C>
        + Allocator<C, Q>
        + Allocator<Q, C>
{
}

/// The four dimensions of a model, as values (needed to build `Dyn`-sized storage).
#[derive(Clone, Copy, Debug)]
pub struct Dims<Q, U, C, X> {
    /// Coordinates `q`.
    pub q: Q,
    /// Quasi-velocities `u`.
    pub u: U,
    /// The largest number of constraint rows of any mode (at least 1, so storage is never empty).
    pub c: C,
    /// State `x = (q, u)`, `nq + n`.
    pub x: X,
}
