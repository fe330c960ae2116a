//! Fixed-step classical Runge-Kutta integration of the model, quaternion renormalised after
//! every step.

use nalgebra::{Quaternion, UnitQuaternion};

use super::{Derivative, Environment, Model, RotorHealth, State};

/// The stage state and the four stage derivatives of one RK4 step, kept between steps so that
/// a flight allocates them once rather than seven vectors a step (a flight's allocations were
/// a tenth of its time).
#[derive(Debug, Clone)]
pub struct Rk4Workspace {
    stage: State,
    k: [Derivative; 4],
}

impl Rk4Workspace {
    /// Scratch space for `rotor_count` rotors (it resizes itself if a state has another count).
    pub fn new(rotor_count: usize) -> Self {
        Self {
            stage: State {
                position: nalgebra::Vector3::zeros(),
                velocity: nalgebra::Vector3::zeros(),
                attitude: UnitQuaternion::identity(),
                angular_velocity: nalgebra::Vector3::zeros(),
                rotor_speed: vec![0.0; rotor_count],
            },
            k: std::array::from_fn(|_| Derivative::zeros(rotor_count)),
        }
    }
}

/// `out = state + h d`, the plain linear combination (intermediate stages are not
/// renormalised: RK4's stages must be exactly that for fourth-order accuracy).
fn advance_into(state: &State, d: &Derivative, h: f64, out: &mut State) {
    let q = state.attitude.quaternion() + d.attitude * h;
    out.position = state.position + d.position * h;
    out.velocity = state.velocity + d.velocity * h;
    out.attitude = UnitQuaternion::new_unchecked(q);
    out.angular_velocity = state.angular_velocity + d.angular_velocity * h;
    out.rotor_speed.clear();
    out.rotor_speed.extend(
        state
            .rotor_speed
            .iter()
            .zip(&d.rotor_speed)
            .map(|(w, dw)| w + dw * h),
    );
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
    let mut next = state.clone();
    let mut workspace = Rk4Workspace::new(model.rotor_count());
    rk4_step_into(
        model,
        &mut next,
        t,
        command,
        health,
        StageEnvironment::evaluated(environment),
        h,
        &mut workspace,
    );
    next
}

/// How [`rk4_step_into`] finds the environment at its four stages: `at(t, state)`, with what
/// the caller already knows so that the same value is not computed twice (a flight's
/// environment was a twelfth of its time, most of it the sines of its winds).
#[derive(Clone, Copy)]
pub struct StageEnvironment<'a> {
    /// The environment at time `t` for stage state `state`.
    pub at: &'a dyn Fn(f64, &State) -> Environment,
    /// `at(t, state)` at the step's start, if the caller has it.
    pub start: Option<Environment>,
    /// Whether `at` ignores its state argument; then the two midpoint stages, at the same
    /// time, share one evaluation.
    pub state_free: bool,
}

impl<'a> StageEnvironment<'a> {
    /// `at` evaluated at every stage, nothing known beforehand.
    pub fn evaluated(at: &'a dyn Fn(f64, &State) -> Environment) -> Self {
        Self {
            at,
            start: None,
            state_free: false,
        }
    }
}

/// [`rk4_step_in`] in place: `state` becomes the state `h` later, the stages computed in
/// `workspace`. The same operations in the same order, so the same result bit for bit.
#[allow(clippy::too_many_arguments)]
pub fn rk4_step_into(
    model: &Model,
    state: &mut State,
    t: f64,
    command: &[f64],
    health: &[RotorHealth],
    environment: StageEnvironment<'_>,
    h: f64,
    workspace: &mut Rk4Workspace,
) {
    let Rk4Workspace { stage, k } = workspace;
    let [k1, k2, k3, k4] = k;
    let at = environment.at;
    let start = environment.start.unwrap_or_else(|| at(t, state));
    model.derivative_into(state, command, health, &start, k1);
    advance_into(state, k1, h / 2.0, stage);
    let middle = at(t + h / 2.0, stage);
    model.derivative_into(stage, command, health, &middle, k2);
    advance_into(state, k2, h / 2.0, stage);
    let middle = if environment.state_free {
        middle
    } else {
        at(t + h / 2.0, stage)
    };
    model.derivative_into(stage, command, health, &middle, k3);
    advance_into(state, k3, h, stage);
    model.derivative_into(stage, command, health, &at(t + h, stage), k4);
    let combine = |a: f64, b: f64, c: f64, d: f64| (a + 2.0 * b + 2.0 * c + d) * (h / 6.0);
    let q: Quaternion<f64> = state.attitude.quaternion()
        + (k1.attitude + k2.attitude * 2.0 + k3.attitude * 2.0 + k4.attitude) * (h / 6.0);
    state.position +=
        (k1.position + k2.position * 2.0 + k3.position * 2.0 + k4.position) * (h / 6.0);
    state.velocity +=
        (k1.velocity + k2.velocity * 2.0 + k3.velocity * 2.0 + k4.velocity) * (h / 6.0);
    state.attitude = UnitQuaternion::from_quaternion(q);
    state.angular_velocity += (k1.angular_velocity
        + k2.angular_velocity * 2.0
        + k3.angular_velocity * 2.0
        + k4.angular_velocity)
        * (h / 6.0);
    for (i, w) in state.rotor_speed.iter_mut().enumerate() {
        let rate = |k: &Derivative| k.rotor_speed.get(i).copied().unwrap_or(0.0);
        // Speeds cannot go negative; the lag only ever decays towards a non-negative target.
        *w = (*w + combine(rate(k1), rate(k2), rate(k3), rate(k4))).max(0.0);
    }
}
