//! Position and velocity from the accelerometer and a slow, late position source: per world
//! axis a fixed-gain Kalman filter on (position, velocity, accelerometer bias), predicted at the
//! IMU rate with the specific force rotated into NED, gravity added back and the bias estimate
//! removed, corrected by fixes that arrive `age` seconds after they were taken. (The bias is
//! the world-axis bias of the rotated specific force: a body-frame accelerometer bias seen
//! through a slowly changing attitude.)
//!
//! Latency: the filter keeps a fixed-size history of its own past estimates. A fix is compared
//! with the estimate at the time it was taken (the innovation a filter running at that time
//! would have seen); because the filter is linear with fixed gains, applying that correction
//! then and predicting forward again is the same as adding its propagation to the present
//! estimate, `dp = k_p e + k_v e age`, `dv = k_v e`, and to the history entries after it, so
//! the next fix sees a consistent past. The work per call is bounded by the history's size.
//!
//! Gating: a fix whose innovation on any axis exceeds `gate_sigma` standard deviations of the
//! steady-state innovation is rejected and counted; a non-finite sample is rejected and counted;
//! neither reaches the estimate. The barometer corrects height the same way, without delay.

use crate::control::rotation::{Vec3, all_finite};

/// Time constant with which the barometer's datum follows the position fixes once they aid the
/// filter, s: it averages a few hundred fixes' vertical noise, and is fast next to the
/// barometer's drift and to weather, so no single fix's vertical error stays in the datum.
pub const BARO_DATUM_S: f32 = 20.0;

/// Dead reckoning after which a fix the gate would reject places the filter whole instead, s:
/// an estimate that has drifted beyond its own gate would otherwise never be corrected again.
pub const GATE_RESET_S: f32 = 0.5;

/// The time constant synth gives [`PositionGains::output_smoothing_s`] where fixes or a
/// barometer correct the position, s: PX4's EKF2 output predictor's `EKF2_TAU_POS` and
/// `EKF2_TAU_VEL`.
pub const OUTPUT_SMOOTHING_S: f32 = 0.25;

/// Past estimates kept for delayed fixes (one every `history_period_s`): with 10 ms between
/// entries, 0.32 s of latency. The gains space them `2 latency / HISTORY` apart (at least an
/// IMU period), so a fix's time is matched to a sixteenth of its latency (6 ms for a GNSS
/// 0.1 s late: 6 mm at 1 m/s) and a fix corrects the 16 entries since it.
pub const HISTORY: usize = 32;

/// Steady-state gains of one axis for one measurement: `x += K e` with `K = [kp, kv, kb]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisGains {
    /// Position gain (dimensionless).
    pub kp: f32,
    /// Velocity gain, 1/s.
    pub kv: f32,
    /// Accelerometer-bias gain, 1/s^2 (0 leaves the bias alone).
    pub kb: f32,
    /// Standard deviation of the steady-state innovation, m: the gate's unit.
    pub innovation_sigma: f32,
}

/// Steady-state gains of one axis for a fix with position and velocity: `x += K e` with the
/// 3 x 2 `K = [position | velocity]` on the innovations `e = (position, velocity)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityFixGains {
    /// `(p, v, b)` gains on the position innovation (dimensionless, 1/s, 1/s^2).
    pub position: [f32; 3],
    /// `(p, v, b)` gains on the velocity innovation (s, dimensionless, 1/s).
    pub velocity: [f32; 3],
    /// Standard deviation of the steady-state position innovation, m.
    pub position_sigma: f32,
    /// Standard deviation of the steady-state velocity innovation, m/s (0: the source gives
    /// no velocity and a fix's velocity is ignored).
    pub velocity_sigma: f32,
}

