//! State estimation from the vehicle's sensors, written once for every airframe: the attitude
//! filter ([`attitude`], seed 002's explicit complementary filter on SO(3) with gyro-bias
//! estimation). Like the control laws: `no_std`, f32, no heap, bounded work per call, and a
//! sample that is not finite is rejected and counted, never propagated.

pub mod attitude;
pub mod position;

#[cfg(test)]
mod test_noise;
