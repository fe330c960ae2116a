//! Linear analysis of one axis of the cascade at hover, in discrete time exactly as the runtime
//! runs it: the plant (motor lag, rigid body, and for the translational chains the tilt-to-
//! acceleration coupling) discretised with a zero-order hold, one period of computation delay,
//! and the controller's own difference equations (forward-Euler integrals, the rate loop's
//! filtered derivative on the measurement).
//!
//! The closed loop, and the loop opened at any point, are linear maps `x -> x'`; their matrices
//! are read off by applying the step to unit vectors, so the analysis cannot drift from the step
//! it analyses. Margins come from the frequency response of the loop opened at the actuator,
//! evaluated on the unit circle.

use nalgebra::{Complex, DMatrix, DVector};

pub use super::lti::{Discrete, Margins};
pub use crate::numerics::eigenvalues;
use serde::Serialize;

/// Which axis chain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum ChainKind {
    /// Roll or pitch, with the horizontal translation it drives (`a = g * angle`).
    Tilt {
        /// Moment of inertia about the axis, kg m^2.
        inertia: f64,
        /// Gravity, m/s^2.
        gravity: f64,
        /// Rotor spin-up reaction per unit rate of change of commanded torque, s (see
        /// [`ChainKind::Yaw::reaction_lead`]).
        reaction_lead: f64,
        /// Linear drag per unit mass on the translation, 1/s (`v' = g angle - drag v`).
        drag: f64,
    },
    /// Yaw.
    Yaw {
        /// Moment of inertia about z, kg m^2.
        inertia: f64,
        /// Rotor spin-up reaction, s: changing rotor speeds to make torque `f` also makes the
        /// motors' reaction torque `k f'`, so the body sees `f + k f'`. Large on yaw, where the
        /// drag torque is small and the reaction of the same speed pattern adds to it.
        reaction_lead: f64,
    },
    /// Vertical translation, driven by collective thrust.
    Vertical {
        /// Mass, kg.
        mass: f64,
        /// Linear drag per unit mass, 1/s, likewise.
        drag: f64,
    },
}

/// The loops of a chain, innermost first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub enum Level {
    /// Angular rate (torque out).
    Rate,
    /// Attitude (rate setpoint out).
    Attitude,
    /// Velocity (attitude or thrust out).
    Velocity,
    /// Position (velocity setpoint out).
    Position,
}

impl Level {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Level::Rate => "rate",
            Level::Attitude => "attitude",
            Level::Velocity => "velocity",
            Level::Position => "position",
        }
    }
}

/// Where the loop is opened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Break {
    /// At the actuator command (torque or thrust).
    Actuator,
    /// At the setpoint this loop feeds the loop inside it.
    Output(Level),
}

/// Gains of one chain, in the runtime's units.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ChainGains {
    /// Rate P, N m/(rad/s).
    pub rate_kp: f64,
    /// Rate I, N m/rad.
    pub rate_ki: f64,
    /// Rate D (on the measurement), N m/(rad/s^2).
    pub rate_kd: f64,
    /// Rate derivative filter cutoff, rad/s.
    pub derivative_cutoff: f64,
    /// Attitude P, 1/s.
    pub attitude_kp: f64,
    /// Velocity P, 1/s.
    pub velocity_kp: f64,
    /// Velocity I, 1/s^2.
    pub velocity_ki: f64,
    /// Position P, 1/s.
    pub position_kp: f64,
    /// Rate disturbance observer's bandwidth `w_o`, rad/s (its linear gains `gamma = 2 w_o`,
    /// `chi / layer = w_o^2`); 0 when off.
    pub rate_observer_rad_s: f64,
    /// Velocity disturbance observer's bandwidth, rad/s; 0 when off.
    pub velocity_observer_rad_s: f64,
    /// Velocity observer's prediction horizon, s (the runtime's `ObserverGains::lead`).
    pub velocity_observer_lead_s: f64,
    /// Linear drag per unit mass the velocity observer's model explains, 1/s: the plant's
    /// with drag feedforward on (the runtime's `DragModel`), else 0.
    pub velocity_observer_drag: f64,
}