/// The position filter's gains, computed offline from the sensors' noise and rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionGains {
    /// North and east, per position fix.
    pub horizontal: AxisGains,
    /// Down, per position fix.
    pub vertical: AxisGains,
    /// North and east, per fix with velocity.
    pub horizontal_velocity: VelocityFixGains,
    /// Down, per fix with velocity.
    pub vertical_velocity: VelocityFixGains,
    /// Down, per barometer sample.
    pub baro: AxisGains,
    /// Innovations beyond this many standard deviations are rejected.
    pub gate_sigma: f32,
    /// Time between history entries, s.
    pub history_period_s: f32,
    /// Time constant over which a correction reaches the output, s (at most an IMU period:
    /// none). The filter takes each correction whole; the estimate the controller is handed
    /// follows it: a fix's correction arrives as a step (a GNSS fix carries 0.5 m and 0.1 m/s
    /// of white noise, ten times a second), and a controller handed that step answers it
    /// with a tilt spike, while the motion the accelerometer measures reaches the output at
    /// once. A placing fix is taken whole. [`OUTPUT_SMOOTHING_S`] for every source: on
    /// motion capture too, where hexa_x's hover tilts 0.6 degrees at most with it, 1.9 with
    /// 25 ms and 2.1 with none (the attitude fixes' corrections).
    pub output_smoothing_s: f32,
    /// Local gravity, m/s^2.
    pub gravity: f32,
}

/// What happened to a position fix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FixOutcome {
    /// Applied.
    Accepted,
    /// An innovation beyond the gate: not applied.
    Gated,
    /// Older than the history reaches: not applied.
    TooOld,
    /// A non-finite value or a negative age: not applied.
    Invalid,
}

/// What the estimate rests on.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PositionStatus {
    /// A fix has been accepted since the start (before it, the position is relative).
    pub aided: bool,
    /// Time since the last accepted fix, s (dead reckoning for that long).
    pub since_fix_s: f32,
    /// Fixes accepted.
    pub accepted: u32,
    /// Fixes rejected by the gate or for their age.
    pub gated: u32,
    /// Samples rejected for a non-finite value.
    pub invalid: u32,
    /// Times a fix placed the filter whole after [`GATE_RESET_S`] without an accepted one.
    pub resets: u32,
}

/// Whether an innovation is inside the gate (`false` for NaN: a gate that cannot be evaluated
/// rejects).
fn within_gate(innovation: f32, gate: f32) -> bool {
    matches!(
        innovation.abs().partial_cmp(&gate),
        Some(core::cmp::Ordering::Less | core::cmp::Ordering::Equal)
    )
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    /// When, s since the start.
    time: f32,
    position: Vec3,
    velocity: Vec3,
}

const EMPTY: Entry = Entry {
    time: 0.0,
    position: [0.0; 3],
    velocity: [0.0; 3],
};

/// A correction of (position, velocity, bias) made at some time.
struct Correction {
    dp: Vec3,
    dv: Vec3,
    db: Vec3,
}

/// The position filter's state. Fixed size, no heap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionFilter {
    position: Vec3,
    velocity: Vec3,
    bias: Vec3,
    /// The output's position less the filter's, m: the corrections not yet blended in
    /// ([`PositionGains::output_smoothing_s`]).
    output_position: Vec3,
    /// The output's velocity less the filter's, m/s.
    output_velocity: Vec3,
    /// Barometric height's datum in the filter's frame (`down = baro_offset - height`), set by
    /// the first sample after the filter was placed: a barometer knows height above an
    /// arbitrary datum, not NED down.
    baro_offset: Option<f32>,
    /// The latest barometric height, m.
    last_baro: Option<f32>,
    /// When the last fix was accepted, s.
    fix_time: f32,
    /// Fixes accepted since the filter was placed (the placing one counts), saturating.
    since_placed: u32,
    time: f32,
    next_entry: f32,
    history: [Entry; HISTORY],
    /// Index the next entry is written to.
    head: usize,
    /// History entries written so far (at most the history's length): the first `filled`
    /// are valid, so an empty history is all zeros, which a reset writes cheaply.
    filled: usize,
    status: PositionStatus,
}

impl Default for PositionFilter {
    fn default() -> Self {
        Self::new()
    }
}

impl PositionFilter {
    /// At the origin, at rest, unaided.
    pub const fn new() -> Self {
        Self {
            position: [0.0; 3],
            velocity: [0.0; 3],
            bias: [0.0; 3],
            output_position: [0.0; 3],
            output_velocity: [0.0; 3],
            baro_offset: None,
            last_baro: None,
            fix_time: 0.0,
            since_placed: 0,
            time: 0.0,
            next_entry: 0.0,
            history: [EMPTY; HISTORY],
            head: 0,
            filled: 0,
            status: PositionStatus {
                aided: false,
                since_fix_s: 0.0,
                accepted: 0,
                gated: 0,
                invalid: 0,
                resets: 0,
            },
        }
    }

