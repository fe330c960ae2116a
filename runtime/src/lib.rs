//! The control laws every rotorgen-generated controller runs, written once: constrained
//! allocation and, so far, the angular-rate loop.
//!
//! `no_std`, no heap, `forbid(unsafe_code)`, no panicking paths, fixed sizes through const
//! generics; f32 on the vehicle (the algorithms are generic over [`real::Real`] so the host can
//! also run them in f64). Airframe-specific numbers are not here: a generated crate computes them offline in
//! f64 and passes them in as constant tables.
//!
//! ```
//! use rotorgen_runtime::allocation::{ActiveSet, AllocatorData, Bounds, allocate};
//! # fn tables() -> AllocatorData<4> { rotorgen_runtime::allocation::AllocatorData::zeroed() }
//! let data: AllocatorData<4> = tables(); // generated: effectiveness, weights, gains
//! let bounds = Bounds { lo: [0.0; 4], hi: [1.0e6; 4] };
//! let mut warm = ActiveSet::new();
//! let result = allocate(&data, &[0.0, 0.0, -10.0, 0.0, 0.0, 0.0], &bounds, &mut warm);
//! assert!(result.u.iter().all(|u| *u >= 0.0 && *u <= 1.0e6));
//! ```

#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod allocation;
pub mod control;
pub mod estimation;
pub mod math;
pub mod real;
pub mod tables;
mod unroll;

/// This crate's version: a generated crate asserts at compile time that it is built against
/// the runtime it was generated for.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