/// One axis: plant, timing and gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chain {
    /// Plant.
    pub kind: ChainKind,
    /// Motor time constant, s.
    pub motor_time_constant: f64,
    /// Base period, s.
    pub period: f64,
    /// Gains.
    pub gains: ChainGains,
}

/// Plant state indices.
struct Layout {
    n_plant: usize,
    rate: Option<usize>,
    angle: Option<usize>,
    velocity: Option<usize>,
    position: Option<usize>,
}

impl Chain {
    /// Plant states up to `level`: the plant is a chain (torque -> rate -> angle -> velocity ->
    /// position), so leaving out the states beyond the outermost closed loop leaves no free
    /// integrators whose poles at 1 would hide the loop's own.
    fn layout(&self, level: Level) -> Layout {
        let (rate, angle, velocity, position) = match self.kind {
            ChainKind::Tilt { .. } => (Some(1), Some(2), Some(3), Some(4)),
            ChainKind::Yaw { .. } => (Some(1), Some(2), None, None),
            ChainKind::Vertical { .. } => (None, None, Some(1), Some(2)),
        };
        let keep = |i: Option<usize>, needed: Level| i.filter(|_| level >= needed);
        let l = Layout {
            n_plant: 0,
            rate: keep(rate, Level::Rate),
            angle: keep(angle, Level::Attitude),
            velocity: keep(velocity, Level::Velocity),
            position: keep(position, Level::Position),
        };
        let n_plant = 1 + [l.rate, l.angle, l.velocity, l.position]
            .iter()
            .flatten()
            .count();
        Layout { n_plant, ..l }
    }

    /// The outermost loop this chain has.
    pub fn outermost(&self) -> Level {
        match self.kind {
            ChainKind::Yaw { .. } => Level::Attitude,
            _ => Level::Position,
        }
    }

    /// The loops this chain has, innermost first.
    pub fn levels(&self) -> impl Iterator<Item = Level> + use<> {
        let (inner, outer) = (self.innermost(), self.outermost());
        [
            Level::Rate,
            Level::Attitude,
            Level::Velocity,
            Level::Position,
        ]
        .into_iter()
        .filter(move |l| *l >= inner && *l <= outer)
    }

    /// The innermost loop this chain has.
    pub fn innermost(&self) -> Level {
        match self.kind {
            ChainKind::Vertical { .. } => Level::Velocity,
            _ => Level::Rate,
        }
    }

    /// Continuous plant `x' = A x + B c` with `c` the actuator command after the delay.
    fn plant(&self, level: Level) -> (DMatrix<f64>, DVector<f64>) {
        let n = self.layout(Level::Position).n_plant;
        let mut a = DMatrix::zeros(n, n);
        let mut b = DVector::zeros(n);
        let tau = self.motor_time_constant.max(1e-6);
        // State 0 is the produced torque or force, lagging the command.
        a[(0, 0)] = -1.0 / tau;
        b[0] = 1.0 / tau;
        // J w' = f + k f' with f' = (c - f) / tau.
        let rigid = |a: &mut DMatrix<f64>, b: &mut DVector<f64>, inertia: f64, k: f64| {
            a[(1, 0)] = (1.0 - k / tau) / inertia;
            b[1] = k / (tau * inertia);
            a[(2, 1)] = 1.0;
        };
        match self.kind {
            ChainKind::Tilt {
                inertia,
                gravity,
                reaction_lead,
                drag,
            } => {
                rigid(&mut a, &mut b, inertia, reaction_lead);
                a[(3, 2)] = gravity;
                a[(3, 3)] = -drag;
                a[(4, 3)] = 1.0;
            }
            ChainKind::Yaw {
                inertia,
                reaction_lead,
            } => rigid(&mut a, &mut b, inertia, reaction_lead),
            ChainKind::Vertical { mass, drag } => {
                a[(1, 0)] = 1.0 / mass;
                a[(1, 1)] = -drag;
                a[(2, 1)] = 1.0;
            }
        }
        let k = self.layout(level).n_plant;
        (
            a.view((0, 0), (k, k)).into_owned(),
            b.rows(0, k).into_owned(),
        )
    }