    /// Back to [`new`](Self::new), in place: the history is cleared by a loop rather than
    /// by copying a whole new filter (which the compiler unrolls into a kilobyte of stores).
    pub fn reset(&mut self) {
        let Self {
            position,
            velocity,
            bias,
            output_position,
            output_velocity,
            baro_offset,
            last_baro,
            fix_time,
            since_placed,
            time,
            next_entry,
            history,
            head,
            filled,
            status,
        } = self;
        *position = [0.0; 3];
        *velocity = [0.0; 3];
        *bias = [0.0; 3];
        *output_position = [0.0; 3];
        *output_velocity = [0.0; 3];
        *baro_offset = None;
        *last_baro = None;
        *fix_time = 0.0;
        *since_placed = 0;
        *time = 0.0;
        *next_entry = 0.0;
        history.fill(EMPTY);
        *head = 0;
        *filled = 0;
        *status = PositionStatus::default();
    }

    /// Position, world NED, m: the output, with the latest corrections still blending in
    /// ([`PositionGains::output_smoothing_s`]).
    pub fn position(&self) -> Vec3 {
        add(&self.position, &self.output_position)
    }

    /// Velocity, world NED, m/s: the output, as [`position`](Self::position).
    pub fn velocity(&self) -> Vec3 {
        add(&self.velocity, &self.output_velocity)
    }

    /// The filter's own position, m: every correction taken whole (what its covariance
    /// describes).
    pub fn filter_position(&self) -> Vec3 {
        self.position
    }

    /// The filter's own velocity, m/s.
    pub fn filter_velocity(&self) -> Vec3 {
        self.velocity
    }

    /// The accelerometer-bias estimate, world NED, m/s^2.
    pub fn accel_bias(&self) -> Vec3 {
        self.bias
    }

    /// What the estimate rests on.
    pub fn status(&self) -> PositionStatus {
        self.status
    }

    /// Hands over the horizontal (north, east) accelerometer-bias estimate, m/s^2, and sets
    /// it to zero: the estimator turns it into a tilt correction of the attitude it predicts
    /// with ([`super::attitude::AttitudeFilter::correct_tilt`]), which then rotates the
    /// specific force as the bias did, so the prediction is unchanged (to first order).
    pub fn take_horizontal_bias(&mut self) -> [f32; 2] {
        let taken = [self.bias[0], self.bias[1]];
        self.bias[0] = 0.0;
        self.bias[1] = 0.0;
        taken
    }

    /// Predicts over `dt` s with the specific force `force_ned` (m/s^2, the accelerometer
    /// rotated into NED: `(0, 0, -g)` at rest). Returns `false` (and counts it) for a
    /// non-finite sample or a non-positive `dt`.
    pub fn predict(&mut self, gains: &PositionGains, force_ned: &Vec3, dt: f32) -> bool {
        if !(all_finite(force_ned) && dt.is_finite() && dt > 0.0) {
            self.status.invalid = self.status.invalid.saturating_add(1);
            return false;
        }
        let accel = [
            force_ned[0] - self.bias[0],
            force_ned[1] - self.bias[1],
            force_ned[2] + gains.gravity - self.bias[2],
        ];
        for ((p, v), a) in self
            .position
            .iter_mut()
            .zip(self.velocity.iter_mut())
            .zip(&accel)
        {
            *p += *v * dt + 0.5 * a * dt * dt;
            *v += a * dt;
        }
        // The output integrates its own velocity, and both its offsets decay towards the
        // filter's estimate.
        let keep = 1.0 - (dt / gains.output_smoothing_s).min(1.0);
        for (op, ov) in self
            .output_position
            .iter_mut()
            .zip(self.output_velocity.iter_mut())
        {
            *op = (*op + *ov * dt) * keep;
            *ov *= keep;
        }
        self.time += dt;
        self.status.since_fix_s += dt;
        if self.time >= self.next_entry {
            if let Some(slot) = self.history.get_mut(self.head) {
                *slot = Entry {
                    time: self.time,
                    position: self.position,
                    velocity: self.velocity,
                };
            }
            self.head = (self.head + 1) % HISTORY;
            self.filled = (self.filled + 1).min(HISTORY);
            self.next_entry = self.time + gains.history_period_s;
        }
        true
    }

    /// A position fix (world NED, m) taken `age_s` seconds ago.
    pub fn update_position(&mut self, gains: &PositionGains, fix: &Vec3, age_s: f32) -> FixOutcome {
        self.update_fix(gains, fix, None, age_s)
    }

