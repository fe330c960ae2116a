//! Reference trajectories with the derivatives a controller feeds forward: position, velocity,
//! acceleration and jerk (world NED) and yaw with its rate.

use nalgebra::Vector3;
use serde::Serialize;

/// The reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ReferencePoint {
    /// Position, m.
    pub position: Vector3<f64>,
    /// Velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Acceleration, m/s^2.
    pub acceleration: Vector3<f64>,
    /// Jerk, m/s^3.
    pub jerk: Vector3<f64>,
    /// Heading, rad.
    pub yaw: f64,
    /// Heading rate, rad/s.
    pub yaw_rate: f64,
}

/// A reference trajectory.
#[derive(Debug, Clone, PartialEq)]
pub enum Trajectory {
    /// Hold a point.
    Hover {
        /// Where, m (NED).
        position: Vector3<f64>,
        /// Heading, rad.
        yaw: f64,
    },
    /// Jump from `from` to `to` at time `at` (no feedforward: a step response).
    Step {
        /// Before the step, m.
        from: Vector3<f64>,
        /// After the step, m.
        to: Vector3<f64>,
        /// Step time, s.
        at: f64,
    },
    /// Seed 004's vertical helix: `x = 0.5 cos(0.5 t)`, `y = 0.5 sin(0.5 t)`, climbing from 1 m
    /// at 0.1 m/s (the paper's z is up; here `z = -(1 + 0.1 t)`), yaw 0.1 rad.
    Seed004Helix,
    /// Seed 004's horizontal rectangle: `x = 0.8 (t - 5)` on [5, 10], 4 on [10, 15],
    /// `0.8 (20 - t)` on [15, 20]; `y = 0.6 (t - 10)` on [10, 15], 3 on [15, 20],
    /// `0.6 (25 - t)` on [20, 25]; altitude held at `altitude` (m, NED z).
    Seed004Rectangle {
        /// NED z to hold, m (negative is up).
        altitude: f64,
    },
    /// A horizontal circle about the world origin at height `altitude`, starting at
    /// `(radius, 0)` from rest and reaching `speed` along it after `ramp` s (the angular rate
    /// follows the minimum-jerk blend, so acceleration and jerk stay continuous), counter-clockwise
    /// seen from above (north, then east), heading 0.
    Circle {
        /// Radius, m.
        radius: f64,
        /// Speed along the circle once up to speed, m/s.
        speed: f64,
        /// NED z to hold, m (negative is up).
        altitude: f64,
        /// Time to reach `speed` from rest, s.
        ramp: f64,
    },
    /// Rest-to-rest minimum-jerk (quintic) legs through waypoints, each leg `leg_duration` s:
    /// position, velocity and acceleration are continuous (zero at every waypoint), jerk is
    /// bounded.
    Waypoints {
        /// Waypoints, m (NED); the first is the start.
        points: Vec<Vector3<f64>>,
        /// Duration of each leg, s.
        leg_duration: f64,
        /// Heading, rad.
        yaw: f64,
    },
}

impl Trajectory {
    /// Seed 003's octagonal helix as rotorgen flies it (the paper gives no dimensions): a
    /// regular octagon of circumradius 2 m, one side every 3 s, climbing 0.25 m per side from
    /// 1 m up, two turns.
    pub fn octagonal_helix() -> Self {
        let mut points = vec![Vector3::new(2.0, 0.0, -1.0)];
        for k in 1..=16 {
            let angle = std::f64::consts::FRAC_PI_4 * k as f64;
            points.push(Vector3::new(
                2.0 * angle.cos(),
                2.0 * angle.sin(),
                -1.0 - 0.25 * k as f64,
            ));
        }
        Trajectory::Waypoints {
            points,
            leg_duration: 3.0,
            yaw: 0.0,
        }
    }

    /// The standard `circle` scenario's: 2 m radius at 2 m/s, 1 m up, reaching speed in 3 s.
    pub fn standard_circle() -> Self {
        Trajectory::Circle {
            radius: 2.0,
            speed: 2.0,
            altitude: -1.0,
            ramp: 3.0,
        }
    }

