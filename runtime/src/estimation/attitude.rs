//! Attitude from a gyro, an accelerometer and (optionally) a magnetometer: the explicit
//! complementary filter on SO(3) of Mahony, Hamel and Pflimlin (IEEE TAC 53(5), 2008), as seed
//! 002 presents it, with gyro-bias estimation.
//!
//! With the measured directions `v_y` (body) of reference directions `v` (world) and their
//! estimates `v_hat = R_hat^T v`:
//!
//! ```text
//! omega_mes = sum_i k_i (v_y,i x v_hat,i)
//! R_hat'    = R_hat [gyro - b_hat + k_P omega_mes]x
//! b_hat'    = -k_I omega_mes
//! ```
//!
//! The accelerometer gives the "up" direction (at rest it reads `(0, 0, -g)` in FRD, the
//! specific force; reference `-e3` in NED), weighted down to zero while the specific force's
//! magnitude is far from `g` (then it is not gravity). The magnetometer corrects yaw only: its
//! error is taken between the horizontal parts, in the world frame, of the measured and the
//! reference field, so a disturbed field never tilts the estimate. The attitude is integrated on
//! the unit quaternion with the exact exponential of the step's rotation and renormalised.

use crate::control::rotation::{
    Vec3, all_finite, cross, from_quaternion, mul_transpose_vec, mul_vec, norm,
};
use crate::math::sqrt;

/// How long a magnetometer sample keeps correcting yaw, s: several periods of a typical 50 to
/// 100 Hz magnetometer, short enough that an outage stops the correction within a fifth of a
/// second (and the rotation since the sample is small at the rates that matter).
pub const MAG_HOLD_S: f32 = 0.2;

/// How long an external attitude (motion capture) keeps the accelerometer's and the
/// magnetometer's corrections off, s: while a far better reference arrives, the accelerometer's
/// gravity direction (wrong whenever the vehicle accelerates) only adds error.
pub const ATTITUDE_HOLD_S: f32 = 0.2;

/// How long a tilt correction from the position filter ([`AttitudeFilter::correct_tilt`])
/// keeps the accelerometer at [`AttitudeGains::aided_accel_weight`], s: a few periods of a
/// 5 to 10 Hz GNSS, the same half second after which the position filter counts itself
/// unaided; after it the accelerometer alone holds the tilt again.
pub const TILT_HOLD_S: f32 = 0.5;

/// Past attitudes kept for late external attitudes (one every `history_period_s`).
pub const ATTITUDE_HISTORY: usize = 32;

/// The filter's tuning and the references it compares with, computed offline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeGains {
    /// `k_P`, rad/s: the crossover between integrating the gyro and trusting the vector
    /// measurements.
    pub kp: f32,
    /// `k_I`, 1/s^2 per rad: the gyro-bias estimation rate (well below `k_P^2`).
    pub ki: f32,
    /// Weight of the magnetometer's yaw correction relative to the accelerometer's.
    pub mag_weight: f32,
    /// Local gravity, m/s^2.
    pub gravity: f32,
    /// Relative deviation of `|specific force|` from `gravity` at which the accelerometer's
    /// weight has fallen linearly to zero (0.1 = 10 %).
    pub accel_tolerance: f32,
    /// Horizontal direction of the Earth's field in world NED (unit, z ignored): `(cos d,
    /// sin d, 0)` for declination `d`.
    pub mag_reference: Vec3,
    /// Largest gyro bias the filter will estimate, rad/s per axis (a bound on what a wrong
    /// correction can accumulate).
    pub max_bias: f32,
    /// Crossover of an external attitude's correction (motion capture), rad/s: the fraction
    /// `attitude_kp * dt` of a fix's error is corrected, `dt` the time since the previous one.
    /// 0 ignores external attitudes.
    pub attitude_kp: f32,
    /// Gyro-bias gain of an external attitude's error, 1/s^2 per rad.
    pub attitude_ki: f32,
    /// Time between entries of the attitude history, s.
    pub history_period_s: f32,
    /// The accelerometer's weight, relative to unaided, while the position filter corrects
    /// the tilt (within [`TILT_HOLD_S`] of a [`AttitudeFilter::correct_tilt`]): its gravity
    /// direction is wrong by `a / g` whenever the vehicle accelerates, the velocity fixes are
    /// not. 1 keeps it whole.
    pub aided_accel_weight: f32,
    /// Rate at which tilt corrections from the position filter estimate the gyro bias, 1/s:
    /// each correction `e` (rad, body) moves the bias by `-aided_bias_rate * e`, so a bias
    /// error decays at this rate whatever the fix rate.
    pub aided_bias_rate: f32,
}

