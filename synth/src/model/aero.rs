//! Rotor aerodynamics beyond `ct w^2`: what a rotor moving through the air adds to its thrust
//! and torque. [`super::Model::derivative`] calls [`RotorAero::wrench`] per rotor with the air
//! velocity at its hub; this file holds that one formula and the truth models the simulator can
//! fly instead of the spec's own coefficients ([`TruthAero`]).

use nalgebra::Vector3;

use super::{Model, RotorModel};

/// One rotor's aerodynamic coefficients (`[aero]`, SI units, all 0 by default).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RotorAero {
    /// Rotor drag (H-force), N/(rad/s)/(m/s): in-plane force `-k |w| v_inplane`.
    pub drag: f64,
    /// Induced-inflow thrust loss, N/(rad/s)/(m/s): thrust change `-k |w| v_axial`.
    pub induced_inflow: f64,
    /// Translational lift, N/(m/s)^2: thrust change `+k |v_inplane|^2` while the rotor turns.
    pub translational_lift: f64,
    /// Blade flapping, N m/(rad/s)/(m/s): moment `k |w| (v_inplane x axis)`.
    pub blade_flapping: f64,
}

impl RotorAero {
    /// Whether every coefficient is 0 (the rotor is `ct w^2` alone).
    pub fn is_none(&self) -> bool {
        *self == RotorAero::default()
    }

    /// Force and moment (body FRD, the force acting at the hub) that `rotor`, turning at `w`
    /// rad/s with `health` (0 to 1) of its nominal thrust, gets from moving through the air at
    /// `hub_air` (the hub's velocity relative to the air, body FRD, m/s).
    ///
    /// `v_axial = a . hub_air` is positive when the rotor moves along its thrust (climbing into
    /// its own wake), `v_inplane` the rest. The thrust change never reverses the thrust: at most
    /// all of `ct w^2` is lost.
    pub fn wrench(
        &self,
        rotor: &RotorModel,
        w: f64,
        health: f64,
        hub_air: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let speed = w.abs();
        if speed == 0.0 || health <= 0.0 {
            return (Vector3::zeros(), Vector3::zeros());
        }
        let a = rotor.axis;
        let axial = a.dot(hub_air);
        let in_plane = hub_air - a * axial;
        let thrust = health * rotor.ct * w * w;
        let change = health
            * (self.translational_lift * in_plane.norm_squared()
                - self.induced_inflow * speed * axial);
        let force = a * change.max(-thrust) - in_plane * (health * self.drag * speed);
        let moment = in_plane.cross(&a) * (health * self.blade_flapping * speed);
        (force, moment)
    }
}

/// Which aerodynamics the simulator's truth model carries (`--truth-aero`); the controller is
/// always designed from the spec as written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TruthAero {
    /// What the spec's `[aero]` says (`spec`, the default).
    #[default]
    Spec,
    /// No aerodynamics beyond `body.drag` (`none`).
    None,
    /// A small research quadrotor's measured coefficients scaled to this airframe (`typical`):
    /// per rotor, rotor drag making 10 % of its hover thrust as in-plane force per m/s of
    /// in-plane airspeed, induced inflow losing 20 % of it per m/s of axial airspeed and
    /// translational lift gaining 0.3 % of it per (m/s)^2; parasitic drag 0.2 % of the weight
    /// at 1 m/s on each body axis.
    Typical,
}

/// `typical`'s ratios, per rotor, of its hover thrust: rotor drag per m/s, induced inflow per
/// m/s, translational lift per (m/s)^2; and parasitic drag per (m/s)^2 as a fraction of weight.
pub const TYPICAL_ROTOR_DRAG: f64 = 0.10;
/// See [`TYPICAL_ROTOR_DRAG`].
pub const TYPICAL_INDUCED_INFLOW: f64 = 0.20;
/// See [`TYPICAL_ROTOR_DRAG`].
pub const TYPICAL_TRANSLATIONAL_LIFT: f64 = 0.003;
/// See [`TYPICAL_ROTOR_DRAG`].
pub const TYPICAL_PARASITIC_DRAG: f64 = 0.002;

