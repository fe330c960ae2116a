//! The nonlinear flight-dynamics model of an airframe: one function, [`Model::derivative`],
//! computes the state derivative, and everything else (simulation, trim, linearisation) calls
//! it rather than re-deriving the physics.
//!
//! Frames and signs follow `../shared/conventions.md`: world NED, body FRD, attitude `q` rotates
//! body vectors into the world, rotor `i` makes `F_i = ct_i w_i^2 a_i` and
//! `M_i = r_i x F_i - s_i cm_i w_i^2 a_i`.

mod aero;
mod integrate;

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

pub use aero::{HoverDrag, RotorAero, TruthAero};
pub use integrate::{Rk4Workspace, StageEnvironment, rk4_step, rk4_step_in, rk4_step_into};

use crate::spec::Airframe;

/// One rotor as the model needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct RotorModel {
    /// Hub position from the centre of gravity, body FRD, m.
    pub position: Vector3<f64>,
    /// Thrust coefficient, N/(rad/s)^2.
    pub ct: f64,
    /// Reaction-torque coefficient, N m/(rad/s)^2.
    pub cm: f64,
    /// Unit thrust axis, body FRD.
    pub axis: Vector3<f64>,
    /// `s_i`: +1 ccw, -1 cw.
    pub spin_sign: f64,
    /// Rotor and propeller inertia about the spin axis, kg m^2.
    pub inertia: f64,
    /// Motor time constant, s.
    pub time_constant: f64,
    /// Speed limits, rad/s.
    pub omega_min: f64,
    /// See [`RotorModel::omega_min`].
    pub omega_max: f64,
    /// The rotor's aerodynamics beyond `ct w^2` (all 0 without `[aero]`).
    pub aero: RotorAero,
}

/// The airframe's rigid body and rotors.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Mass, kg.
    pub mass: f64,
    /// Inertia tensor, body FRD, kg m^2.
    pub inertia: Matrix3<f64>,
    /// Its inverse.
    pub inertia_inv: Matrix3<f64>,
    /// Gravity, m/s^2 (along world +z).
    pub gravity: f64,
    /// Linear drag along body x, y, z, N/(m/s), acting on the velocity relative to the air.
    pub drag: Vector3<f64>,
    /// Quadratic parasitic drag along body x, y, z, N/(m/s)^2, on the air-relative velocity.
    pub parasitic_drag: Vector3<f64>,
    /// Rotors in spec order.
    pub rotors: Vec<RotorModel>,
    /// The effectiveness matrix (6 x n) of [`crate::effectiveness()`]: the model's rotor forces
    /// and torques come from it, so the two can never disagree.
    pub effectiveness: nalgebra::DMatrix<f64>,
}

/// The full state.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Position, world NED, m.
    pub position: Vector3<f64>,
    /// Velocity, world NED, m/s.
    pub velocity: Vector3<f64>,
    /// Attitude, body FRD to world NED.
    pub attitude: UnitQuaternion<f64>,
    /// Angular velocity, body FRD, rad/s.
    pub angular_velocity: Vector3<f64>,
    /// Rotor speeds, rad/s (>= 0).
    pub rotor_speed: Vec<f64>,
}

/// Time derivative of a [`State`]; the attitude part is the raw quaternion derivative.
#[derive(Debug, Clone, PartialEq)]
pub struct Derivative {
    /// d position / dt.
    pub position: Vector3<f64>,
    /// d velocity / dt.
    pub velocity: Vector3<f64>,
    /// d q / dt.
    pub attitude: Quaternion<f64>,
    /// d angular velocity / dt.
    pub angular_velocity: Vector3<f64>,
    /// d rotor speed / dt.
    pub rotor_speed: Vec<f64>,
}

impl Derivative {
    /// All zero, for `rotor_count` rotors.
    pub fn zeros(rotor_count: usize) -> Self {
        Self {
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            attitude: Quaternion::new(0.0, 0.0, 0.0, 0.0),
            angular_velocity: Vector3::zeros(),
            rotor_speed: vec![0.0; rotor_count],
        }
    }
}

/// What acts on the vehicle besides its rotors and gravity at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Environment {
    /// External force, world NED, N (e.g. the seed-003 wind `0.5 sin(t)` on each axis).
    pub force: Vector3<f64>,
    /// Air velocity, world NED, m/s (drag acts on the velocity relative to it).
    pub wind: Vector3<f64>,
    /// Angular acceleration added to the body-rate dynamics, rad/s^2 (seed 004's `D_Omega`).
    pub angular_acceleration: Vector3<f64>,
}

/// The state of one rotor's hardware.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RotorHealth {
    /// Works as specified.
    Nominal,
    /// Produces this fraction (0 to 1) of its nominal thrust and reaction torque.
    Degraded(f64),
    /// Lost: no thrust, no drag torque and no angular momentum from the instant it fails, as
    /// when a propeller comes off (it takes its momentum with it) and, for thrust, the bound
    /// on a motor that stops driving (whose freewheeling rotor would still push a little while
    /// it slows, and exerts no torque on the body either). Its speed state decays to 0 with the
    /// motor lag but acts on nothing. A motor that brakes its rotor actively would hand the
    /// rotor's momentum to the body; that failure is not this one.
    Stopped,
}

