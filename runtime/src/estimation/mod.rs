//! State estimation from the vehicle's sensors, written once for every airframe: the attitude
//! filter ([`attitude`], seed 002's explicit complementary filter on SO(3) with gyro-bias
//! estimation), the position filter ([`position`], a fixed-gain Kalman filter per axis with
//! late fixes replayed from a history) and the [`estimator`] that puts them behind one sample
//! interface. Like the control laws: `no_std`, f32, no heap, bounded work per call, and a
//! sample that is not finite is rejected and counted, never propagated.

pub mod attitude;
pub mod estimator;
pub mod position;

pub use estimator::{
    Estimator, EstimatorConfig, EstimatorCore, EstimatorStatus, PositionFix, Sensors,
};
pub use position::FixOutcome;

#[cfg(test)]
mod test_noise;
