//! Flies the standard scenarios with the default cascade on each spec given and prints metrics.
use synth::control::{FlightController, design};
use synth::model::Model;
use synth::sim::{Scenario, Trajectory, simulate, step_response};

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let only = args.iter().position(|a| a == "--scenario").map(|i| {
        let s = args.remove(i + 1);
        args.remove(i);
        s
    });
    for path in args {
        let spec = synth::load(std::path::Path::new(&path)).expect("spec");
        let a = &spec.airframe;
        let d = design(a).expect("design");
        let mut model = Model::from_airframe(a);
        if std::env::var("FLY_NO_JR").is_ok() {
            for r in &mut model.rotors {
                r.inertia = 0.0;
            }
        }
        let names = Scenario::standard_names(a.rotor_count());
        for name in names
            .iter()
            .filter(|n| only.as_ref().is_none_or(|o| o == *n))
        {
            let Some(mut s) = Scenario::standard(name, a.rotor_count()) else {
                continue;
            };
            if std::env::var("FLY_NO_NOISE").is_ok() {
                s.sensors = Default::default();
            }
            if let Ok(which) = std::env::var("FLY_ONLY") {
                let t = s.sensors;
                s.sensors = Default::default();
                match which.as_str() {
                    "gyro" => s.sensors.gyro_noise = t.gyro_noise,
                    "bias" => s.sensors.gyro_bias = t.gyro_bias,
                    "pos" => s.sensors.position_noise = t.position_noise,
                    "vel" => s.sensors.velocity_noise = t.velocity_noise,
                    _ => {}
                }
            }
            let Some(mut c) = FlightController::new(a, &d) else {
                continue;
            };
            for f in &s.faults {
                c = c.with_failure_at(f.rotor, f.time);
            }
            let r = simulate(&model, &s, &mut c);
            let extra = match &s.trajectory {
                Trajectory::Step { from, to, at } => {
                    let sr = step_response(&r.samples, from, to, *at);
                    format!(
                        " settle {:.2}s overshoot {:.1}%",
                        sr.settling_time_s, sr.overshoot_pct
                    )
                }
                _ => String::new(),
            };
            if std::env::var("FLY_TRACE").is_ok() {
                for smp in r.samples.iter().step_by(
                    std::env::var("FLY_EVERY")
                        .ok()
                        .and_then(|s| s.parse().ok())
                        .unwrap_or(250),
                ) {
                    println!(
                        "  t {:6.2} pos {:7.3} {:7.3} {:7.3} euler {:7.3} {:7.3} {:7.3} rates {:7.3} {:7.3} {:7.3} w {:?}",
                        smp.t,
                        smp.position.x,
                        smp.position.y,
                        smp.position.z,
                        smp.euler[0],
                        smp.euler[1],
                        smp.euler[2],
                        smp.angular_velocity.x,
                        smp.angular_velocity.y,
                        smp.angular_velocity.z,
                        smp.command.iter().map(|w| *w as i64).collect::<Vec<_>>()
                    );
                }
            }
            println!(
                "{:14} {:18} max {:.4} rms {:.4} att {:5.1} tilt {:5.1} sat {:.3} ok {}{}",
                a.name,
                name,
                r.metrics.max_position_error_m,
                r.metrics.rms_position_error_m,
                r.metrics.max_attitude_error_deg,
                r.metrics.max_tilt_deg,
                r.metrics.saturated_fraction,
                r.metrics.envelope_ok,
                extra
            );
        }
    }
}