/// What the estimate rests on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AttitudeStatus {
    /// A gravity sample set the initial roll and pitch.
    pub aligned: bool,
    /// A magnetometer sample has corrected yaw since the start (else yaw is relative to the
    /// heading at alignment).
    pub heading_aided: bool,
    /// External attitudes (motion capture) correct the estimate: within [`ATTITUDE_HOLD_S`]
    /// of the last one.
    pub attitude_aided: bool,
    /// Samples rejected because a value was not finite (or the field had no horizontal part,
    /// or an external attitude was older than the history).
    pub rejected: u32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Past {
    /// s since the start.
    time: f32,
    q: [f32; 4],
}

const NO_PAST: Past = Past {
    time: 0.0,
    q: [0.0; 4],
};

/// The attitude filter's state. Fixed size, no heap; every update is straight-line work.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeFilter {
    q: [f32; 4],
    bias: Vec3,
    /// The latest magnetometer sample (body frame) and how long ago it came, s: every IMU update
    /// within [`MAG_HOLD_S`] of it corrects yaw with it.
    field: Vec3,
    field_age: f32,
    /// Time since the last external attitude, s.
    attitude_age: f32,
    /// Time since the last tilt correction from the position filter, s.
    tilt_age: f32,
    time: f32,
    next_entry: f32,
    history: [Past; ATTITUDE_HISTORY],
    head: usize,
    /// History entries written so far (at most the history's length): the first `filled`
    /// are valid, so an empty history is all zeros, which a reset writes cheaply.
    filled: usize,
    status: AttitudeStatus,
}

impl Default for AttitudeFilter {
    fn default() -> Self {
        Self::new()
    }
}

impl AttitudeFilter {
    /// Level, facing north, no bias, not aligned.
    pub const fn new() -> Self {
        Self {
            q: [1.0, 0.0, 0.0, 0.0],
            bias: [0.0; 3],
            field: [0.0; 3],
            field_age: f32::INFINITY,
            attitude_age: f32::INFINITY,
            tilt_age: f32::INFINITY,
            time: 0.0,
            next_entry: 0.0,
            history: [NO_PAST; ATTITUDE_HISTORY],
            head: 0,
            filled: 0,
            status: AttitudeStatus {
                aligned: false,
                heading_aided: false,
                attitude_aided: false,
                rejected: 0,
            },
        }
    }

    /// Back to [`new`](Self::new), in place (see
    /// [`PositionFilter::reset`](super::position::PositionFilter::reset) for why).
    pub fn reset(&mut self) {
        let Self {
            q,
            bias,
            field,
            field_age,
            attitude_age,
            tilt_age,
            time,
            next_entry,
            history,
            head,
            filled,
            status,
        } = self;
        *q = [1.0, 0.0, 0.0, 0.0];
        *bias = [0.0; 3];
        *field = [0.0; 3];
        *field_age = f32::INFINITY;
        *attitude_age = f32::INFINITY;
        *tilt_age = f32::INFINITY;
        *time = 0.0;
        *next_entry = 0.0;
        history.fill(NO_PAST);
        *head = 0;
        *filled = 0;
        *status = AttitudeStatus::default();
    }

    /// The attitude estimate, quaternion `[w, x, y, z]` rotating body FRD into world NED.
    pub fn attitude(&self) -> [f32; 4] {
        self.q
    }

    /// The gyro-bias estimate, rad/s, body FRD.
    pub fn bias(&self) -> Vec3 {
        self.bias
    }

    /// The body rate with the bias estimate removed, rad/s: what the rate loop should use.
    pub fn angular_velocity(&self, gyro: &Vec3) -> Vec3 {
        [
            gyro[0] - self.bias[0],
            gyro[1] - self.bias[1],
            gyro[2] - self.bias[2],
        ]
    }

    /// What the estimate rests on.
    pub fn status(&self) -> AttitudeStatus {
        AttitudeStatus {
            attitude_aided: self.attitude_age <= ATTITUDE_HOLD_S,
            ..self.status
        }
    }