    /// A fix of position (world NED, m) and, if given, velocity (world NED, m/s) taken
    /// `age_s` seconds ago. The velocity is fused with the [`VelocityFixGains`] when the
    /// gains were designed for one (`velocity_sigma > 0`), else ignored; a non-finite
    /// velocity makes the fix invalid either way.
    pub fn update_fix(
        &mut self,
        gains: &PositionGains,
        fix: &Vec3,
        velocity: Option<&Vec3>,
        age_s: f32,
    ) -> FixOutcome {
        if !(all_finite(fix) && age_s.is_finite() && age_s >= 0.0)
            || velocity.is_some_and(|v| !all_finite(v))
        {
            self.status.invalid = self.status.invalid.saturating_add(1);
            return FixOutcome::Invalid;
        }
        let taken = self.time - age_s;
        // The estimate when the fix was taken: the newest entry not after it, or the present
        // when the fix is younger than the newest entry.
        let (then, since) = match self.entry_at(taken, gains.history_period_s) {
            Some(e) => (e, self.time - e.time),
            None if age_s <= gains.history_period_s => (
                Entry {
                    time: self.time,
                    position: self.position,
                    velocity: self.velocity,
                },
                0.0,
            ),
            None => {
                self.status.gated = self.status.gated.saturating_add(1);
                return FixOutcome::TooOld;
            }
        };
        let axis = |k: usize| {
            if k < 2 {
                gains.horizontal
            } else {
                gains.vertical
            }
        };
        let velocity = velocity.filter(|_| {
            gains.horizontal_velocity.velocity_sigma > 0.0
                && gains.vertical_velocity.velocity_sigma > 0.0
        });
        let stale = self.status.aided && self.status.since_fix_s > GATE_RESET_S;
        if stale {
            self.status.resets = self.status.resets.saturating_add(1);
        }
        if !self.status.aided || stale {
            // The first fix places the filter: its innovation is where the vehicle started,
            // not an error of the estimate, so it is taken whole (and not gated).
            let dp = [
                fix[0] - then.position[0],
                fix[1] - then.position[1],
                fix[2] - then.position[2],
            ];
            let dv = velocity.map_or([0.0; 3], |v| {
                [
                    v[0] - then.velocity[0],
                    v[1] - then.velocity[1],
                    v[2] - then.velocity[2],
                ]
            });
            let c = Correction {
                dp,
                dv,
                db: [0.0; 3],
            };
            self.apply(&c, then.time, since);
            self.output_position = [0.0; 3];
            self.output_velocity = [0.0; 3];
            // The barometer's datum was tied to the unplaced frame: tie it to this fix.
            self.baro_offset = self.last_baro.map(|h| fix[2] + h);
            self.since_placed = 1;
            self.fix_time = self.time;
            self.status.aided = true;
            self.status.since_fix_s = 0.0;
            self.status.accepted = self.status.accepted.saturating_add(1);
            return FixOutcome::Accepted;
        }
        let with_velocity = |k: usize| {
            if k < 2 {
                gains.horizontal_velocity
            } else {
                gains.vertical_velocity
            }
        };
        let mut c = Correction {
            dp: [0.0; 3],
            dv: [0.0; 3],
            db: [0.0; 3],
        };
        for k in 0..3 {
            let (Some(f), Some(p), Some(v)) =
                (fix.get(k), then.position.get(k), then.velocity.get(k))
            else {
                continue;
            };
            let e = f - p;
            let (gain, sigma) = match velocity.and_then(|m| m.get(k)) {
                Some(measured) => {
                    let g = with_velocity(k);
                    let ev = measured - v;
                    if !within_gate(ev, gains.gate_sigma * g.velocity_sigma) {
                        self.status.gated = self.status.gated.saturating_add(1);
                        return FixOutcome::Gated;
                    }
                    let [p0, p1, p2] = g.position;
                    let [v0, v1, v2] = g.velocity;
                    (
                        [p0 * e + v0 * ev, p1 * e + v1 * ev, p2 * e + v2 * ev],
                        g.position_sigma,
                    )
                }
                None => {
                    let a = axis(k);
                    ([a.kp * e, a.kv * e, a.kb * e], a.innovation_sigma)
                }
            };
            if !within_gate(e, gains.gate_sigma * sigma) {
                self.status.gated = self.status.gated.saturating_add(1);
                return FixOutcome::Gated;
            }
            if let (Some(p), Some(v), Some(b)) = (c.dp.get_mut(k), c.dv.get_mut(k), c.db.get_mut(k))
            {
                [*p, *v, *b] = gain;
                // After the placing fix the position is as uncertain as one fix, not as the
                // steady state assumes: until the steady gain is larger, the n-th fix since
                // takes the running mean's share 1 / n of its innovation (the Kalman
                // filter's transient from that placement, for a well-measured velocity).
                let position_gain = match velocity {
                    Some(_) => with_velocity(k).position[0],
                    None => axis(k).kp,
                };
                let mean_gain = 1.0 / (self.since_placed as f32 + 1.0);
                if mean_gain > position_gain {
                    *p += (mean_gain - position_gain) * e;
                }
            }
        }
        self.apply(&c, then.time, since);
        // Each fix and the latest barometric height imply the barometer's datum; the datum
        // follows them with time constant BARO_DATUM_S, and after a placement at least as
        // their running mean (the placing fix's vertical error must not stay in the datum,
        // where the barometer would hold it against the fixes).
        if let (Some(offset), Some(h)) = (self.baro_offset, self.last_baro) {
            let follow = ((self.time - self.fix_time) / BARO_DATUM_S)
                .max(1.0 / (self.since_placed as f32 + 1.0))
                .clamp(0.0, 1.0);
            self.baro_offset = Some(offset + follow * (fix[2] + h - offset));
        }
        self.since_placed = self.since_placed.saturating_add(1);
        self.fix_time = self.time;
        self.status.aided = true;
        self.status.since_fix_s = 0.0;
        self.status.accepted = self.status.accepted.saturating_add(1);
        FixOutcome::Accepted
    }