    /// The reference at time `t` (s).
    pub fn sample(&self, t: f64) -> ReferencePoint {
        match self {
            Trajectory::Circle {
                radius,
                speed,
                altitude,
                ramp,
            } => circle(*radius, *speed, *altitude, *ramp, t),
            Trajectory::Hover { position, yaw } => ReferencePoint {
                position: *position,
                yaw: *yaw,
                ..Default::default()
            },
            Trajectory::Step { from, to, at } => ReferencePoint {
                position: if t < *at { *from } else { *to },
                ..Default::default()
            },
            Trajectory::Seed004Helix => {
                let (s, c) = (0.5 * t).sin_cos();
                ReferencePoint {
                    position: Vector3::new(0.5 * c, 0.5 * s, -(1.0 + 0.1 * t)),
                    velocity: Vector3::new(-0.25 * s, 0.25 * c, -0.1),
                    acceleration: Vector3::new(-0.125 * c, -0.125 * s, 0.0),
                    jerk: Vector3::new(0.0625 * s, -0.0625 * c, 0.0),
                    yaw: 0.1,
                    yaw_rate: 0.0,
                }
            }
            Trajectory::Seed004Rectangle { altitude } => {
                let (x, vx) = if t < 5.0 {
                    (0.0, 0.0)
                } else if t < 10.0 {
                    (0.8 * (t - 5.0), 0.8)
                } else if t < 15.0 {
                    (4.0, 0.0)
                } else if t < 20.0 {
                    (0.8 * (20.0 - t), -0.8)
                } else {
                    (0.0, 0.0)
                };
                let (y, vy) = if t < 10.0 {
                    (0.0, 0.0)
                } else if t < 15.0 {
                    (0.6 * (t - 10.0), 0.6)
                } else if t < 20.0 {
                    (3.0, 0.0)
                } else if t < 25.0 {
                    (0.6 * (25.0 - t), -0.6)
                } else {
                    (0.0, 0.0)
                };
                ReferencePoint {
                    position: Vector3::new(x, y, *altitude),
                    velocity: Vector3::new(vx, vy, 0.0),
                    ..Default::default()
                }
            }
            Trajectory::Waypoints {
                points,
                leg_duration,
                yaw,
            } => {
                let Some(first) = points.first() else {
                    return ReferencePoint::default();
                };
                let legs = points.len().saturating_sub(1);
                if legs == 0 || t <= 0.0 || *leg_duration <= 0.0 {
                    return ReferencePoint {
                        position: *first,
                        yaw: *yaw,
                        ..Default::default()
                    };
                }
                let leg = ((t / leg_duration).floor() as usize).min(legs);
                if leg >= legs {
                    return ReferencePoint {
                        position: points[legs],
                        yaw: *yaw,
                        ..Default::default()
                    };
                }
                let (a, b) = (points[leg], points[leg + 1]);
                let d = *leg_duration;
                let s = (t - leg as f64 * d) / d;
                // Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 and its derivatives in time.
                let p = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
                let v = 30.0 * s * s * (1.0 - s) * (1.0 - s) / d;
                let acc = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (d * d);
                let jerk = 60.0 * (1.0 - 6.0 * s + 6.0 * s * s) / (d * d * d);
                let delta = b - a;
                ReferencePoint {
                    position: a + delta * p,
                    velocity: delta * v,
                    acceleration: delta * acc,
                    jerk: delta * jerk,
                    yaw: *yaw,
                    yaw_rate: 0.0,
                }
            }
        }
    }
}

