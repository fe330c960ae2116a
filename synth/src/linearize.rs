//! Linear models of the error dynamics about an operating point, for gain synthesis and
//! analysis: Jacobians of [`Model::derivative`] itself (central differences on an error state),
//! so the linear and nonlinear models share one description of the physics, and their
//! zero-order-hold discretisation.
//!
//! Error state: position and velocity errors (world NED), attitude error `dtheta` as a body
//! rotation vector (`q = q0 * exp(dtheta / 2)`), body-rate error, and (unless reduced) rotor
//! speed errors. Inputs: rotor speed commands, or rotor speeds themselves when the rotor lag is
//! reduced out.

use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::model::{Environment, Model, RotorHealth, State};

/// Whether rotor speeds are states (with their first-order lag) or inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RotorDynamics {
    /// Rotor speeds are states; inputs are speed commands.
    Lagged,
    /// Rotors reach their command instantly; inputs are the speeds.
    Reduced,
}

/// A trimmed operating point: state and the constant commands that hold it.
#[derive(Debug, Clone, PartialEq)]
pub struct OperatingPoint {
    /// The state.
    pub state: State,
    /// Rotor speed commands, rad/s.
    pub command: Vec<f64>,
}

/// Why no trim exists.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrimError {
    /// The rotors cannot make the required force with zero torque within their limits.
    #[error("no rotor speeds within the limits hold {0}")]
    Infeasible(String),
}

/// A continuous and discrete linear model `dx/dt = A x + B u`, `x+ = A_d x + B_d u`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Linearization {
    /// Discretisation period, s.
    pub dt: f64,
    /// State names, in order.
    pub states: Vec<String>,
    /// Input names, in order.
    pub inputs: Vec<String>,
    /// Continuous `A`.
    #[serde(rename = "A_continuous", serialize_with = "rows")]
    pub a_continuous: DMatrix<f64>,
    /// Continuous `B`.
    #[serde(rename = "B_continuous", serialize_with = "rows")]
    pub b_continuous: DMatrix<f64>,
    /// Discrete `A` (zero-order hold at `dt`).
    #[serde(rename = "A", serialize_with = "rows")]
    pub a: DMatrix<f64>,
    /// Discrete `B`.
    #[serde(rename = "B", serialize_with = "rows")]
    pub b: DMatrix<f64>,
}

fn rows<S: serde::Serializer>(m: &DMatrix<f64>, s: S) -> Result<S::Ok, S::Error> {
    let rows: Vec<Vec<f64>> = (0..m.nrows())
        .map(|r| m.row(r).iter().copied().collect())
        .collect();
    rows.serialize(s)
}

/// Hover at the origin, level, at the minimum-norm hover speeds.
pub fn hover(model: &Model) -> Result<OperatingPoint, TrimError> {
    let state = model
        .hover_trim()
        .ok_or_else(|| TrimError::Infeasible("hover".into()))?;
    Ok(OperatingPoint {
        command: state.rotor_speed.clone(),
        state,
    })
}

/// Trimmed flight at constant world velocity `velocity` with heading `yaw` (rad), for frames
/// whose rotors all thrust along body -z: the body tilts so that thrust balances gravity and
/// drag. Solved by fixed-point iteration on the tilt (drag depends on the attitude).
pub fn constant_velocity(
    model: &Model,
    velocity: Vector3<f64>,
    yaw: f64,
) -> Result<OperatingPoint, TrimError> {
    let heading = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
    let mut attitude = heading;
    let mut thrust = model.mass * model.gravity;
    for _ in 0..100 {
        let drag_world = attitude * (-model.drag.component_mul(&(attitude.inverse() * velocity)));
        // Thrust along body -z must supply m (0 - g e3) - drag = required.
        let required = -(Vector3::new(0.0, 0.0, model.mass * model.gravity) + drag_world);
        thrust = required.norm();
        let up = required / thrust; // direction of body -z in the world
        // Attitude with body -z along `up` and the heading's x axis as close as possible.
        let z_body = -up;
        let x_heading = heading * Vector3::x();
        let y_body = z_body.cross(&x_heading).normalize();
        let x_body = y_body.cross(&z_body);
        let rotation =
            nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[
                x_body, y_body, z_body,
            ]));
        let next = UnitQuaternion::from_rotation_matrix(&rotation);
        if next.angle_to(&attitude) < 1e-15 {
            attitude = next;
            break;
        }
        attitude = next;
    }
    let mut wrench = DVector::zeros(6);
    wrench[2] = -thrust;
    let speeds = crate::analysis::trim_speeds(&model.effectiveness, &wrench, model.speed_limits())
        .ok_or_else(|| TrimError::Infeasible(format!("flight at {velocity:?} m/s")))?;
    Ok(OperatingPoint {
        state: State {
            position: Vector3::zeros(),
            velocity,
            attitude,
            angular_velocity: Vector3::zeros(),
            rotor_speed: speeds.clone(),
        },
        command: speeds,
    })
}

