//! The controller section of `rotorgen check`: gains, bandwidths, margins and closed-loop poles
//! of the synthesised cascade.

use std::fmt::Write as _;

use synth::control::Design;
use synth::control::design::{MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG};

fn figure(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "inf".to_string()
    }
}

/// `[a, b, c] unit`, each to four significant figures.
fn vector(v: &[f64; 3], unit: &str) -> String {
    format!("[{:.4e}, {:.4e}, {:.4e}] {unit}", v[0], v[1], v[2])
}

/// The readable section.
pub fn text(d: &Design) -> String {
    let mut out = String::new();
    let w = &mut out;
    let law = match d.attitude_law {
        synth::spec::AttitudeLawChoice::Geometric => "geometric (SO(3))",
        synth::spec::AttitudeLawChoice::Euler => "Euler angles (Z-Y-X)",
    };
    let _ = writeln!(
        w,
        "\nController ({} synthesis; attitude law {law}; loops at {} Hz, attitude every {}, position every {} periods)",
        match d.synthesis {
            synth::spec::Synthesis::Lqr => "LQR",
            other => other.name(),
        },
        d.rate_hz,
        d.attitude_divider,
        d.position_divider
    );
    let l = &d.limits;
    let _ = writeln!(
        w,
        "  limits: tilt {:.1} deg, body rate {:.0}/{:.0} deg/s (roll-pitch/yaw), speed {:.1} m/s, accel {:.2} m/s^2, thrust {:.2}..{:.2} N",
        l.max_tilt_rad.to_degrees(),
        l.max_rate_rad_s[0].to_degrees(),
        l.max_rate_rad_s[2].to_degrees(),
        l.max_speed_m_s,
        l.max_accel_m_s2,
        l.min_thrust_n,
        l.max_thrust_n
    );
    let r = &d.rate;
    let _ = writeln!(
        w,
        "  rate PID      kp {} N m s/rad, ki {}, kd {}; derivative filter {:.1} rad/s",
        triple(&r.kp),
        triple(&r.ki),
        triple(&r.kd),
        r.derivative_cutoff
    );
    let _ = writeln!(w, "  attitude P    kp {} 1/s", triple(&d.attitude_kp));
    let p = &d.position;
    let _ = writeln!(
        w,
        "  velocity PI   kp {} 1/s, ki {} 1/s^2 (x, y, z)",
        triple(&p.kv),
        triple(&p.ki)
    );
    let _ = writeln!(w, "  position P    kp {} 1/s", triple(&p.kp));
    let _ = writeln!(
        w,
        "  motor lag {:.1} ms; largest rate crossover with the margins (rate loop alone): {:.2} Hz",
        d.motor_time_constant_s * 1e3,
        d.achievable_rate_bandwidth_hz
    );
    if let Some(r) = &d.reaction_limit {
        let _ = writeln!(
            w,
            "  held there by the rotors' spin-up reaction: speeding a tilted rotor up for roll or pitch torque first twists the body the other way (a right-half-plane zero at {:.2} Hz); without it the margins would allow {:.2} Hz",
            r.zero_hz, r.without_hz
        );
    }
    if d.authority_binds() {
        let _ = writeln!(
            w,
            "  torque authority caps the rate crossover at {:.2} Hz (a {} rad/s rate error asks for all of it){}",
            d.authority_rate_bandwidth_hz,
            synth::control::design::SATURATING_RATE_ERROR_RAD_S,
            if d.tuning.authority_capped {
                "; this design is held to it"
            } else {
                "; this design is not held to it (no design held to it passed)"
            }
        );
    }
    let _ = writeln!(
        w,
        "\n  Loops (discrete linear model at hover with motor lag and one period of delay;\n  margins with the loop and those inside it closed, opened at the actuator)"
    );
    let _ = writeln!(
        w,
        "  {:<9} {:<9} {:>12} {:>10} {:>10}  {:>12}",
        "axis", "loop", "crossover Hz", "phase deg", "gain dB", "|pole| max"
    );
    for c in &d.chains {
        for (k, lp) in c.loops.iter().enumerate() {
            let radius = if k == 0 {
                format!("{:.6}", c.spectral_radius)
            } else {
                String::new()
            };
            let _ = writeln!(
                w,
                "  {:<9} {:<9} {:>12} {:>10} {:>10}  {:>12}",
                c.name,
                lp.level.name(),
                lp.bandwidth_hz.map_or("-".into(), |b| figure(b, 2)),
                figure(lp.margins.phase_margin_deg, 1),
                figure(lp.margins.gain_margin_db, 1),
                radius
            );
        }
    }
    if let Some(l) = &d.lqr {
        let _ = writeln!(
            w,
            "\n  LQR (synthesis = \"lqr\"): wrench = feedforward - K e on the 12-state hover error; the\n  loops above serve only the non-finite-input fallback"
        );
        let _ = writeln!(
            w,
            "  Riccati residual {:.2e}; largest closed-loop pole with motor lag and delay {:.6}",
            l.residual, l.spectral_radius
        );
        for (axis, m) in &l.margins {
            let _ = writeln!(
                w,
                "  {:<4} loop-at-a-time at the actuator: phase {} deg, gain {} dB, crossover {} Hz",
                axis,
                figure(m.phase_margin_deg, 1),
                figure(m.gain_margin_db, 1),
                m.crossover_rad_s
                    .map_or("-".into(), |c| figure(c / std::f64::consts::TAU, 2))
            );
        }
    }
    if let Some(b) = &d.backstepping {
        let _ = writeln!(
            w,
            "\n  Backstepping (synthesis = \"backstepping\", seed 004): replaces the loops above, which\n  serve its derivation and the non-finite-input fallback"
        );
        let _ = writeln!(
            w,
            "  position PID on the surface r = e' + Lambda e: Lambda {}, k_r {}, k_i {} (x, y, z; horizontal\n  loops at {:.2} of the cascade's)",
            vector(&b.lambda, "1/s"),
            vector(&b.kr, "1/s"),
            vector(&b.ki, "1/s^2"),
            b.position_scale
        );
        let _ = writeln!(
            w,
            "  attitude: C_xi {}, C_Omega {} ({:.2} of the authority-scaled seed gains); differentiator\n  kappa {:.3} s; linearised, both differentiator cases: worst {} deg, {} dB",
            vector(&b.c_attitude, "1/s"),
            vector(&b.c_rate, "1/s"),
            b.attitude_scale,
            b.kappa_s,
            figure(b.phase_margin_deg, 1),
            figure(b.gain_margin_db, 1)
        );
    }
    if let Some(p) = &d.euler_pid {
        let _ = writeln!(
            w,
            "\n  Euler PID (synthesis = \"euler_pid\", seed 001): replaces the loops above, which serve\n  its derivation and the non-finite-input fallback"
        );
        let _ = writeln!(
            w,
            "  position PID kp {}, ki {} on int(e' + w e) with w {}, kd {} (x, y, z; horizontal loops at\n  {:.2} of the cascade's)",
            vector(&p.position_kp, "1/s^2"),
            vector(&p.position_ki, "1/s^2"),
            vector(&p.integral_weight, "1/s"),
            vector(&p.position_kd, "1/s"),
            p.position_scale
        );
        let _ = writeln!(
            w,
            "  attitude PID kp {}, ki {}, kd {} ({:.2} of the cascade's gains, no rate D);\n  worst {} deg, {} dB",
            vector(&p.attitude_kp, "N m/rad"),
            vector(&p.attitude_ki, "N m/(rad s)"),
            vector(&p.attitude_kd, "N m s/rad"),
            p.attitude_scale,
            figure(p.phase_margin_deg, 1),
            figure(p.gain_margin_db, 1)
        );
    }
    if let Some(f) = &d.fuzzy {
        let _ = writeln!(
            w,
            "\n  Fuzzy (synthesis = \"fuzzy\", seed 003): Takagi-Sugeno-Kang controllers, 5 membership functions\n  per input, consequents O(i+j); replace the loops above, which serve their derivation and the\n  non-finite-input fallback. Each is the PD kp e + kd e' within one scale (s_e, s_d) of zero and\n  saturates at its output limit"
        );
        let names = ["x", "y", "altitude", "roll", "pitch", "yaw"];
        let units = [
            ("1/s^2", "1/s", "m", "m/s^2"),
            ("1/s^2", "1/s", "m", "m/s^2"),
            ("1/s^2", "1/s", "m", "m/s^2"),
            ("N m/rad", "N m s/rad", "rad", "N m"),
            ("N m/rad", "N m s/rad", "rad", "N m"),
            ("N m/rad", "N m s/rad", "rad", "N m"),
        ];
        for ((name, t), (kp, kd, e, u)) in names
            .iter()
            .zip(f.position.iter().chain(&f.attitude))
            .zip(units)
        {
            let _ = writeln!(
                w,
                "  {name:<8} kp {} {kp}, kd {} {kd}, s_e {} {e}, s_d {} {e}/s, output limit {} {u}",
                figure(t.kp, 4),
                figure(t.kd, 4),
                figure(t.error_scale, 4),
                figure(t.rate_scale, 4),
                figure(t.limit, 4),
            );
        }
        let _ = writeln!(
            w,
            "  (attitude at {:.2} of the cascade's gains, horizontal position at {:.2}; worst {} deg, {} dB)",
            f.attitude_scale,
            f.position_scale,
            figure(f.phase_margin_deg, 1),
            figure(f.gain_margin_db, 1)
        );
    }
    let (pm, gm) = d.worst_margins();
    let stable = d.chains.iter().all(|c| c.spectral_radius < 1.0);
    let _ = writeln!(
        w,
        "  worst: {} deg, {} dB (required {MIN_PHASE_MARGIN_DEG} deg, {MIN_GAIN_MARGIN_DB} dB); closed loop {}",
        figure(pm, 1),
        figure(gm, 1),
        if stable {
            "stable (every pole inside the unit circle)"
        } else {
            "UNSTABLE"
        }
    );
    out
}

fn triple(x: &[f64; 3]) -> String {
    format!("[{:.4e}, {:.4e}, {:.4e}]", x[0], x[1], x[2])
}