    /// Zero-order-hold discretisation of the plant over one period.
    fn discrete_plant(&self, level: Level) -> (DMatrix<f64>, DVector<f64>) {
        let (a, b) = self.plant(level);
        let n = a.nrows();
        let mut m = DMatrix::zeros(n + 1, n + 1);
        m.view_mut((0, 0), (n, n)).copy_from(&(a * self.period));
        m.view_mut((0, n), (n, 1)).copy_from(&(b * self.period));
        // An exponential that cannot be computed (only for inputs outside the spec's bounds)
        // becomes NaN, which every margin and pole downstream reports as not finite.
        let e = crate::numerics::expm(&m)
            .unwrap_or_else(|| DMatrix::from_element(n + 1, n + 1, f64::NAN));
        (
            e.view((0, 0), (n, n)).into_owned(),
            e.view((0, n), (n, 1)).column(0).into_owned(),
        )
    }

    /// Number of states: plant, delay, and controller (rate integral, derivative filter,
    /// previous rate, velocity integral, the two observers' state, estimate and filtered slew,
    /// and their lagged wrench).
    fn state_count(&self, level: Level) -> usize {
        self.layout(level).n_plant + 13
    }

    /// One period of the loop with loops beyond `level` switched off, opened at `open` (the
    /// signal there replaced by `input`), returning the next state and the signal computed at
    /// the opening (0 when closed).
    fn step(
        &self,
        plant: &(DMatrix<f64>, DVector<f64>),
        x: &DVector<f64>,
        level: Level,
        open: Option<Break>,
        input: f64,
    ) -> (DVector<f64>, f64) {
        let l = self.layout(level);
        let np = l.n_plant;
        let (delay, ir, df, wp, iv) = (np, np + 1, np + 2, np + 3, np + 4);
        let (zw, dw, zv, dv) = (np + 5, np + 6, np + 7, np + 8);
        // The observers' model of the rotor wrench: the command through the motor lag.
        let (lw, lv) = (np + 9, np + 10);
        let (sw, sv) = (np + 11, np + 12);
        let g = &self.gains;
        let t = self.period;
        let read = |i: Option<usize>| i.map_or(0.0, |i| x[i]);
        let (w, angle, v, p) = (
            read(l.rate),
            read(l.angle),
            read(l.velocity),
            read(l.position),
        );
        let mut next = DVector::zeros(x.len());
        let lag = motor_lag_per_period(self.motor_time_constant, t);
        let (lagged_w, lagged_v) = (
            x[lw] + lag * (x[delay] - x[lw]),
            x[lv] + lag * (x[delay] - x[lv]),
        );
        next[lw] = lagged_w;
        next[lv] = lagged_v;
        let mut opened = 0.0;
        let mut cut = |at: Break, signal: f64| {
            if open == Some(at) {
                opened = signal;
                input
            } else {
                signal
            }
        };

        let v_sp = if level >= Level::Position {
            -g.position_kp * p
        } else {
            0.0
        };
        let v_sp = cut(Break::Output(Level::Position), v_sp);
        let e_v = v_sp - v;
        let (outer, actuator_from_velocity) = if level >= Level::Velocity {
            // Likewise without a velocity integral (seed 003's fuzzy law).
            next[iv] = if g.velocity_ki == 0.0 {
                0.0
            } else {
                x[iv] + g.velocity_ki * e_v * t
            };
            // The velocity observer (`rotorgen_runtime::control::observer`, linear inside its
            // boundary layer) on the model rate the runtime gives it: the thrust vector's
            // acceleration at the attitude the body has, or the thrust commanded last period.
            let model_rate = match self.kind {
                ChainKind::Tilt { gravity, .. } => gravity * angle,
                ChainKind::Vertical { mass, .. } => lagged_v / mass,
                ChainKind::Yaw { .. } => 0.0,
            } - g.velocity_observer_drag * v;
            let d_v = observe(
                &mut next,
                x,
                (zv, dv, sv),
                v,
                model_rate,
                g.velocity_observer_rad_s,
                g.velocity_observer_lead_s,
                t,
            );
            let a_sp = g.velocity_kp * e_v + x[iv] - d_v;
            match self.kind {
                ChainKind::Tilt { gravity, .. } => (a_sp / gravity, None),
                ChainKind::Vertical { mass, .. } => (0.0, Some(mass * a_sp)),
                ChainKind::Yaw { .. } => (0.0, None),
            }
        } else {
            (0.0, None)
        };
        let command = match actuator_from_velocity {
            Some(force) => cut(Break::Output(Level::Velocity), force),
            None => {
                let angle_sp = cut(Break::Output(Level::Velocity), outer);
                let w_sp = if level >= Level::Attitude {
                    g.attitude_kp * (angle_sp - angle)
                } else {
                    0.0
                };
                let w_sp = cut(Break::Output(Level::Attitude), w_sp);
                // Same difference equations as `rotorgen_runtime::control::rate`.
                let wcdt = g.derivative_cutoff.max(0.0) * t;
                let alpha = wcdt / (1.0 + wcdt);
                let d = x[df] + alpha * ((w - x[wp]) / t - x[df]);
                next[df] = d;
                next[wp] = w;
                let e = w_sp - w;
                // A loop without rate integral (seed 004's law) has no integrator state: held
                // at zero, its pole sits at the origin rather than on the unit circle.
                next[ir] = if g.rate_ki == 0.0 {
                    0.0
                } else {
                    x[ir] + g.rate_ki * e * t
                };
                let inertia = match self.kind {
                    ChainKind::Tilt { inertia, .. } | ChainKind::Yaw { inertia, .. } => inertia,
                    ChainKind::Vertical { .. } => 0.0,
                };
                let d_w = if inertia > 0.0 {
                    observe(
                        &mut next,
                        x,
                        (zw, dw, sw),
                        w,
                        lagged_w / inertia,
                        g.rate_observer_rad_s,
                        0.0,
                        t,
                    )
                } else {
                    0.0
                };
                g.rate_kp * e + x[ir] - g.rate_kd * d - inertia * d_w
            }
        };
        let command = cut(Break::Actuator, command);
        // Plant driven by last period's command (the computation delay).
        let (ad, bd) = plant;
        let xp = x.rows(0, np).into_owned();
        let xp_next = ad * xp + bd * x[delay];
        next.rows_mut(0, np).copy_from(&xp_next);
        next[delay] = command;
        (next, opened)
    }
}