    /// One IMU sample: `gyro` (rad/s, body), `accel` (specific force, m/s^2, body) over `dt`
    /// seconds. Returns `false` (and counts it) for a sample with a non-finite value or a
    /// non-positive `dt`: the estimate is left as it was.
    pub fn update_imu(
        &mut self,
        gains: &AttitudeGains,
        gyro: &Vec3,
        accel: &Vec3,
        dt: f32,
    ) -> bool {
        if !(all_finite(gyro) && all_finite(accel) && dt.is_finite() && dt > 0.0) {
            self.status.rejected = self.status.rejected.saturating_add(1);
            return false;
        }
        let a_norm = norm(accel);
        if !self.status.aligned {
            if a_norm > 0.5 * gains.gravity {
                self.q = level_from_gravity(accel, a_norm);
                self.status.aligned = true;
            }
            return true;
        }
        let Some(r) = from_quaternion(&self.q) else {
            // Unreachable while q stays normalised; a reset is the safe answer if it does not.
            self.reset();
            return false;
        };
        let external = self.attitude_age <= ATTITUDE_HOLD_S;
        let tilt_aided = self.tilt_age <= TILT_HOLD_S;
        self.attitude_age += dt;
        self.tilt_age += dt;
        self.time += dt;
        // Accelerometer: measured up direction against the estimated one.
        let deviation = (a_norm / gains.gravity - 1.0).abs();
        let mut weight = if gains.accel_tolerance > 0.0 {
            (1.0 - deviation / gains.accel_tolerance).max(0.0)
        } else {
            0.0
        };
        if tilt_aided {
            weight *= gains.aided_accel_weight.clamp(0.0, 1.0);
        }
        let mut omega_mes = [0.0; 3];
        if !external && weight > 0.0 && a_norm > 0.0 {
            let measured = [accel[0] / a_norm, accel[1] / a_norm, accel[2] / a_norm];
            let estimated = mul_transpose_vec(&r, &[0.0, 0.0, -1.0]);
            let e = cross(&measured, &estimated);
            omega_mes = [weight * e[0], weight * e[1], weight * e[2]];
        }
        if !external
            && self.field_age <= MAG_HOLD_S
            && let Some(m) = yaw_error(&r, &self.field, &gains.mag_reference)
        {
            for (o, e) in omega_mes.iter_mut().zip(&m) {
                *o += gains.mag_weight * e;
            }
        }
        self.field_age += dt;
        // Bias: integrate, bounded.
        for (b, o) in self.bias.iter_mut().zip(&omega_mes) {
            *b = (*b - gains.ki * o * dt).clamp(-gains.max_bias, gains.max_bias);
        }
        let omega = [
            gyro[0] - self.bias[0] + gains.kp * omega_mes[0],
            gyro[1] - self.bias[1] + gains.kp * omega_mes[1],
            gyro[2] - self.bias[2] + gains.kp * omega_mes[2],
        ];
        self.q = rotate(&self.q, &omega, dt);
        if self.time >= self.next_entry {
            if let Some(slot) = self.history.get_mut(self.head) {
                *slot = Past {
                    time: self.time,
                    q: self.q,
                };
            }
            self.head = (self.head + 1) % ATTITUDE_HISTORY;
            self.filled = (self.filled + 1).min(ATTITUDE_HISTORY);
            self.next_entry = self.time + gains.history_period_s;
        }
        true
    }

