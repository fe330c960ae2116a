//! The optional `[aero]` section: the rotor and body aerodynamics beyond the rigid body's linear
//! `body.drag`, all in SI units and all 0 by default (a spec without `[aero]` flies as before).
//!
//! The physics that uses these coefficients is written once, in
//! [`crate::model::Model::derivative`]; here they are only named, bounded and resolved.

use nalgebra::Vector3;

/// The `[aero]` section, resolved (absent fields are 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AeroSpec {
    /// Rotor drag (the H-force) per rotor: the in-plane force opposing the in-plane air
    /// velocity at the hub, N per (rad/s of rotor speed) per (m/s of airspeed). A `[[rotor]]`
    /// table's own `rotor_drag` overrides it for that rotor.
    pub rotor_drag: f64,
    /// Induced-inflow thrust loss per rotor: thrust lost per rad/s of rotor speed per m/s of
    /// air velocity along the thrust axis (climbing into the rotor's own wake), N/(rad/s)/(m/s).
    pub induced_inflow: f64,
    /// Translational lift per rotor: thrust gained per (m/s)^2 of in-plane airspeed while the
    /// rotor turns, N/(m/s)^2.
    pub translational_lift: f64,
    /// Quadratic parasitic drag along body x, y, z: `-c_k v_k |v_k|` on the air-relative body
    /// velocity, N/(m/s)^2.
    pub parasitic_drag: Vector3<f64>,
    /// Blade flapping per rotor: the moment `k w (v_inplane x axis)` of the rotor disc tilting
    /// away from the in-plane airflow, N m per (rad/s) per (m/s).
    pub blade_flapping: f64,
}

impl Default for AeroSpec {
    fn default() -> Self {
        Self::NONE
    }
}

impl AeroSpec {
    /// No aerodynamics beyond `body.drag`: what a spec without `[aero]` means.
    pub const NONE: AeroSpec = AeroSpec {
        rotor_drag: 0.0,
        induced_inflow: 0.0,
        translational_lift: 0.0,
        parasitic_drag: Vector3::new(0.0, 0.0, 0.0),
        blade_flapping: 0.0,
    };

    /// Whether every coefficient is 0.
    pub fn is_none(&self) -> bool {
        *self == Self::NONE
    }
}