/// The fraction of the way a first-order motor of time constant `tau` (s) moves to its command
/// in one period `t` (s): `1 - exp(-t / tau)`.
pub fn motor_lag_per_period(tau: f64, t: f64) -> f64 {
    if tau > 0.0 {
        1.0 - (-t / tau).exp()
    } else {
        1.0
    }
}

/// One period of a disturbance observer of bandwidth `w_o` (0: off) on `measured` with model
/// rate `model_rate` and prediction horizon `lead` (s), states `(z, d, filtered slew)` of `x`
/// written to `next`; returns what the runtime feeds forward in the same period,
/// `d + lead d'_f` with `d'_f` the slew low-passed at `w_o`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn observe(
    next: &mut DVector<f64>,
    x: &DVector<f64>,
    (z, d, f): (usize, usize, usize),
    measured: f64,
    model_rate: f64,
    w_o: f64,
    lead: f64,
    t: f64,
) -> f64 {
    if w_o <= 0.0 {
        return 0.0;
    }
    let s = measured - x[z];
    let slew = w_o * w_o * s;
    next[z] = x[z] + t * (2.0 * w_o * s + model_rate + x[d]);
    next[d] = x[d] + t * slew;
    let wf = w_o * t;
    next[f] = x[f] + wf / (1.0 + wf) * (slew - x[f]);
    next[d] + lead * next[f]
}

impl Chain {
    /// The loop as a linear system: closed (`open = None`, input ignored) or opened at `open`.
    pub fn system(&self, level: Level, open: Option<Break>) -> Discrete {
        let plant = self.discrete_plant(level);
        Discrete::from_step(self.state_count(level), |x, input| {
            self.step(&plant, x, level, open, input)
        })
    }