    /// A barometric height (m above any fixed datum, up positive), taken now. The first sample
    /// (and the first after the first position fix) sets the datum; later ones correct the
    /// height. Returns `false` (and counts it) for a non-finite sample or one beyond the gate.
    pub fn update_baro(&mut self, gains: &PositionGains, height_m: f32) -> bool {
        if !height_m.is_finite() {
            self.status.invalid = self.status.invalid.saturating_add(1);
            return false;
        }
        self.last_baro = Some(height_m);
        let Some(offset) = self.baro_offset else {
            self.baro_offset = Some(self.position[2] + height_m);
            return true;
        };
        let e = offset - height_m - self.position[2];
        if !within_gate(e, gains.gate_sigma * gains.baro.innovation_sigma) {
            self.status.gated = self.status.gated.saturating_add(1);
            return false;
        }
        let c = Correction {
            dp: [0.0, 0.0, gains.baro.kp * e],
            dv: [0.0, 0.0, gains.baro.kv * e],
            db: [0.0, 0.0, gains.baro.kb * e],
        };
        self.apply(&c, self.time, 0.0);
        true
    }

    /// The newest history entry not after `time` and within one period of it.
    fn entry_at(&self, time: f32, period: f32) -> Option<Entry> {
        let (newer, older) = self.history.split_at(self.head.min(HISTORY));
        let wrapped = self.filled.saturating_sub(newer.len());
        // Newest first; the first entry not after the fix's time is the one, and the walk
        // stops there (or once the entries are older than a period before it).
        newer
            .iter()
            .rev()
            .chain(older.iter().rev().take(wrapped))
            .skip_while(|e| e.time > time + 0.5 * period)
            .take_while(|e| e.time >= time - period)
            .next()
            .copied()
    }

