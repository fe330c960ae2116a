//! The control loops, one module per loop. So far: the angular-rate loop.

pub mod rate;