/// The fraction of its nominal thrust a rotor of `health` makes (a missing entry is nominal).
fn health_scale(health: Option<&RotorHealth>) -> f64 {
    match health.copied().unwrap_or(RotorHealth::Nominal) {
        RotorHealth::Nominal => 1.0,
        RotorHealth::Degraded(f) => f.clamp(0.0, 1.0),
        RotorHealth::Stopped => 0.0,
    }
}

impl Model {
    /// Builds the model of a validated airframe.
    pub fn from_airframe(airframe: &Airframe) -> Self {
        let inertia = airframe.body.inertia;
        // Validation guarantees a symmetric positive definite tensor.
        let inertia_inv = inertia.try_inverse().unwrap_or_else(Matrix3::identity);
        Self {
            effectiveness: crate::effectiveness::effectiveness(&airframe.rotors),
            mass: airframe.body.mass,
            inertia,
            inertia_inv,
            gravity: airframe.body.gravity,
            drag: airframe.body.drag,
            parasitic_drag: airframe.aero.parasitic_drag,
            rotors: airframe
                .rotors
                .iter()
                .enumerate()
                .map(|(i, r)| RotorModel {
                    position: r.position,
                    ct: r.ct,
                    cm: r.cm,
                    axis: r.axis,
                    spin_sign: r.spin.sign(),
                    inertia: r.inertia,
                    time_constant: r.time_constant,
                    omega_min: r.omega_min,
                    omega_max: r.omega_max,
                    aero: RotorAero {
                        drag: airframe.rotor_drag(i),
                        induced_inflow: airframe.aero.induced_inflow,
                        translational_lift: airframe.aero.translational_lift,
                        blade_flapping: airframe.aero.blade_flapping,
                    },
                })
                .collect(),
        }
    }

    /// Number of rotors.
    pub fn rotor_count(&self) -> usize {
        self.rotors.len()
    }

    /// `(omega_min, omega_max)` per rotor, rad/s.
    pub fn speed_limits(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.rotors.iter().map(|r| (r.omega_min, r.omega_max))
    }

    /// Recomputes [`Model::effectiveness`] after rotor parameters changed (Monte Carlo).
    pub fn rebuild_effectiveness(&mut self) {
        for (i, r) in self.rotors.iter().enumerate() {
            let w = crate::effectiveness::wrench_per_unit(
                &r.position,
                &r.axis,
                r.spin_sign,
                r.ct,
                r.cm,
            );
            self.effectiveness.set_column(i, &w);
        }
    }

    /// Force and torque (body FRD) that the rotors make at `speeds`, scaled by their health.
    pub fn rotor_wrench(
        &self,
        speeds: &[f64],
        health: &[RotorHealth],
    ) -> (Vector3<f64>, Vector3<f64>) {
        let mut wrench = [0.0f64; 6];
        // The matrix is 6 x n and column-major, so each rotor's column is six contiguous
        // entries; summed entry by entry (`column * u` on a dynamic matrix's column would
        // allocate a vector per rotor and call, and its column iterator costs more than the
        // arithmetic).
        let rows = self.effectiveness.nrows().min(6);
        for (i, column) in self
            .effectiveness
            .as_slice()
            .chunks_exact(self.effectiveness.nrows().max(1))
            .enumerate()
        {
            let w = speeds.get(i).copied().unwrap_or(0.0);
            let u = health_scale(health.get(i)) * w * w;
            for (total, e) in wrench.iter_mut().zip(&column[..rows]) {
                *total += e * u;
            }
        }
        (
            Vector3::new(wrench[0], wrench[1], wrench[2]),
            Vector3::new(wrench[3], wrench[4], wrench[5]),
        )
    }

    /// The state derivative for rotor speed commands `command` (rad/s; clamped to each rotor's
    /// limits, and ignored for stopped rotors), rotor `health`, and `environment`.
    ///
    /// Rotors follow their commands as first-order lags. The body feels the rotors' wrench,
    /// gravity, linear drag on the air-relative velocity, the external force, the gyroscopic
    /// torque `-w x h_r` of the rotors' angular momentum `h_r = sum J_r s_i w_i a_i`, and the
    /// reaction `-sum J_r s_i dw_i/dt a_i` of the motor torque that changes their speed;
    /// stopped rotors contribute to neither (see [`RotorHealth::Stopped`]).
    /// With aerodynamics ([`RotorAero`], [`Model::parasitic_drag`]) each rotor also feels the
    /// air velocity at its hub (see [`RotorAero::wrench`]) and the body a quadratic drag.
    pub fn derivative(
        &self,
        state: &State,
        command: &[f64],
        health: &[RotorHealth],
        environment: &Environment,
    ) -> Derivative {
        let mut out = Derivative::zeros(self.rotor_count());
        self.derivative_into(state, command, health, environment, &mut out);
        out
    }

