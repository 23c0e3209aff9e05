//! The state vector `x = (q, u)` of the integrator, split into and joined from its parts.

use nalgebra::{DefaultAllocator, OVector};

/// `x = (q, u)` → `q`, `u`.
pub fn split_state<Q: nalgebra::Dim, U: nalgebra::Dim, X: nalgebra::Dim>(
    x: &OVector<f64, X>,
    q: &mut OVector<f64, Q>,
    u: &mut OVector<f64, U>,
) where
    DefaultAllocator: nalgebra::allocator::Allocator<Q>
        + nalgebra::allocator::Allocator<U>
        + nalgebra::allocator::Allocator<X>,
{
    let nq = q.nrows();
    for i in 0..nq {
        q[i] = x[i];
    }
    for i in 0..u.nrows() {
        u[i] = x[nq + i];
    }
}

/// `q`, `u` → `x = (q, u)`.
pub fn join_state<Q: nalgebra::Dim, U: nalgebra::Dim, X: nalgebra::Dim>(
    q: &OVector<f64, Q>,
    u: &OVector<f64, U>,
    x: &mut OVector<f64, X>,
) where
    DefaultAllocator: nalgebra::allocator::Allocator<Q>
        + nalgebra::allocator::Allocator<U>
        + nalgebra::allocator::Allocator<X>,
{
    let nq = q.nrows();
    for i in 0..nq {
        x[i] = q[i];
    }
    for i in 0..u.nrows() {
        x[nq + i] = u[i];
    }
}
