//! Number literals of the emitted code, shared by every part of the emitter.

use proc_macro2::{Literal, TokenStream};
use quote::quote;

/// A float literal, with the sign outside so that `-2.5` is a negation of `2.5`, as a Rust parser
/// reads it anyway.
pub(crate) fn lit(x: f64) -> TokenStream {
    // Lowering rejects non-finite constants; should one reach here, it is still valid code.
    if x.is_nan() {
        return quote!(f64::NAN);
    }
    if x.is_infinite() {
        return if x > 0.0 { quote!(f64::INFINITY) } else { quote!(f64::NEG_INFINITY) };
    }
    let l = Literal::f64_unsuffixed(x.abs());
    if x < 0.0 {
        quote!(-#l)
    } else {
        quote!(#l)
    }
}

/// An unsuffixed integer literal (`3`, not `3usize`).
pub(crate) fn idx(i: usize) -> Literal {
    Literal::usize_unsuffixed(i)
}
