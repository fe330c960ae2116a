//! Gains for the runtime cascade, and the analysis that justifies them: [`design()`] synthesises
//! them (successive loop closure, or LQR), [`chain`] checks each axis on the discrete linear
//! model with motor lag and computation delay.

pub mod backstepping;
pub mod chain;
pub mod design;
pub mod euler_pid;
pub mod fuzzy;
pub mod lqr;
pub mod lti;
pub mod runtime;
pub mod seed_fit;

pub use design::{
    Design, DesignError, RateLimit, Tuning, design, design_tuned, design_tuned_within,
};
pub use runtime::{FlightController, cascade_config};
