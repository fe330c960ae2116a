//! Random airframes with rotors on opposing and tilted axes (omnicopter-like, some pushing
//! down): the thrust-to-weight the analysis reports is the zero-torque optimum, never the
//! sum at full speed that cancels out, and a spec that loads can carry its weight.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type Placed = ([f64; 3], [f64; 3], bool);

fn spec(rotors: &[Placed], mass: f64) -> String {
    let mut s = format!(
        "name = \"opposing\"\n[body]\nmass = {mass}\ninertia = [0.03, 0.03, 0.05]\n\n\
         [rotor_defaults]\nct = 1.0e-5\ncm = 1.6e-7\nomega_min = 50.0\nomega_max = 1000.0\n\
         time_constant = 0.03\n"
    );
    for (p, a, ccw) in rotors {
        s.push_str(&format!(
            "\n[[rotor]]\nposition = [{}, {}, {}]\naxis = [{}, {}, {}]\nspin = \"{}\"\n",
            p[0],
            p[1],
            p[2],
            a[0],
            a[1],
            a[2],
            if *ccw { "ccw" } else { "cw" }
        ));
    }
    s
}

/// Rotors evenly around the body, alternating spins, each axis tilted at random and a third
/// of them turned to push down.
fn draw(rng: &mut ChaCha8Rng) -> (Vec<Placed>, f64) {
    let n = rng.random_range(6..=10);
    let rotors: Vec<Placed> = (0..n)
        .map(|i| {
            let az = std::f64::consts::TAU * i as f64 / n as f64 + rng.random_range(-0.2..0.2);
            let r = rng.random_range(0.15..0.4);
            let z = rng.random_range(-0.1..0.1);
            let tilt: f64 = rng.random_range(0.0..0.8);
            let dir = rng.random_range(0.0..std::f64::consts::TAU);
            let down = rng.random_bool(0.33);
            let axis_z = if down { tilt.cos() } else { -tilt.cos() };
            let axis = [tilt.sin() * dir.cos(), tilt.sin() * dir.sin(), axis_z];
            ([r * az.cos(), r * az.sin(), z], axis, i % 2 == 0)
        })
        .collect();
    let up: f64 = rotors.iter().map(|(_, a, _)| (-a[2]).max(0.0) * 10.0).sum();
    let mass = (rng.random_range(0.15..0.6) * up / 9.80665).max(0.05);
    (rotors, mass)
}

#[test]
fn thrust_to_weight_is_the_zero_torque_optimum_on_random_opposing_airframes() {
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    let (mut accepted, mut with_downward) = (0, 0);
    let draws = 300;
    for _ in 0..draws {
        let (rotors, mass) = draw(&mut rng);
        let Ok(loaded) =
            synth::load_str_designed(std::path::Path::new("r.toml"), spec(&rotors, mass))
        else {
            continue; // refused with a reason: no crate, nothing more to check
        };
        let a = synth::analyse(&loaded.airframe).expect("an accepted spec is analysed");
        let weight = a.weight_n;
        // Hover is feasible for every accepted spec, so the zero-torque optimum carries it.
        assert!(
            a.max_thrust_n >= weight * (1.0 - 1e-6),
            "{} < {weight}",
            a.max_thrust_n
        );
        // And it is at most what the rotors pointing up at full speed, with those pointing
        // down at idle, could make.
        let b = synth::effectiveness(&loaded.airframe.rotors);
        let bound: f64 = (0..rotors.len())
            .map(|i| {
                let (up, r) = (-b[(2, i)], &loaded.airframe.rotors[i]);
                if up > 0.0 {
                    up * r.u_max()
                } else {
                    up * r.u_min()
                }
            })
            .sum();
        assert!(
            a.max_thrust_n <= bound * (1.0 + 1e-9),
            "{} > {bound}",
            a.max_thrust_n
        );
        let t2w = a.hover.thrust_to_weight;
        assert!((t2w - a.max_thrust_n / weight).abs() < 1e-9 * t2w);
        // The design's thrust limit comes from the same optimum.
        assert!(loaded.design.limits.max_thrust_n <= a.max_thrust_n);
        accepted += 1;
        if rotors.iter().any(|(_, axis, _)| axis[2] > 0.0) {
            with_downward += 1;
        }
    }
    println!(
        "{accepted} of {draws} random opposing airframes accepted, {with_downward} with downward rotors"
    );
    // Not a property that holds by refusal alone.
    assert!(
        accepted >= 30 && with_downward >= 15,
        "{accepted} accepted, {with_downward} with downward rotors"
    );
}