impl TruthAero {
    /// Every choice, as the CLI spells it.
    pub const NAMES: [&'static str; 3] = ["none", "spec", "typical"];

    /// The choice spelled `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "none" => Some(TruthAero::None),
            "spec" => Some(TruthAero::Spec),
            "typical" => Some(TruthAero::Typical),
            _ => None,
        }
    }

    /// The CLI's spelling.
    pub fn name(self) -> &'static str {
        match self {
            TruthAero::Spec => "spec",
            TruthAero::None => "none",
            TruthAero::Typical => "typical",
        }
    }

    /// `model` (built from the spec) with this choice's aerodynamics in place of its own.
    pub fn apply(self, model: &Model) -> Model {
        let mut m = model.clone();
        match self {
            TruthAero::Spec => {}
            TruthAero::None => {
                m.parasitic_drag = Vector3::zeros();
                for r in &mut m.rotors {
                    r.aero = RotorAero::default();
                }
            }
            TruthAero::Typical => {
                let hover = typical_hover_speeds(model);
                for (r, w) in m.rotors.iter_mut().zip(hover) {
                    let thrust = r.ct * w * w;
                    r.aero = RotorAero {
                        // k w_h = ratio * T_h, so k = ratio * ct * w_h.
                        drag: TYPICAL_ROTOR_DRAG * r.ct * w,
                        induced_inflow: TYPICAL_INDUCED_INFLOW * r.ct * w,
                        translational_lift: TYPICAL_TRANSLATIONAL_LIFT * thrust,
                        blade_flapping: 0.0,
                    };
                }
                let weight = model.mass * model.gravity;
                m.parasitic_drag = Vector3::repeat(TYPICAL_PARASITIC_DRAG * weight);
            }
        }
        m
    }
}

/// Each rotor's hover speed, rad/s: the model's hover trim, else (a frame that cannot trim)
/// the speed at which every rotor carries an equal share of the weight.
fn typical_hover_speeds(model: &Model) -> Vec<f64> {
    if let Some(trim) = model.hover_trim() {
        return trim.rotor_speed;
    }
    let share = model.mass * model.gravity / model.rotor_count().max(1) as f64;
    model.rotors.iter().map(|r| (share / r.ct).sqrt()).collect()
}

/// The drag the model feels near hover, per unit mass, body FRD: what the controller may
/// cancel (`rotorgen_runtime::control::drag::DragModel`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoverDrag {
    /// Linear drag per unit mass, 1/s: body drag, and each rotor's drag (in its plane) and
    /// induced inflow (along its axis) at its hover speed. The body acceleration is
    /// `-linear v_body` for a body moving at `v_body` through still air.
    pub linear: nalgebra::Matrix3<f64>,
    /// Parasitic drag per unit mass along body x, y, z, 1/m.
    pub quadratic: Vector3<f64>,
}

impl HoverDrag {
    /// Whether there is no drag to cancel.
    pub fn is_none(&self) -> bool {
        self.linear.iter().all(|x| *x == 0.0) && self.quadratic.iter().all(|x| *x == 0.0)
    }
}

impl Model {
    /// The model's drag linearised at hover ([`HoverDrag`]); translational lift, a thrust
    /// gain with the square of the airspeed, is left to the loops (it does not oppose the
    /// motion).
    pub fn hover_drag(&self) -> HoverDrag {
        let mass = self.mass.max(f64::MIN_POSITIVE);
        let mut linear = nalgebra::Matrix3::from_diagonal(&self.drag);
        for (r, w) in self.rotors.iter().zip(typical_hover_speeds(self)) {
            let axial = r.axis * r.axis.transpose();
            let in_plane = nalgebra::Matrix3::identity() - axial;
            linear += (in_plane * r.aero.drag + axial * r.aero.induced_inflow) * w.abs();
        }
        HoverDrag {
            linear: linear / mass,
            quadratic: self.parasitic_drag / mass,
        }
    }
}