    /// An external attitude (motion capture; quaternion `[w, x, y, z]` body FRD to world NED,
    /// any length) taken `age_s` seconds ago. It is compared with the estimate of that time
    /// (from the history, or the present for an age within one history period); the first
    /// one replaces the estimate, later ones correct `attitude_kp * dt` of the error and the
    /// gyro bias by `attitude_ki * dt` of it. While they arrive (within [`ATTITUDE_HOLD_S`]),
    /// the accelerometer and the magnetometer do not correct. Returns `false` (and counts it)
    /// for a non-finite or zero quaternion, a negative age, an age beyond the history or
    /// before alignment; with `attitude_kp = 0` external attitudes are ignored (`false`,
    /// not counted).
    pub fn update_attitude(&mut self, gains: &AttitudeGains, q: &[f32; 4], age_s: f32) -> bool {
        if gains.attitude_kp.is_nan() || gains.attitude_kp <= 0.0 {
            return false;
        }
        let n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
        let usable = all_finite(q) && n.is_finite() && n > 0.0 && age_s.is_finite() && age_s >= 0.0;
        let then = if usable && self.status.aligned {
            self.past(self.time - age_s, age_s, gains.history_period_s)
        } else {
            None
        };
        let Some(then) = then else {
            self.status.rejected = self.status.rejected.saturating_add(1);
            return false;
        };
        let measured = [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
        // The rotation since the fix was taken, body frame: then^-1 * now.
        let since = multiply(&conjugate(&then), &self.q);
        let first = self.attitude_age > ATTITUDE_HOLD_S;
        let dt = self.attitude_age.min(ATTITUDE_HOLD_S);
        self.attitude_age = 0.0;
        if first {
            // The first fix (or the first after an outage) places the attitude whole.
            self.q = normalised(&multiply(&measured, &since));
            return true;
        }
        // Error of the estimate then, body frame of then: then^-1 * measured, as a rotation
        // vector; expressed in the present body frame through the rotation since.
        let e = multiply(&conjugate(&then), &measured);
        let e = rotation_vector(&e);
        let e_now = match from_quaternion(&since) {
            Some(r) => mul_transpose_vec(&r, &e),
            None => e,
        };
        let fraction = (gains.attitude_kp * dt).clamp(0.0, 1.0);
        let step = [
            fraction * e_now[0],
            fraction * e_now[1],
            fraction * e_now[2],
        ];
        self.q = rotate(&self.q, &step, 1.0);
        for (b, e) in self.bias.iter_mut().zip(&e_now) {
            *b = (*b - gains.attitude_ki * e * dt).clamp(-gains.max_bias, gains.max_bias);
        }
        true
    }

    /// A tilt error of the estimate found by the position filter: `error` (rad, world NED,
    /// horizontal; z is ignored) is the rotation the estimate is ahead of the truth by, `R_hat
    /// = exp([error]x) R`, as a horizontal accelerometer bias `b` in the world implies `error
    /// = (b_e / g, -b_n / g, 0)` (the specific force `(0, 0, -g)` seen through the rotated
    /// estimate). While the magnetometer corrects heading, the error gains the yaw that keeps
    /// the field's heading residual unchanged (`field_axis_yaw`): the heading error the tilt
    /// error has caused. The estimate is rotated back by it whole and the gyro bias moved by
    /// [`AttitudeGains::aided_bias_rate`] times it; for [`TILT_HOLD_S`] the accelerometer's
    /// weight is [`AttitudeGains::aided_accel_weight`]. Returns `false` (and counts it) for a
    /// non-finite error or before alignment.
    pub fn correct_tilt(&mut self, gains: &AttitudeGains, error: &Vec3) -> bool {
        let r = from_quaternion(&self.q).filter(|_| self.status.aligned);
        let Some(r) = r.filter(|_| all_finite(&[error[0], error[1], 0.0])) else {
            self.status.rejected = self.status.rejected.saturating_add(1);
            return false;
        };
        let heading_locked = self.field_age <= MAG_HOLD_S
            && self.attitude_age > ATTITUDE_HOLD_S
            && gains.mag_weight > 0.0;
        let yaw = if heading_locked {
            field_axis_yaw(&mul_vec(&r, &self.field), error)
        } else {
            0.0
        };
        let error = [error[0], error[1], yaw];
        // exp(-[error]x) R_hat = R_hat exp(-[R_hat^T error]x): the correction in the body.
        let body = mul_transpose_vec(&r, &error);
        let correction = [-body[0], -body[1], -body[2]];
        // A tilt error is milliradians: q * (1, e / 2) renormalised is that rotation to
        // within |e|^2 / 12 of its angle, without rotate's sine and cosine.
        let [w, x, y, z] = self.q;
        let [ex, ey, ez] = [
            0.5 * correction[0],
            0.5 * correction[1],
            0.5 * correction[2],
        ];
        self.q = normalised(&[
            w - x * ex - y * ey - z * ez,
            x + w * ex + y * ez - z * ey,
            y + w * ey - x * ez + z * ex,
            z + w * ez + x * ey - y * ex,
        ]);
        let k = if gains.aided_bias_rate.is_finite() {
            gains.aided_bias_rate.max(0.0)
        } else {
            0.0
        };
        for (b, e) in self.bias.iter_mut().zip(&correction) {
            *b = (*b - k * e).clamp(-gains.max_bias, gains.max_bias);
        }
        self.tilt_age = 0.0;
        true
    }

    /// The estimate at `time` (`age` s ago): the history's newest entry not after it and
    /// within one period, or the present for an age within one period.
    fn past(&self, time: f32, age: f32, period: f32) -> Option<[f32; 4]> {
        let entry = self
            .history
            .iter()
            .take(self.filled)
            .filter(|e| e.time <= time + 0.5 * period && e.time >= time - period)
            .max_by(|a, b| a.time.total_cmp(&b.time))
            .map(|e| e.q);
        match entry {
            Some(q) => Some(q),
            None if age <= period => Some(self.q),
            None => None,
        }
    }

    /// One magnetometer sample (any unit, body frame): the IMU updates of the next
    /// [`MAG_HOLD_S`] correct yaw with it. Returns `false` (and counts it) for a non-finite
    /// sample or, once aligned, one with no horizontal part in the estimated attitude (a field
    /// pointing straight down); before alignment a sample is only kept.
    pub fn update_mag(&mut self, gains: &AttitudeGains, field: &Vec3) -> bool {
        let usable = all_finite(field)
            && from_quaternion(&self.q)
                .is_some_and(|r| yaw_error(&r, field, &gains.mag_reference).is_some());
        if !usable {
            self.status.rejected = self.status.rejected.saturating_add(1);
            return false;
        }
        self.field = *field;
        self.field_age = 0.0;
        self.status.heading_aided |= self.status.aligned;
        true
    }
}

/// The yaw-only correction of a field sample, body frame: `v_y x v_hat = R^T (m_world x
/// m_ref)` between the horizontal parts of the measured field in the world and the reference,
/// so it only has a vertical (yaw) component in the world. `None` when either has no
/// horizontal part.
fn yaw_error(r: &crate::control::rotation::Mat3, field: &Vec3, reference: &Vec3) -> Option<Vec3> {
    let world = mul_vec(r, field);
    let h = sqrt(world[0] * world[0] + world[1] * world[1]);
    let rh = sqrt(reference[0] * reference[0] + reference[1] * reference[1]);
    if !(h > 1.0e-6 * norm(field) && h > 0.0 && rh > 0.0 && rh.is_finite()) {
        return None;
    }
    let measured = [world[0] / h, world[1] / h, 0.0];
    let wanted = [reference[0] / rh, reference[1] / rh, 0.0];
    Some(mul_transpose_vec(r, &cross(&measured, &wanted)))
}

/// The largest `|m_d| / |m_h|` (the tangent of the field's inclination, 76 deg) for which a
/// tilt correction carries its heading share ([`field_axis_yaw`]): nearer the magnetic poles the
/// heading the field gives is too weak a reference to be worth following.
const MAX_INCLINATION_TANGENT: f32 = 4.0;

/// The yaw part (rad, world z) a tilt correction `error` (world, horizontal) must carry so that
/// the magnetometer's heading residual does not change: the field `world` (the latest sample
/// seen through the estimate) fixes heading only up to rotations about itself, so the
/// magnetometer correction has already turned a tilt error about the field's horizontal
/// direction into a heading error of `tan(inclination)` times it (twice the tilt at 63 deg),
/// and the yaw-bias estimate has followed it. Rotating the estimate back about the field axis
/// (this yaw with the horizontal error) takes both back at once, where a level correction alone
/// would leave the heading error for the magnetometer to undo slowly, the yaw bias learning it
/// meanwhile. With `c` the horizontal error, `m` the field: `c_d = m_d (c . m_h) / |m_h|^2`,
/// the rotation for which `(c x m)` keeps the horizontal field's direction.
fn field_axis_yaw(world: &Vec3, error: &Vec3) -> f32 {
    let h2 = world[0] * world[0] + world[1] * world[1];
    if !(h2 > 0.0 && all_finite(world)) {
        return 0.0;
    }
    let h = sqrt(h2);
    let tangent = (world[2] / h).clamp(-MAX_INCLINATION_TANGENT, MAX_INCLINATION_TANGENT);
    tangent * (error[0] * world[0] + error[1] * world[1]) / h
}

/// The level attitude (zero yaw) whose "up" is the measured specific force.
fn level_from_gravity(accel: &Vec3, a_norm: f32) -> [f32; 4] {
    // Up in the body frame is a / |a|; roll and pitch rotate body z onto world z (down), so the
    // quaternion takes -a / |a| (body "down") to (0, 0, 1): the shortest arc, zero yaw.
    let d = [-accel[0] / a_norm, -accel[1] / a_norm, -accel[2] / a_norm];
    // Rotation body -> world taking d to e3: axis d x e3, angle acos(d . e3).
    let (ax, ay) = (d[1], -d[0]);
    let c = d[2];
    let w = sqrt(((1.0 + c) * 0.5).max(0.0));
    if w < 1.0e-6 {
        // Upside down: half a turn about body x.
        return [0.0, 1.0, 0.0, 0.0];
    }
    let k = 0.5 / w;
    normalised(&[w, ax * k, ay * k, 0.0])
}

/// The Hamilton product `a * b`.
fn multiply(a: &[f32; 4], b: &[f32; 4]) -> [f32; 4] {
    let [w1, x1, y1, z1] = *a;
    let [w2, x2, y2, z2] = *b;
    [
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ]
}

fn conjugate(q: &[f32; 4]) -> [f32; 4] {
    [q[0], -q[1], -q[2], -q[3]]
}

/// The rotation vector (axis times angle, rad, the shorter way round) of a unit quaternion.
fn rotation_vector(q: &[f32; 4]) -> Vec3 {
    let sign = if q[0] < 0.0 { -1.0 } else { 1.0 };
    let v = [sign * q[1], sign * q[2], sign * q[3]];
    let s = norm(&v);
    let w = sign * q[0];
    if s < 1.0e-6 {
        return [2.0 * v[0], 2.0 * v[1], 2.0 * v[2]];
    }
    let angle = 2.0 * crate::math::atan2(s, w);
    [v[0] * angle / s, v[1] * angle / s, v[2] * angle / s]
}

/// `q * exp(omega dt / 2)`, renormalised, with the exponential's series in the step's angle
/// `a = |omega| dt`: `(1 - a^2 / 8 + a^4 / 384, omega dt / 2 (1 - a^2 / 24))`. Its axis is
/// exact and its angle short by about `a^5 / 1920` (5e-14 rad a step for a 1 kHz IMU at
/// 10 rad/s, 5e-9 rad at 100 Hz). No sine or cosine: they cost the M4 more than the rest of
/// the update.
fn rotate(q: &[f32; 4], omega: &Vec3, dt: f32) -> [f32; 4] {
    let h = [
        0.5 * omega[0] * dt,
        0.5 * omega[1] * dt,
        0.5 * omega[2] * dt,
    ];
    // (a / 2)^2
    let h2 = h[0] * h[0] + h[1] * h[1] + h[2] * h[2];
    let c = 1.0 - 0.5 * h2 + h2 * h2 / 24.0;
    let k = 1.0 - h2 / 6.0;
    let d = [c, h[0] * k, h[1] * k, h[2] * k];
    normalised(&multiply(q, &d))
}

fn normalised(q: &[f32; 4]) -> [f32; 4] {
    let n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if n.is_finite() && n > 0.0 {
        [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
    } else {
        [1.0, 0.0, 0.0, 0.0]
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::estimation::test_noise::Noise;

    const G: f32 = 9.80665;

    fn gains() -> AttitudeGains {
        AttitudeGains {
            kp: 1.0,
            ki: 0.3,
            mag_weight: 1.0,
            gravity: G,
            accel_tolerance: 0.15,
            mag_reference: [1.0, 0.0, 0.0],
            max_bias: 0.2,
            attitude_kp: 2.0,
            attitude_ki: 1.0,
            history_period_s: 0.005,
            aided_accel_weight: 0.1,
            aided_bias_rate: 0.2,
        }
    }

    /// The rotation of a test's unit quaternion (asserted unit, so the identity fallback is
    /// never what a test compares with).
    fn unit_rotation(q: &[f32; 4]) -> crate::control::rotation::Mat3 {
        assert!(
            (q.iter().map(|x| x * x).sum::<f32>() - 1.0).abs() < 1e-5,
            "{q:?}"
        );
        from_quaternion(q).unwrap_or(crate::control::rotation::IDENTITY)
    }

    /// The angle between two attitudes, rad.
    fn angle_between(a: &[f32; 4], b: &[f32; 4]) -> f32 {
        let d = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3])
            .abs()
            .min(1.0);
        2.0 * d.acos()
    }

    /// The sensors of a vehicle at rest-or-rotating attitude `q` with gyro bias `bias`.
    fn sense(
        q: &[f32; 4],
        rate: &Vec3,
        bias: &Vec3,
        noise: &mut Noise,
        sigma: f32,
    ) -> (Vec3, Vec3, Vec3) {
        let r = unit_rotation(q);
        let accel = mul_transpose_vec(&r, &[0.0, 0.0, -G]);
        // Earth field: north and 60 degrees down.
        let field = mul_transpose_vec(&r, &[0.5, 0.0, 0.866]);
        let gyro = [
            rate[0] + bias[0] + sigma * noise.gauss(),
            rate[1] + bias[1] + sigma * noise.gauss(),
            rate[2] + bias[2] + sigma * noise.gauss(),
        ];
        let accel = [
            accel[0] + 0.05 * noise.gauss(),
            accel[1] + 0.05 * noise.gauss(),
            accel[2] + 0.05 * noise.gauss(),
        ];
        (gyro, accel, field)
    }

    #[test]
    fn a_tilt_correction_rotates_the_estimate_back_and_moves_the_bias() {
        let g = gains();
        let mut f = AttitudeFilter::new();
        assert!(!f.correct_tilt(&g, &[0.01, 0.0, 0.0]), "before alignment");
        assert!(f.update_imu(&g, &[0.0; 3], &[0.0, 0.0, -G], 0.001));
        // The estimate ahead of a level truth by 0.01 rad about north: after the correction
        // it is level again.
        f.q = rotate(&[1.0, 0.0, 0.0, 0.0], &[0.01, 0.0, 0.0], 1.0);
        assert!(f.correct_tilt(&g, &[0.01, 0.0, 0.0]));
        assert!(angle_between(&f.attitude(), &[1.0, 0.0, 0.0, 0.0]) < 1e-5);
        // The correction was -0.01 rad about body x: the bias moved by +0.2 * 0.01 rad/s.
        assert!((f.bias()[0] - 0.002).abs() < 1e-6, "{:?}", f.bias());
        assert!(!f.correct_tilt(&g, &[f32::NAN, 0.0, 0.0]));
        assert_eq!(f.status().rejected, 2);
    }

    #[test]
    fn with_the_magnetometer_a_tilt_correction_also_takes_back_the_heading_it_caused() {
        let g = gains();
        let mut f = AttitudeFilter::new();
        assert!(f.update_imu(&g, &[0.0; 3], &[0.0, 0.0, -G], 0.001));
        // The truth is level, facing north, in a field 60 deg down ([`sense`]'s). The estimate
        // is 0.01 rad ahead about north and, as the magnetometer leaves it, the heading error
        // tan(60 deg) times that: a rotation about the field, which the field cannot see.
        let field = [0.5, 0.0, 0.866];
        let tilt = 0.01;
        let heading = tilt * 0.866 / 0.5;
        f.q = rotate(&[1.0, 0.0, 0.0, 0.0], &[tilt, 0.0, heading], 1.0);
        assert!(f.update_mag(&g, &field));
        let r = unit_rotation(&f.q);
        let residual = yaw_error(&r, &field, &g.mag_reference).map_or(1.0, |e| norm(&e));
        assert!(residual < 1e-4, "the field sees {residual} rad");
        // The position filter finds the tilt only; the correction takes the heading back too.
        assert!(f.correct_tilt(&g, &[tilt, 0.0, 0.0]));
        let left = angle_between(&f.attitude(), &[1.0, 0.0, 0.0, 0.0]);
        assert!(left < 2e-4, "{left} rad left of {heading} rad of heading");
        // And the yaw bias moved with it, as the roll bias did.
        let b = f.bias();
        assert!((b[0] - 0.2 * tilt).abs() < 1e-4, "{b:?}");
        assert!((b[2] - 0.2 * heading).abs() < 1e-4, "{b:?}");
        // An east error is along no horizontal field: a level correction alone.
        let mut level = AttitudeFilter::new();
        assert!(level.update_imu(&g, &[0.0; 3], &[0.0, 0.0, -G], 0.001));
        assert!(level.update_mag(&g, &field));
        level.q = rotate(&[1.0, 0.0, 0.0, 0.0], &[0.0, tilt, 0.0], 1.0);
        assert!(level.correct_tilt(&g, &[0.0, tilt, 0.0]));
        assert!(angle_between(&level.attitude(), &[1.0, 0.0, 0.0, 0.0]) < 1e-5);
        assert!(level.bias()[2].abs() < 1e-6, "{:?}", level.bias());
    }

    #[test]
    fn a_stationary_imu_aligns_and_estimates_a_gyro_bias_within_a_tenth_in_ten_seconds() {
        let g = gains();
        let mut f = AttitudeFilter::new();
        let mut noise = Noise(7);
        let truth = [0.9961947, 0.0871557, 0.0, 0.0]; // 10 degrees of roll
        let bias = [0.02, -0.02, 0.02];
        let dt = 0.001;
        for k in 0..10_000 {
            let (gyro, accel, field) = sense(&truth, &[0.0; 3], &bias, &mut noise, 0.005);
            assert!(f.update_imu(&g, &gyro, &accel, dt));
            if k % 20 == 0 {
                assert!(f.update_mag(&g, &field));
            }
        }
        let b = f.bias();
        for (est, real) in b.iter().zip(&bias) {
            assert!((est - real).abs() < 0.002, "bias {b:?} against {bias:?}");
        }
        let err = angle_between(&f.attitude(), &truth);
        assert!(
            err < 0.5f32.to_radians(),
            "attitude error {} deg",
            err.to_degrees()
        );
        let s = f.status();
        assert!(s.aligned && s.heading_aided && s.rejected == 0, "{s:?}");
    }

    #[test]
    fn a_rotating_imu_is_tracked_in_attitude() {
        let g = gains();
        let mut f = AttitudeFilter::new();
        let mut noise = Noise(11);
        let rate = [0.3, -0.2, 0.5];
        let dt = 0.001;
        let mut truth = [1.0, 0.0, 0.0, 0.0];
        let mut worst: f32 = 0.0;
        for k in 0..20_000 {
            let (gyro, accel, field) = sense(&truth, &rate, &[0.0; 3], &mut noise, 0.005);
            f.update_imu(&g, &gyro, &accel, dt);
            if k % 20 == 0 {
                f.update_mag(&g, &field);
            }
            truth = rotate(&truth, &rate, dt);
            if k > 5_000 {
                worst = worst.max(angle_between(&f.attitude(), &truth));
            }
        }
        assert!(
            worst < 2.0f32.to_radians(),
            "worst attitude error {} deg",
            worst.to_degrees()
        );
    }

    #[test]
    fn without_a_magnetometer_yaw_follows_the_gyro_and_tilt_the_accelerometer() {
        let g = gains();
        let mut f = AttitudeFilter::new();
        let mut noise = Noise(3);
        let truth = [0.9848078, 0.0, 0.1736482, 0.0]; // 20 degrees of pitch
        for _ in 0..5_000 {
            let (gyro, accel, _) = sense(&truth, &[0.0; 3], &[0.0; 3], &mut noise, 0.002);
            f.update_imu(&g, &gyro, &accel, 0.001);
        }
        assert!(angle_between(&f.attitude(), &truth) < 0.5f32.to_radians());
        assert!(!f.status().heading_aided);
    }

    #[test]
    fn a_specific_force_far_from_gravity_does_not_tilt_the_estimate() {
        let g = gains();
        let mut f = AttitudeFilter::new();
        f.update_imu(&g, &[0.0; 3], &[0.0, 0.0, -G], 0.001);
        // Hard sideways acceleration (2 g) while level and still in attitude.
        for _ in 0..2_000 {
            f.update_imu(&g, &[0.0; 3], &[2.0 * G, 0.0, -G], 0.001);
        }
        let err = angle_between(&f.attitude(), &[1.0, 0.0, 0.0, 0.0]);
        assert!(err < 1e-4, "tilted by {} deg", err.to_degrees());
    }

    #[test]
    fn non_finite_samples_are_rejected_counted_and_never_reach_the_estimate() {
        let g = gains();
        let mut f = AttitudeFilter::new();
        f.update_imu(&g, &[0.0; 3], &[0.0, 0.0, -G], 0.001);
        let before = f;
        assert!(!f.update_imu(&g, &[f32::NAN, 0.0, 0.0], &[0.0, 0.0, -G], 0.001));
        assert!(!f.update_imu(&g, &[0.0; 3], &[0.0, f32::INFINITY, -G], 0.001));
        assert!(!f.update_imu(&g, &[0.0; 3], &[0.0, 0.0, -G], f32::NAN));
        assert!(!f.update_imu(&g, &[0.0; 3], &[0.0, 0.0, -G], 0.0));
        assert!(!f.update_mag(&g, &[f32::NAN, 0.0, 0.0]));
        assert_eq!(f.attitude(), before.attitude());
        assert_eq!(f.bias(), before.bias());
        assert_eq!(f.status().rejected, 5);
        assert!(f.attitude().iter().all(|x| x.is_finite()));
    }

    #[test]
    fn alignment_sets_roll_and_pitch_from_the_first_gravity_sample() {
        let g = gains();
        for truth in [
            [0.9961947f32, 0.0871557, 0.0, 0.0],
            [0.9659258, 0.0, -0.258819, 0.0],
            [0.0, 1.0, 0.0, 0.0],
        ] {
            let r = unit_rotation(&truth);
            let accel = mul_transpose_vec(&r, &[0.0, 0.0, -G]);
            let mut f = AttitudeFilter::new();
            f.update_imu(&g, &[0.0; 3], &accel, 0.001);
            assert!(f.status().aligned);
            let err = angle_between(&f.attitude(), &truth);
            assert!(err < 1e-3, "{truth:?}: {} deg", err.to_degrees());
        }
    }
}