    /// Adds a correction made at `at` (`since` seconds ago) to the present and to every
    /// history entry after it, propagated by the model: after `t` seconds position by
    /// `dp + dv t - db t^2 / 2`, velocity by `dv - db t`; the bias by `db`.
    fn apply(&mut self, c: &Correction, at: f32, since: f32) {
        let shift = |p: &mut Vec3, v: &mut Vec3, t: f32| {
            for (((p, v), a), (b, d)) in p
                .iter_mut()
                .zip(v.iter_mut())
                .zip(&c.dp)
                .zip(c.dv.iter().zip(&c.db))
            {
                *p += a + b * t - 0.5 * d * t * t;
                *v += b - d * t;
            }
        };
        // The present takes the correction whole; the output keeps its value, the correction
        // reaching it over `output_smoothing_s` (the same terms as `shift`, so the filter's
        // state is what it would be without the output).
        for ((((p, v), op), ov), (a, (b, d))) in self
            .position
            .iter_mut()
            .zip(self.velocity.iter_mut())
            .zip(self.output_position.iter_mut())
            .zip(self.output_velocity.iter_mut())
            .zip(c.dp.iter().zip(c.dv.iter().zip(&c.db)))
        {
            let dp = a + b * since - 0.5 * d * since * since;
            let dv = b - d * since;
            *p += dp;
            *v += dv;
            *op -= dp;
            *ov -= dv;
        }
        for (b, d) in self.bias.iter_mut().zip(&c.db) {
            *b += d;
        }
        // Newest first, stopping at the first entry before the correction: the work is the
        // entries since it, not the whole history.
        let (newer, older) = self.history.split_at_mut(self.head.min(HISTORY));
        let wrapped = self.filled.saturating_sub(newer.len());
        for e in newer
            .iter_mut()
            .rev()
            .chain(older.iter_mut().rev().take(wrapped))
            .take_while(|e| e.time >= at)
        {
            shift(&mut e.position, &mut e.velocity, e.time - at);
        }
    }
}

