//! Loop bounds of the two builds. By default the loops over the rotors run to the constant `N`
//! and LLVM unrolls them (the fewest instructions, the most flash); with the `compact` feature
//! the bound goes through [`core::hint::black_box`], the optimiser cannot see the trip count,
//! and the loops stay loops, so the code stops growing with the rotor count. Only the loop
//! structure differs, never the order of a floating-point operation, so both builds compute
//! the same results bit for bit (the M4 check compares their outputs word for word).

/// The rotor count `N` as a loop over the rotors sees it: `N` itself by default, hidden from
/// the optimiser in the `compact` build.
#[inline(always)]
pub(crate) fn count<const N: usize>() -> usize {
    opaque(N)
}

/// A loop bound as the loops of rarely taken paths see it: `n` itself by default, hidden from
/// the optimiser in the `compact` build.
#[inline(always)]
pub(crate) fn opaque(n: usize) -> usize {
    #[cfg(feature = "compact")]
    {
        core::hint::black_box(n)
    }
    #[cfg(not(feature = "compact"))]
    {
        n
    }
}

/// Whether the small systems' factorisations run as one straight-line copy per size (1 to 3:
/// counting to a variable size was most of a 3 x 3 factorisation's instructions): by default
/// yes, in the `compact` build no. Only the code's shape differs, never an operation or its
/// order. Used through [`by_small_size!`].
pub(crate) const SMALL_SIZES_UNROLLED: bool = cfg!(not(feature = "compact"));

/// `by_small_size!(k => expr)` evaluates `expr` with `k` a constant 1, 2 or 3 in its own copy
/// when [`SMALL_SIZES_UNROLLED`] (and `k` as it is otherwise). A macro, not a function taking a
/// closure: through a closure LLVM did not specialise the copies (hexa_x's comparison set cost
/// 3,388 instructions a call that way against 3,185).
macro_rules! by_small_size {
    ($k:ident => $body:expr) => {
        if $crate::unroll::SMALL_SIZES_UNROLLED {
            match $k {
                1 => {
                    let $k = 1;
                    $body
                }
                2 => {
                    let $k = 2;
                    $body
                }
                3 => {
                    let $k = 3;
                    $body
                }
                _ => $body,
            }
        } else {
            $body
        }
    };
}
pub(crate) use by_small_size;
