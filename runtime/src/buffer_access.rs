//! The access of generated bodies to the buffers they read and write (through
//! `crate::__private`, no part of the user API).
//!
//! Why: a generated body of a large model indexes its inputs and outputs at thousands of
//! constant positions (`q[1999]`, `qdot[1999]`, an entry of `M` at its offset). On `Dyn`
//! storage each index is a bounds check with its own panic path, and `rustc` spends most of its
//! time on them (the 2,000 pendulums' module: 112 s). Bound once to a slice of exactly the
//! length the body uses ([`entries`], [`entries_mut`]), every later index is below a length
//! LLVM knows, and the checks fold away (20 s).

use nalgebra::storage::{IsContiguous, RawStorageMut};
use nalgebra::{Dim, Matrix};

/// The first `len` entries of `x` (its column-major storage for a matrix).
#[inline(always)]
pub fn entries<T: AsRef<[f64]> + ?Sized>(x: &T, len: usize) -> &[f64] {
    &x.as_ref()[..len]
}

/// The first `len` entries of `x`, to write (its column-major storage for a matrix).
#[inline(always)]
pub fn entries_mut<T: Entries + ?Sized>(x: &mut T, len: usize) -> &mut [f64] {
    &mut x.entries_mut()[..len]
}

/// A buffer whose entries are contiguous: a slice, or a matrix or vector of contiguous storage
/// (every nalgebra matrix that owns its entries).
pub trait Entries {
    fn entries_mut(&mut self) -> &mut [f64];
}

impl Entries for [f64] {
    #[inline(always)]
    fn entries_mut(&mut self) -> &mut [f64] {
        self
    }
}

impl<R: Dim, C: Dim, S: RawStorageMut<f64, R, C> + IsContiguous> Entries for Matrix<f64, R, C, S> {
    #[inline(always)]
    fn entries_mut(&mut self) -> &mut [f64] {
        self.as_mut_slice()
    }
}

/// `[0, 1, …, N − 1]`: the slots of `A` over the row patterns in their own order (generated
/// code writes one body of `A` and `b` through a table of slots, into the packed storage of
/// [`Model::constraint_accel_packed`](crate::Model::constraint_accel_packed) with this one and
/// into the matrix of [`Model::constraint_accel`](crate::Model::constraint_accel) with the
/// entries' offsets).
pub const fn identity_slots<const N: usize>() -> [usize; N] {
    let mut slots = [0; N];
    let mut k = 0;
    while k < N {
        slots[k] = k;
        k += 1;
    }
    slots
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector, Matrix2x3};

    #[test]
    fn entries_are_the_column_major_storage() {
        let mut m = Matrix2x3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0);
        assert_eq!(entries(&m, 3), &[1.0, 4.0, 2.0]);
        entries_mut(&mut m, 6)[3] = 9.0;
        assert_eq!(m[(1, 1)], 9.0);
        let mut d = DMatrix::<f64>::zeros(3, 2);
        entries_mut(&mut d, 6)[1 + 3] = 7.0;
        assert_eq!(d[(1, 1)], 7.0);
        let v = DVector::from_vec(vec![1.0, 2.0]);
        assert_eq!(entries(&v, 2), &[1.0, 2.0]);
        let mut s = [0.0; 4];
        entries_mut(&mut s[..], 2)[1] = 3.0;
        assert_eq!(s, [0.0, 3.0, 0.0, 0.0]);
        assert_eq!(identity_slots::<4>(), [0, 1, 2, 3]);
    }

    #[test]
    #[should_panic]
    fn a_buffer_shorter_than_the_body_is_refused() {
        let v = DVector::from_vec(vec![1.0, 2.0]);
        let _ = entries(&v, 3);
    }
}
