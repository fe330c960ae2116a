//! rotorgen's host-side synthesis: the airframe spec, its validation, and the maths built on it
//! (effectiveness matrix, analysis, and the clarabel reference solutions).
//!
//! Everything here runs on the development machine in f64. Nothing here is compiled for the vehicle.

pub mod acceptance;
pub mod allocation;
pub mod analysis;
pub mod campaign;
pub mod control;
pub mod convex;
pub mod effectiveness;
pub mod estimation;
pub mod experiments;
pub mod linearize;
pub mod model;
pub mod numerics;
pub mod pipeline;
pub mod sim;
pub mod spec;
pub mod validate;
pub mod verify;

pub use analysis::{Analysis, analyse};
pub use effectiveness::effectiveness;
pub use pipeline::{
    DesignedSpec, design, design_accepted, design_tuned, load, load_accepted, load_designed,
    load_str, load_str_designed,
};
pub use spec::{Airframe, LoadedSpec, SpecError};

/// The one rotor-count dispatch: runs `$body` with `$N` a `const usize` equal to `$n` when
/// `$n` is 1 to [`spec::MAX_ROTORS`] (the runtime's const-generic types need the count at
/// compile time), giving `Some(body)`, else `None`.
///
/// ```
/// let squares = synth::with_rotor_count!(6, N => [0u8; N].len() * N);
/// assert_eq!(squares, Some(36));
/// assert_eq!(synth::with_rotor_count!(33, N => N), None);
/// ```
#[macro_export]
macro_rules! with_rotor_count {
    ($n:expr, $N:ident => $body:expr) => {
        $crate::with_rotor_count!(@arms $n, $N, $body,
            1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32)
    };
    (@arms $n:expr, $N:ident, $body:expr, $($k:literal)*) => {
        match $n {
            $($k => {
                #[allow(dead_code)]
                const $N: usize = $k;
                Some($body)
            })*
            _ => None,
        }
    };
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_dispatch_covers_every_supported_rotor_count() {
        for n in 0..=crate::spec::MAX_ROTORS + 1 {
            let got = crate::with_rotor_count!(n, N => N);
            let supported = (1..=crate::spec::MAX_ROTORS).contains(&n);
            assert_eq!(got, supported.then_some(n), "{n} rotors");
        }
    }
}