/// State and input names for a model with `n` rotors.
pub fn names(n: usize, rotors: RotorDynamics) -> (Vec<String>, Vec<String>) {
    let mut states: Vec<String> = [
        "x",
        "y",
        "z",
        "vx",
        "vy",
        "vz",
        "roll_error",
        "pitch_error",
        "yaw_error",
        "p",
        "q",
        "r",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let inputs = match rotors {
        RotorDynamics::Lagged => {
            states.extend((1..=n).map(|i| format!("w{i}")));
            (1..=n).map(|i| format!("w{i}_command")).collect()
        }
        RotorDynamics::Reduced => (1..=n).map(|i| format!("w{i}")).collect(),
    };
    (states, inputs)
}

/// The error-state derivative at error `dx` and input error `du`.
fn error_derivative(
    model: &Model,
    op: &OperatingPoint,
    rotors: RotorDynamics,
    dx: &[f64],
    du: &[f64],
) -> Vec<f64> {
    let n = model.rotor_count();
    let v3 = |k: usize| Vector3::new(dx[k], dx[k + 1], dx[k + 2]);
    let s0 = &op.state;
    let (speeds, command): (Vec<f64>, Vec<f64>) = match rotors {
        RotorDynamics::Lagged => (
            (0..n).map(|i| s0.rotor_speed[i] + dx[12 + i]).collect(),
            (0..n).map(|i| op.command[i] + du[i]).collect(),
        ),
        RotorDynamics::Reduced => {
            let w: Vec<f64> = (0..n).map(|i| s0.rotor_speed[i] + du[i]).collect();
            (w.clone(), w)
        }
    };
    let state = State {
        position: s0.position + v3(0),
        velocity: s0.velocity + v3(3),
        attitude: s0.attitude * UnitQuaternion::from_scaled_axis(v3(6)),
        angular_velocity: s0.angular_velocity + v3(9),
        rotor_speed: speeds,
    };
    let health = vec![RotorHealth::Nominal; n];
    let d = model.derivative(&state, &command, &health, &Environment::default());
    let dq = s0.attitude.quaternion().conjugate() * d.attitude;
    let mut out = Vec::with_capacity(dx.len());
    out.extend(d.position.iter());
    out.extend(d.velocity.iter());
    out.extend([2.0 * dq.i, 2.0 * dq.j, 2.0 * dq.k]);
    out.extend(d.angular_velocity.iter());
    if rotors == RotorDynamics::Lagged {
        out.extend(d.rotor_speed.iter());
    }
    out
}

/// Continuous `(A, B)` about `op` by central differences of the model's derivative.
pub fn jacobians(
    model: &Model,
    op: &OperatingPoint,
    rotors: RotorDynamics,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = model.rotor_count();
    let nx = 12
        + if rotors == RotorDynamics::Lagged {
            n
        } else {
            0
        };
    let nu = n;
    let speed_scale = op.command.iter().fold(1.0f64, |a, w| a.max(w.abs()));
    // Steps about 1e-5 of each coordinate's scale: truncation ~1e-10, rounding ~1e-11.
    let step = |k: usize| if k >= 12 { 1e-5 * speed_scale } else { 1e-5 };
    let mut a = DMatrix::zeros(nx, nx);
    let mut b = DMatrix::zeros(nx, nu);
    let zero_x = vec![0.0; nx];
    let zero_u = vec![0.0; nu];
    for j in 0..nx {
        let h = step(j);
        let (mut plus, mut minus) = (zero_x.clone(), zero_x.clone());
        plus[j] = h;
        minus[j] = -h;
        let fp = error_derivative(model, op, rotors, &plus, &zero_u);
        let fm = error_derivative(model, op, rotors, &minus, &zero_u);
        for i in 0..nx {
            a[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    for j in 0..nu {
        let h = 1e-5 * speed_scale;
        let (mut plus, mut minus) = (zero_u.clone(), zero_u.clone());
        plus[j] = h;
        minus[j] = -h;
        let fp = error_derivative(model, op, rotors, &zero_x, &plus);
        let fm = error_derivative(model, op, rotors, &zero_x, &minus);
        for i in 0..nx {
            b[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    (a, b)
}

/// Zero-order-hold discretisation: the top blocks of `exp([[A, B], [0, 0]] dt)`. Every entry is
/// NaN when the exponential cannot be computed ([`crate::numerics::expm`]), so callers check
/// the result is finite.
pub fn discretize(a: &DMatrix<f64>, b: &DMatrix<f64>, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (nx, nu) = (a.nrows(), b.ncols());
    let mut m = DMatrix::zeros(nx + nu, nx + nu);
    m.view_mut((0, 0), (nx, nx)).copy_from(&(a * dt));
    m.view_mut((0, nx), (nx, nu)).copy_from(&(b * dt));
    let e = crate::numerics::expm(&m)
        .unwrap_or_else(|| DMatrix::from_element(nx + nu, nx + nu, f64::NAN));
    (
        e.view((0, 0), (nx, nx)).into_owned(),
        e.view((0, nx), (nx, nu)).into_owned(),
    )
}

/// The whole linear model about `op`.
pub fn linearize(
    model: &Model,
    op: &OperatingPoint,
    rotors: RotorDynamics,
    dt: f64,
) -> Linearization {
    let (a_c, b_c) = jacobians(model, op, rotors);
    let (a, b) = discretize(&a_c, &b_c, dt);
    let (states, inputs) = names(model.rotor_count(), rotors);
    Linearization {
        dt,
        states,
        inputs,
        a_continuous: a_c,
        b_continuous: b_c,
        a,
        b,
    }
}