/// [`Trajectory::Circle`] at `t`: the phase `theta` has rate `omega = (speed / radius) b(t /
/// ramp)` with `b` the minimum-jerk blend, so `theta = (speed / radius) ramp B(t / ramp)` with
/// `B = 2.5 s^4 - 3 s^5 + s^6` its integral, and linear in `t` after the ramp.
fn circle(radius: f64, speed: f64, altitude: f64, ramp: f64, t: f64) -> ReferencePoint {
    let rate = if radius > 0.0 { speed / radius } else { 0.0 };
    let t = t.max(0.0);
    let (theta, omega, alpha, alpha_dot) = if ramp > 0.0 && t < ramp {
        let s = t / ramp;
        let blend = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        let integral = s.powi(4) * (2.5 - 3.0 * s + s * s);
        let d_blend = 30.0 * s * s * (1.0 - s) * (1.0 - s);
        let dd_blend = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s);
        (
            rate * ramp * integral,
            rate * blend,
            rate * d_blend / ramp,
            rate * dd_blend / (ramp * ramp),
        )
    } else {
        // The ramp's integral B(1) = 0.5: half the ramp's time at full rate.
        (
            rate * (0.5 * ramp.max(0.0) + (t - ramp.max(0.0))),
            rate,
            0.0,
            0.0,
        )
    };
    let (sin, cos) = theta.sin_cos();
    let radial = Vector3::new(cos, sin, 0.0);
    let tangent = Vector3::new(-sin, cos, 0.0);
    ReferencePoint {
        position: radial * radius + Vector3::new(0.0, 0.0, altitude),
        velocity: tangent * (radius * omega),
        acceleration: (tangent * alpha - radial * (omega * omega)) * radius,
        jerk: (tangent * (alpha_dot - omega.powi(3)) - radial * (3.0 * omega * alpha)) * radius,
        yaw: 0.0,
        yaw_rate: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Derivatives must be the time derivatives of what they accompany.
    fn check_derivatives(traj: &Trajectory, times: &[f64]) {
        let h = 1e-5;
        for &t in times {
            let (m, p, c) = (traj.sample(t - h), traj.sample(t + h), traj.sample(t));
            let dv = (p.position - m.position) / (2.0 * h);
            let da = (p.velocity - m.velocity) / (2.0 * h);
            let dj = (p.acceleration - m.acceleration) / (2.0 * h);
            assert!((dv - c.velocity).norm() < 1e-6, "{traj:?} v at {t}");
            assert!((da - c.acceleration).norm() < 1e-6, "{traj:?} a at {t}");
            assert!((dj - c.jerk).norm() < 1e-5, "{traj:?} j at {t}");
        }
    }

    #[test]
    fn helix_derivatives_are_consistent() {
        check_derivatives(&Trajectory::Seed004Helix, &[0.3, 2.0, 7.7, 19.0]);
        let start = Trajectory::Seed004Helix.sample(0.0);
        assert_eq!(start.position, Vector3::new(0.5, 0.0, -1.0));
    }

    #[test]
    fn waypoint_legs_are_smooth_and_rest_at_waypoints() {
        let traj = Trajectory::octagonal_helix();
        check_derivatives(&traj, &[0.7, 4.1, 8.9, 13.3, 30.2]);
        for k in 0..=16 {
            let r = traj.sample(3.0 * k as f64);
            assert!(
                r.velocity.norm() < 1e-12 && r.acceleration.norm() < 1e-12,
                "waypoint {k}"
            );
        }
        let end = traj.sample(1000.0);
        assert!((end.position - Vector3::new(2.0, 0.0, -5.0)).norm() < 1e-12);
    }

    #[test]
    fn circle_starts_at_rest_and_runs_at_its_speed_on_its_radius() {
        let c = Trajectory::standard_circle();
        check_derivatives(&c, &[0.4, 1.5, 2.9, 3.1, 7.0, 15.5]);
        let start = c.sample(0.0);
        assert_eq!(start.position, Vector3::new(2.0, 0.0, -1.0));
        assert!(start.velocity.norm() < 1e-12 && start.acceleration.norm() < 1e-12);
        for t in [3.0, 6.0, 12.0] {
            let r = c.sample(t);
            let horizontal = Vector3::new(r.position.x, r.position.y, 0.0);
            assert!((horizontal.norm() - 2.0).abs() < 1e-12, "{t}");
            assert!((r.velocity.norm() - 2.0).abs() < 1e-12, "{t}");
            // Centripetal v^2 / r = 2 m/s^2 toward the centre.
            assert!((r.acceleration + horizontal).norm() < 1e-9, "{t}");
        }
    }

    #[test]
    fn rectangle_follows_the_paper_legs() {
        let r = Trajectory::Seed004Rectangle { altitude: -1.0 };
        assert_eq!(r.sample(7.5).position, Vector3::new(2.0, 0.0, -1.0));
        assert_eq!(r.sample(12.5).position, Vector3::new(4.0, 1.5, -1.0));
        assert!((r.sample(17.5).position - Vector3::new(2.0, 3.0, -1.0)).norm() < 1e-12);
        assert!((r.sample(22.5).position - Vector3::new(0.0, 1.5, -1.0)).norm() < 1e-12);
        assert_eq!(r.sample(12.5).velocity, Vector3::new(0.0, 0.6, 0.0));
    }
}