    /// [`Model::derivative`] written into `out` (its rotor rates resized to the rotor count),
    /// so that an integrator stepping a flight reuses one buffer instead of allocating a
    /// vector per stage: the simulator's RK4 evaluates it four times a step.
    pub fn derivative_into(
        &self,
        state: &State,
        command: &[f64],
        health: &[RotorHealth],
        environment: &Environment,
        out: &mut Derivative,
    ) {
        let n = self.rotor_count();
        if state.rotor_speed.len() >= n && command.len() >= n && health.len() >= n {
            return self.derivative_of_rotors(
                state,
                &state.rotor_speed[..n],
                &command[..n],
                &health[..n],
                environment,
                out,
            );
        }
        // A short list reads as a rotor at rest, commanded to 0, nominal: padded once here so
        // that the physics below is written once, for exactly one entry per rotor.
        let pad =
            |v: &[f64]| -> Vec<f64> { (0..n).map(|i| v.get(i).copied().unwrap_or(0.0)).collect() };
        let health: Vec<RotorHealth> = (0..n)
            .map(|i| health.get(i).copied().unwrap_or(RotorHealth::Nominal))
            .collect();
        self.derivative_of_rotors(
            state,
            &pad(&state.rotor_speed),
            &pad(command),
            &health,
            environment,
            out,
        );
    }

    /// [`Model::derivative_into`] with one speed, command and health per rotor (`speeds` are
    /// the state's own).
    fn derivative_of_rotors(
        &self,
        state: &State,
        speeds: &[f64],
        command: &[f64],
        health: &[RotorHealth],
        environment: &Environment,
        out: &mut Derivative,
    ) {
        let n = self.rotor_count();
        out.rotor_speed.resize(n, 0.0);
        // Every list one entry per rotor, so that the indexing below is checked once, here.
        let (rotors, speeds, command, health) =
            (&self.rotors[..n], &speeds[..n], &command[..n], &health[..n]);
        let rotor_rate = &mut out.rotor_speed[..n];
        let mut rotor_momentum = Vector3::zeros();
        let mut reaction = Vector3::zeros();
        for i in 0..n {
            let (r, w, h) = (&rotors[i], speeds[i], &health[i]);
            let stopped = matches!(h, RotorHealth::Stopped);
            let target = if stopped {
                0.0
            } else {
                command[i].clamp(r.omega_min, r.omega_max)
            };
            let rate = (target - w) / r.time_constant;
            rotor_rate[i] = rate;
            // A stopped rotor is a lost one: its propeller takes its angular momentum with it,
            // so neither its spin nor its spin-down acts on the body (see [`RotorHealth`]).
            if !stopped {
                rotor_momentum += r.axis * (r.inertia * r.spin_sign * w);
                reaction -= r.axis * (r.inertia * r.spin_sign * rate);
            }
        }
        let (mut force_body, mut torque_body) = self.rotor_wrench(speeds, health);
        let rotation = state.attitude.to_rotation_matrix();
        let air_body = rotation.transpose() * (state.velocity - environment.wind);
        let omega = state.angular_velocity;
        for i in 0..n {
            let r = &rotors[i];
            if r.aero.is_none() {
                continue;
            }
            let hub_air = air_body + omega.cross(&r.position);
            let (f, m) = r
                .aero
                .wrench(r, speeds[i], health_scale(Some(&health[i])), &hub_air);
            force_body += f;
            torque_body += r.position.cross(&f) + m;
        }
        let quadratic = self
            .parasitic_drag
            .component_mul(&air_body.map(|v| v * v.abs()));
        let drag_body = -self.drag.component_mul(&air_body) - quadratic;
        let acceleration = (rotation * (force_body + drag_body) + environment.force) / self.mass
            + Vector3::new(0.0, 0.0, self.gravity);
        let momentum = self.inertia * omega + rotor_momentum;
        let angular_acceleration = self.inertia_inv
            * (torque_body - omega.cross(&momentum) + reaction)
            + environment.angular_acceleration;
        let q = state.attitude.quaternion();
        out.attitude = q * Quaternion::new(0.0, omega.x, omega.y, omega.z) * 0.5;
        out.position = state.velocity;
        out.velocity = acceleration;
        out.angular_velocity = angular_acceleration;
    }

    /// Level hover at the origin: zero velocity and rates, identity attitude, and the rotors at
    /// the minimum-norm hover speeds. `None` when those speeds do not produce thrust equal to
    /// the weight with zero torque within the speed limits.
    pub fn hover_trim(&self) -> Option<State> {
        let mut v = nalgebra::DVector::zeros(6);
        v[2] = -self.mass * self.gravity;
        let speeds = crate::analysis::trim_speeds(&self.effectiveness, &v, self.speed_limits())?;
        Some(State {
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            angular_velocity: Vector3::zeros(),
            rotor_speed: speeds,
        })
    }
}

#[cfg(test)]
mod tests;