fn add(a: &Vec3, b: &Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::estimation::test_noise::Noise;

    const G: f32 = 9.80665;

    const NO_VELOCITY: VelocityFixGains = VelocityFixGains {
        position: [0.0; 3],
        velocity: [0.0; 3],
        position_sigma: 1.0,
        velocity_sigma: 0.0,
    };

    fn gains() -> PositionGains {
        // Stable for 10 Hz fixes: (I - K H) F has determinant 1 - kp and spectral radius
        // about 0.95.
        let axis = AxisGains {
            kp: 0.1,
            kv: 0.2,
            kb: 0.0,
            innovation_sigma: 0.6,
        };
        PositionGains {
            horizontal: axis,
            vertical: axis,
            baro: AxisGains {
                kp: 0.02,
                kv: 0.02,
                kb: 0.0,
                innovation_sigma: 0.6,
            },
            horizontal_velocity: NO_VELOCITY,
            vertical_velocity: NO_VELOCITY,
            gate_sigma: 5.0,
            history_period_s: 0.01,
            output_smoothing_s: 0.25,
            gravity: G,
        }
    }

    /// Flies a vehicle accelerating at `accel` (NED, m/s^2) for `seconds`, with 1 kHz IMU
    /// samples (noise 0.05 m/s^2) and 10 Hz fixes (noise `fix_sigma`) `latency` s old, handed
    /// to the filter as `told_age` s old. Returns the RMS position error over the last half.
    fn fly(
        accel: Vec3,
        seconds: f32,
        latency: f32,
        told_age: f32,
        fix_sigma: f32,
    ) -> (f32, PositionFilter) {
        let g = gains();
        let mut f = PositionFilter::new();
        let mut noise = Noise(5);
        let dt = 0.001;
        let steps = (seconds / dt) as usize;
        let delay = (latency / dt) as usize;
        let truth = |k: usize| {
            let t = k as f32 * dt;
            [
                0.5 * accel[0] * t * t,
                0.5 * accel[1] * t * t,
                0.5 * accel[2] * t * t,
            ]
        };
        let (mut sum, mut count) = (0.0, 0);
        for k in 1..=steps {
            let force = [
                accel[0] + 0.05 * noise.gauss(),
                accel[1] + 0.05 * noise.gauss(),
                accel[2] - G + 0.05 * noise.gauss(),
            ];
            assert!(f.predict(&g, &force, dt));
            if k % 100 == 0 && k > delay {
                let p = truth(k - delay);
                let fix = [
                    p[0] + fix_sigma * noise.gauss(),
                    p[1] + fix_sigma * noise.gauss(),
                    p[2] + fix_sigma * noise.gauss(),
                ];
                f.update_position(&g, &fix, told_age);
            }
            if k > steps / 2 {
                let (p, t) = (f.position(), truth(k));
                sum += (0..3).map(|i| (p[i] - t[i]) * (p[i] - t[i])).sum::<f32>();
                count += 1;
            }
        }
        ((sum / count as f32).sqrt(), f)
    }

    /// A fix's correction reaches the output over [`PositionGains::output_smoothing_s`]: the output does not
    /// jump at the fix and has caught up with the filter a few time constants later, moving
    /// a few millimetres per millisecond on the way; a placing fix is taken whole.
    #[test]
    fn a_correction_blends_into_the_output_and_a_placement_is_taken_whole() {
        let g = gains();
        let mut f = PositionFilter::new();
        let rest = [0.0, 0.0, -G];
        for _ in 0..100 {
            assert!(f.predict(&g, &rest, 1e-3));
        }
        assert_eq!(
            f.update_position(&g, &[3.0, 0.0, 0.0], 0.0),
            FixOutcome::Accepted
        );
        assert!((f.position()[0] - 3.0).abs() < 1e-6, "{:?}", f.position());
        assert_eq!(f.position(), f.filter_position());
        for _ in 0..100 {
            assert!(f.predict(&g, &rest, 1e-3));
        }
        let before = f.position();
        assert_eq!(
            f.update_position(&g, &[4.0, 0.0, 0.0], 0.0),
            FixOutcome::Accepted
        );
        // The second fix since the placement takes half its innovation into the filter.
        assert!(
            f.filter_position()[0] - before[0] > 0.4,
            "{:?}",
            f.filter_position()
        );
        assert!(
            (f.position()[0] - before[0]).abs() < 1e-6,
            "{:?}",
            f.position()
        );
        assert!(f.filter_velocity()[0] > 0.1, "{:?}", f.filter_velocity());
        assert!(f.velocity()[0].abs() < 1e-6, "{:?}", f.velocity());
        let (mut last, mut largest_step) = (f.position()[0], 0.0f32);
        for _ in 0..2000 {
            assert!(f.predict(&g, &rest, 1e-3));
            largest_step = largest_step.max((f.position()[0] - last).abs());
            last = f.position()[0];
        }
        assert!(largest_step < 0.005, "{largest_step}");
        assert!(
            (f.position()[0] - f.filter_position()[0]).abs() < 0.005,
            "{:?} {:?}",
            f.position(),
            f.filter_position()
        );
        assert!((f.velocity()[0] - f.filter_velocity()[0]).abs() < 0.001);
    }

    #[test]
    fn a_hovering_vehicle_is_held_well_within_the_fix_noise() {
        let (rms, f) = fly([0.0; 3], 30.0, 0.1, 0.1, 0.5);
        // The fixes themselves scatter 0.5 m per axis, 0.87 m in 3-D.
        let fix_rms = 0.5 * 3.0f32.sqrt();
        assert!(
            rms < 0.5 * fix_rms,
            "rms {rms} m against {fix_rms} m of the fixes"
        );
        let s = f.status();
        assert!(
            s.aided && s.accepted > 250 && s.gated == 0 && s.invalid == 0,
            "{s:?}"
        );
    }

    #[test]
    fn latency_compensation_removes_the_lag_of_a_late_fix() {
        // 0.2 s late fixes of a vehicle accelerating at 1 m/s^2: compared at the right time
        // the estimate is tight; treated as fresh it lags by about v * latency.
        let accel = [1.0, 0.0, 0.0];
        let (compensated, _) = fly(accel, 10.0, 0.2, 0.2, 0.01);
        let (naive, _) = fly(accel, 10.0, 0.2, 0.0, 0.01);
        assert!(compensated < 0.05, "compensated rms {compensated} m");
        assert!(
            naive > 5.0 * compensated,
            "naive {naive} m, compensated {compensated} m"
        );
    }

    #[test]
    fn an_outlier_fix_is_gated_and_counted_and_leaves_the_estimate_alone() {
        let g = gains();
        let mut f = PositionFilter::new();
        for _ in 0..100 {
            f.predict(&g, &[0.0, 0.0, -G], 0.001);
        }
        // The first fix places the filter, whole.
        assert_eq!(
            f.update_position(&g, &[3.0, -2.0, -1.0], 0.0),
            FixOutcome::Accepted
        );
        assert_eq!(f.position(), [3.0, -2.0, -1.0]);
        let before = (f.position(), f.velocity());
        assert_eq!(
            f.update_position(&g, &[100.0, 0.0, 0.0], 0.0),
            FixOutcome::Gated
        );
        assert_eq!(
            f.update_position(&g, &[0.0, f32::NAN, 0.0], 0.0),
            FixOutcome::Invalid
        );
        assert_eq!(f.update_position(&g, &[0.0; 3], -1.0), FixOutcome::Invalid);
        assert_eq!(f.update_position(&g, &[0.0; 3], 5.0), FixOutcome::TooOld);
        assert!(!f.predict(&g, &[f32::INFINITY, 0.0, 0.0], 0.001));
        assert!(!f.update_baro(&g, f32::NAN));
        assert_eq!((f.position(), f.velocity()), before);
        let s = f.status();
        assert_eq!((s.gated, s.invalid, s.accepted, s.aided), (2, 4, 1, true));
    }

    #[test]
    fn the_barometer_alone_holds_height_and_the_status_counts_dead_reckoning() {
        let g = gains();
        let mut f = PositionFilter::new();
        let mut noise = Noise(9);
        for k in 1..=20_000 {
            // A 0.1 m/s^2 accelerometer bias on the vertical: height would run away unaided.
            f.predict(&g, &[0.0, 0.0, -G + 0.1 + 0.05 * noise.gauss()], 0.001);
            if k % 20 == 0 {
                // Height above sea level: 120 m at the start, 2 m up after the first second.
                let climbed = if k > 1_000 { 2.0 } else { 0.0 };
                assert!(f.update_baro(&g, 120.0 + climbed + 0.3 * noise.gauss()));
            }
        }
        assert!(
            (f.position()[2] + 2.0).abs() < 0.5,
            "down {}",
            f.position()[2]
        );
        let s = f.status();
        assert!(!s.aided && (s.since_fix_s - 20.0).abs() < 0.01, "{s:?}");
    }

    #[test]
    fn after_a_placement_the_fixes_are_averaged_until_the_steady_gain_takes_over() {
        // A steady gain of 0.001 would keep the placing fix's 1 m error for a thousand fixes;
        // as the running mean of ten fixes (nine exact) it is a tenth.
        let mut g = gains();
        g.horizontal = AxisGains {
            kp: 0.001,
            kv: 0.0,
            kb: 0.0,
            innovation_sigma: 1.0,
        };
        let mut f = PositionFilter::new();
        assert_eq!(
            f.update_position(&g, &[1.0, 0.0, 0.0], 0.0),
            FixOutcome::Accepted
        );
        for _ in 0..9 {
            for _ in 0..100 {
                f.predict(&g, &[0.0, 0.0, -G], 0.001);
            }
            assert_eq!(f.update_position(&g, &[0.0; 3], 0.0), FixOutcome::Accepted);
        }
        // The filter's own estimate: the output is still blending the last fixes in.
        assert!(
            (f.filter_position()[0] - 0.1).abs() < 1e-4,
            "{:?}",
            f.filter_position()
        );
    }

    #[test]
    fn the_horizontal_bias_is_handed_over_once() {
        let g = gains();
        let mut f = PositionFilter::new();
        f.bias = [0.1, -0.2, 0.3];
        assert_eq!(f.take_horizontal_bias(), [0.1, -0.2]);
        assert_eq!(f.accel_bias(), [0.0, 0.0, 0.3]);
        assert_eq!(f.take_horizontal_bias(), [0.0, 0.0]);
        // The prediction now integrates the vertical bias only.
        f.predict(&g, &[0.0, 0.0, -G], 1.0);
        assert_eq!(f.velocity()[..2], [0.0, 0.0]);
    }

    #[test]
    fn an_estimate_that_left_its_own_gate_is_placed_again_by_the_fixes() {
        let g = gains();
        let mut f = PositionFilter::new();
        assert_eq!(f.update_position(&g, &[0.0; 3], 0.0), FixOutcome::Accepted);
        let mut outcomes = [FixOutcome::Invalid; 10];
        for o in outcomes.iter_mut() {
            for _ in 0..100 {
                f.predict(&g, &[0.0, 0.0, -G], 0.001);
            }
            // The vehicle is really 10 m north: far outside the gate of 3 m.
            *o = f.update_position(&g, &[10.0, 0.0, 0.0], 0.0);
        }
        // Gated while the estimate is fresh, then placed whole once it has gone unconfirmed
        // for GATE_RESET_S, then accepted.
        assert_eq!(outcomes[0], FixOutcome::Gated);
        assert!(
            outcomes.iter().skip(5).all(|o| *o == FixOutcome::Accepted),
            "{outcomes:?}"
        );
        assert!((f.position()[0] - 10.0).abs() < 1e-3);
        assert_eq!(f.status().resets, 1);
    }
}
