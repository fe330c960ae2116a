//! Fixed-step classical Runge-Kutta integration of the model, quaternion renormalised after
//! every step.

use nalgebra::{Quaternion, UnitQuaternion};

use super::{Derivative, Environment, Model, RotorHealth, State};

fn advance(state: &State, d: &Derivative, h: f64) -> State {
    let q = state.attitude.quaternion() + d.attitude * h;
    State {
        position: state.position + d.position * h,
        velocity: state.velocity + d.velocity * h,
        // Intermediate stages are not renormalised: RK4's stages must be the plain linear
        // combinations for fourth-order accuracy.
        attitude: UnitQuaternion::new_unchecked(q),
        angular_velocity: state.angular_velocity + d.angular_velocity * h,
        rotor_speed: state
            .rotor_speed
            .iter()
            .zip(&d.rotor_speed)
            .map(|(w, dw)| w + dw * h)
            .collect(),
    }
}

/// One RK4 step of length `h` with the command, health and environment held over the step.
pub fn rk4_step(
    model: &Model,
    state: &State,
    command: &[f64],
    health: &[RotorHealth],
    environment: &Environment,
    h: f64,
) -> State {
    rk4_step_in(model, state, 0.0, command, health, &|_, _| *environment, h)
}

/// One RK4 step from time `t` with the environment evaluated at every stage (time-varying and
/// state-dependent disturbances keep fourth-order accuracy); command and health held.
pub fn rk4_step_in(
    model: &Model,
    state: &State,
    t: f64,
    command: &[f64],
    health: &[RotorHealth],
    environment: &dyn Fn(f64, &State) -> Environment,
    h: f64,
) -> State {
    let stage = |s: &State, at: f64| model.derivative(s, command, health, &environment(at, s));
    let k1 = stage(state, t);
    let s2 = advance(state, &k1, h / 2.0);
    let k2 = stage(&s2, t + h / 2.0);
    let s3 = advance(state, &k2, h / 2.0);
    let k3 = stage(&s3, t + h / 2.0);
    let s4 = advance(state, &k3, h);
    let k4 = stage(&s4, t + h);
    let combine = |a: f64, b: f64, c: f64, d: f64| (a + 2.0 * b + 2.0 * c + d) * (h / 6.0);
    let q: Quaternion<f64> = state.attitude.quaternion()
        + (k1.attitude + k2.attitude * 2.0 + k3.attitude * 2.0 + k4.attitude) * (h / 6.0);
    State {
        position: state.position
            + (k1.position + k2.position * 2.0 + k3.position * 2.0 + k4.position) * (h / 6.0),
        velocity: state.velocity
            + (k1.velocity + k2.velocity * 2.0 + k3.velocity * 2.0 + k4.velocity) * (h / 6.0),
        attitude: UnitQuaternion::from_quaternion(q),
        angular_velocity: state.angular_velocity
            + (k1.angular_velocity
                + k2.angular_velocity * 2.0
                + k3.angular_velocity * 2.0
                + k4.angular_velocity)
                * (h / 6.0),
        rotor_speed: (0..state.rotor_speed.len())
            .map(|i| {
                // Speeds cannot go negative; the lag only ever decays towards a non-negative target.
                (state.rotor_speed[i]
                    + combine(
                        k1.rotor_speed[i],
                        k2.rotor_speed[i],
                        k3.rotor_speed[i],
                        k4.rotor_speed[i],
                    ))
                .max(0.0)
            })
            .collect(),
    }
}