    /// Closed-loop eigenvalues with loops up to `level` closed.
    pub fn poles(&self, level: Level) -> Vec<Complex<f64>> {
        let sys = self.system(level, None);
        // A matrix whose eigenvalues cannot be computed is reported as unstable.
        eigenvalues(&sys.a).unwrap_or_else(|| vec![Complex::new(f64::INFINITY, 0.0)])
    }

    /// Margins of the loop opened at `open` with loops up to `level` closed. `L = -G` for the
    /// opened map `G`, so that the closed loop is `1 / (1 + L)`.
    pub fn margins(&self, level: Level, open: Break) -> Margins {
        self.system(level, Some(open)).margins(self.period)
    }

    /// Largest closed-loop pole magnitude with every loop of the chain closed (< 1 is stable).
    pub fn spectral_radius(&self) -> f64 {
        self.poles(self.outermost())
            .first()
            .map_or(0.0, |p| p.norm())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn roll() -> Chain {
        let inertia = 0.02;
        let tau = 0.03;
        let wr = 40.0;
        let kp = inertia * wr;
        Chain {
            kind: ChainKind::Tilt {
                inertia,
                gravity: 9.81,
                reaction_lead: 0.0,
                drag: 0.0,
            },
            motor_time_constant: tau,
            period: 0.001,
            gains: ChainGains {
                rate_kp: kp,
                rate_ki: kp * wr / 6.0,
                rate_kd: kp * tau,
                derivative_cutoff: 4.0 / tau,
                attitude_kp: 10.0,
                velocity_kp: 3.0,
                velocity_ki: 1.0,
                position_kp: 1.5,
                rate_observer_rad_s: 0.0,
                velocity_observer_rad_s: 0.0,
                velocity_observer_lead_s: 0.0,
                velocity_observer_drag: 0.0,
            },
        }
    }

    #[test]
    fn a_pure_delay_loop_has_the_textbook_margins() {
        // Rate loop with the motor lag cancelled by the derivative and no integral: L is close to
        // kp / (J s) e^{-1.5 s T}: crossover at kp / J, phase margin 90 deg less the delay.
        let mut c = roll();
        c.gains.rate_ki = 0.0;
        c.gains.derivative_cutoff = 1.0e6;
        let m = c.margins(Level::Rate, Break::Actuator);
        let wc = m.crossover_rad_s.unwrap_or(0.0);
        assert!((wc - 40.0).abs() < 2.0, "{m:?}");
        let expected = 90.0 - (1.5 * 0.001 * wc).to_degrees();
        assert!(
            (m.phase_margin_deg - expected).abs() < 3.0,
            "{m:?} vs {expected}"
        );
    }

    #[test]
    fn the_designed_roll_chain_is_stable_and_too_much_gain_is_not() {
        let c = roll();
        assert!(c.spectral_radius() < 1.0);
        for level in [
            Level::Rate,
            Level::Attitude,
            Level::Velocity,
            Level::Position,
        ] {
            let m = c.margins(level, Break::Actuator);
            assert!(m.meet(40.0, 6.0), "{level:?}: {m:?}");
        }
        // The observers, at the design's ratios, are states of the same loop.
        let mut observed = c;
        observed.gains.rate_observer_rad_s = 0.5 * 40.0;
        observed.gains.velocity_observer_rad_s = 4.0 * 3.0;
        assert!(observed.spectral_radius() < 1.0);
        assert_ne!(
            observed.margins(Level::Velocity, Break::Actuator),
            c.margins(Level::Velocity, Break::Actuator),
            "the velocity observer is in the analysed loop"
        );
        // So is its prediction, and at the design's lead it keeps the loop stable.
        let mut led = observed;
        led.gains.velocity_observer_lead_s = 1.25 * 2.0 / (4.0 * 3.0);
        assert!(led.spectral_radius() < 1.0);
        assert_ne!(
            led.margins(Level::Velocity, Break::Actuator),
            observed.margins(Level::Velocity, Break::Actuator),
            "the observer's lead is in the analysed loop"
        );
        let mut hot = c;
        hot.gains.rate_kp *= 40.0;
        hot.gains.rate_kd *= 40.0;
        assert!(hot.spectral_radius() > 1.0);
        assert!(!hot.margins(Level::Rate, Break::Actuator).meet(0.0, 0.0));
    }
}
