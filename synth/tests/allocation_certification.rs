//! Certification of the embedded allocator against clarabel, per example airframe: on demands
//! that mostly saturate, the embedded solution never leaves its bounds and its objective is
//! within 1e-4 relative (or 1e-6 absolute) of the reference optimum.

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use rotorgen_runtime::allocation::AllocationStatus;
use synth::allocation::demands::{demand_set, demand_walk};
use synth::allocation::embedded::{EmbeddedAllocator, EmbeddedTables, WarmStart};
use synth::allocation::{AllocationProblem, AllocationSettings, reference};

const RELATIVE_TOLERANCE: f64 = 1e-4;
const ABSOLUTE_TOLERANCE: f64 = 1e-6;

/// An example spec, else one of the benchmarks' (the twelve-rotor `coax_hexa12`).
fn spec_path(name: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let example = root.join(format!("../specs/{name}.toml"));
    if example.exists() {
        example
    } else {
        root.join(format!("benches/specs/{name}.toml"))
    }
}

/// Summary of one airframe's certification run.
struct Report {
    demands: usize,
    f32_misses: usize,
    saturated: usize,
    worst_excess: f64,
    worst_relative: f64,
    max_iterations: u32,
    bound: u32,
}

fn certify(name: &str, count: usize, seed: u64) -> Report {
    let spec = synth::load_designed(&spec_path(name)).expect("example spec");
    certify_airframe(name, &spec.airframe, count, seed)
}

fn certify_airframe(name: &str, airframe: &synth::Airframe, count: usize, seed: u64) -> Report {
    let problem = AllocationProblem::new(airframe, AllocationSettings::from_spec(airframe));
    let tables = EmbeddedTables::new(&problem).expect("tables");
    let solver = EmbeddedAllocator::new(&tables).expect("rotor count");
    let solver64 = EmbeddedAllocator::new_f64(&tables).expect("rotor count");
    let mut warm64 = WarmStart::default();
    let demands = demand_set(airframe, &problem, count, seed);
    let mut warm = WarmStart::default();
    let mut report = Report {
        demands: demands.len(),
        f32_misses: 0,
        saturated: 0,
        worst_excess: 0.0,
        worst_relative: 0.0,
        max_iterations: 0,
        bound: tables.max_iterations,
    };
    for (k, d) in demands.iter().enumerate() {
        // Alternate runs of warm and cold starts: warm as on the vehicle, cold as after reset.
        if (k / 50) % 2 == 1 {
            warm.clear();
            warm64.clear();
        }
        let embedded = solver.solve(&d.wrench, &d.lo, &d.hi, &mut warm);
        for i in 0..d.lo.len() {
            // The vehicle sees f32 bounds; the result must lie within them exactly.
            let (lo, hi) = ((d.lo[i] as f32) as f64, (d.hi[i] as f32) as f64);
            assert!(
                embedded.u[i] >= lo && embedded.u[i] <= hi,
                "{name} demand {k}: u[{i}] = {} outside [{lo}, {hi}]",
                embedded.u[i]
            );
        }
        assert_ne!(
            embedded.status,
            AllocationStatus::IterationLimit,
            "{name} demand {k}: {d:?}"
        );
        assert_ne!(
            embedded.status,
            AllocationStatus::InvalidDemand,
            "{name} demand {k}"
        );
        if embedded.status != AllocationStatus::Unconstrained {
            report.saturated += 1;
        }
        report.max_iterations = report.max_iterations.max(embedded.iterations);
        let reference = reference::solve(&problem, &d.wrench, &d.lo, &d.hi).expect("clarabel");
        let j = problem.objective(&embedded.u, &d.wrench);
        let excess = j - reference.objective;
        let relative = excess / reference.objective.max(f64::MIN_POSITIVE);
        if !(excess <= ABSOLUTE_TOLERANCE || relative <= RELATIVE_TOLERANCE) {
            report.f32_misses += 1;
            eprintln!(
                "{name} demand {k}: f32 objective {j:e} vs clarabel {:e} (relative {relative:e})\n{d:?}",
                reference.objective
            );
        }
        report.worst_excess = report
            .worst_excess
            .max(excess.min(relative * reference.objective));
        report.worst_relative = report.worst_relative.max(if excess <= ABSOLUTE_TOLERANCE {
            0.0
        } else {
            relative
        });

        // The same algorithm in f64 must be exact: this separates the method from f32 rounding.
        let e64 = solver64.solve(&d.wrench, &d.lo, &d.hi, &mut warm64);
        assert_ne!(
            e64.status,
            AllocationStatus::IterationLimit,
            "{name} demand {k} (f64)"
        );
        report.max_iterations = report.max_iterations.max(e64.iterations);
        let j64 = problem.objective(&e64.u, &d.wrench);
        let excess64 = j64 - reference.objective;
        assert!(
            excess64 <= ABSOLUTE_TOLERANCE || excess64 / reference.objective <= RELATIVE_TOLERANCE,
            "{name} demand {k}: f64 objective {j64:e} vs clarabel {:e}\n{d:?}",
            reference.objective
        );
    }
    assert_eq!(
        report.f32_misses, 0,
        "{name}: f32 missed the tolerance on {} of {} demands",
        report.f32_misses, report.demands
    );
    assert!(report.max_iterations < report.bound);
    eprintln!(
        "{name}: {} demands, {} saturated, f32 misses {}, worst relative excess beyond 1e-6 absolute {:.2e}, max iterations {} (bound {})",
        report.demands,
        report.saturated,
        report.f32_misses,
        report.worst_relative,
        report.max_iterations,
        report.bound
    );
    report
}

const CI_DEMANDS: usize = 10_000;

macro_rules! certify_examples {
    ($($name:ident),*) => {
        $(
            #[test]
            fn $name() {
                let report = certify(stringify!($name), CI_DEMANDS, 0x5eed_0001);
                // The set must actually exercise the constrained solver.
                assert!(report.saturated * 2 > report.demands, "only {} of {} saturated", report.saturated, report.demands);
            }
        )*
    };
}

certify_examples!(
    quad_x,
    quad_plus,
    seed000_hexa,
    hexa_x,
    hexa_x_ppnnpn,
    seed004_hexa,
    coax_x8,
    tilted_hexa,
    coax_hexa12
);

/// One rotor of a random airframe, as factors on the airframe's nominal values.
#[derive(Debug, Clone)]
struct RandomRotor {
    /// Arm angle offset, as a fraction of the sector between arms.
    angle: f64,
    /// Arm length factor.
    radius: f64,
    /// Height, m.
    z: f64,
    /// Thrust coefficient factor.
    ct: f64,
    /// Moment-to-thrust ratio factor.
    km: f64,
    /// Top speed factor.
    omega_max: f64,
}

fn random_rotor() -> impl Strategy<Value = RandomRotor> {
    (
        -0.05f64..0.05,
        0.93f64..1.07,
        -0.03f64..0.03,
        0.95f64..1.05,
        0.9f64..1.1,
        0.97f64..1.03,
    )
        .prop_map(|(angle, radius, z, ct, km, omega_max)| RandomRotor {
            angle,
            radius,
            z,
            ct,
            km,
            omega_max,
        })
}

/// A random airframe as a spec file: an even number of rotors with alternating spins on a ring
/// whose angles, arm lengths, heights, coefficients and top speeds all vary (by up to 5 % of a
/// sector, 7 %, 3 cm, 5 %, 10 % and 3 %), thrust axes tilted by `tilt` (rad) about their arms,
/// alternately one way and the other (a fully actuated airframe when it is not zero), and a
/// mass giving `thrust_to_weight`.
///
/// `coaxial` stacks the rotors in pairs on `n / 2` arms instead (the layout of an X8 or a Y6):
/// each pair shares the arm of its upper rotor, 10 cm apart, spins opposite, and the lower
/// rotor, in the upper one's wake, has 80 % of its `ct`.
fn random_spec(
    rotors: &[RandomRotor],
    radius: f64,
    tilt: f64,
    coaxial: bool,
    thrust_to_weight: f64,
) -> String {
    let n = rotors.len();
    let (ct0, km0, omega0) = (1.1e-5, 0.016, 900.0);
    let mut max_thrust = 0.0;
    let mut text = String::new();
    for (i, r) in rotors.iter().enumerate() {
        let (arm, arms) = if coaxial { (i / 2, n / 2) } else { (i, n) };
        // A lower coaxial rotor sits on its upper rotor's arm.
        let placed = if coaxial { &rotors[2 * arm] } else { r };
        let phi = std::f64::consts::TAU * (arm as f64 + 0.5 + placed.angle) / arms as f64;
        let (x, y) = (
            radius * placed.radius * phi.cos(),
            radius * placed.radius * phi.sin(),
        );
        let lower = coaxial && i % 2 == 1;
        let z = match (coaxial, lower) {
            (false, _) => r.z,
            (true, false) => -0.05,
            (true, true) => 0.05,
        };
        // Tilted about the arm: the axis leans along the tangent of the ring.
        let lean = if i % 2 == 0 { tilt } else { -tilt };
        let axis = [-lean.sin() * phi.sin(), lean.sin() * phi.cos(), -lean.cos()];
        let wake = if lower { 0.8 } else { 1.0 };
        let (ct, omega_max) = (ct0 * r.ct * wake, omega0 * r.omega_max);
        max_thrust += ct * omega_max * omega_max * tilt.cos();
        // Alternating around the ring; in coaxial pairs, the upper rotors alternate by arm and
        // each lower rotor turns against its upper one.
        let ccw = if coaxial {
            (arm + i) % 2 == 0
        } else {
            i % 2 == 0
        };
        let spin = if ccw { "ccw" } else { "cw" };
        text.push_str(&format!(
            "\n[[rotor]]\nposition = [{x}, {y}, {z}]\naxis = {axis:?}\nspin = \"{spin}\"\n\
             ct = {ct}\ncm = {}\nomega_max = {omega_max}\n",
            km0 * r.km * ct
        ));
    }
    let mass = max_thrust / (9.80665 * thrust_to_weight);
    format!(
        "name = \"random\"\n[body]\nmass = {mass}\ninertia = [0.03, 0.03, 0.05]\n\
         [rotor_defaults]\nomega_min = 80.0\ntime_constant = 0.04\n{text}"
    )
}

proptest! {
    // Twelve airframes that pass validation; more than 24 refused ones fails the test, so it
    // cannot pass by generating nothing it checks.
    #![proptest_config(ProptestConfig {
        cases: 12,
        max_global_rejects: 24,
        ..ProptestConfig::default()
    })]

    /// The certification on airframes nobody wrote: whatever the layout, the embedded solver
    /// stays in its bounds, reaches clarabel's optimum and stays under its iteration bound
    /// (`certify_airframe` asserts all of it, on 1,000 demands each).
    #[test]
    fn random_airframes_are_certified(
        rotors in (2usize..=6).prop_flat_map(|k| prop::collection::vec(random_rotor(), 2 * k)),
        radius in 0.12f64..0.45,
        tilt in prop_oneof![2 => Just(0.0), 1 => 0.05f64..0.35],
        coaxial in prop::bool::weighted(0.3),
        thrust_to_weight in 1.8f64..3.0,
        seed in any::<u64>(),
    ) {
        // Tilted quadrotors cannot hover (four rotors, six wrench components to balance), and
        // two coaxial arms cannot roll and pitch.
        let tilt = if rotors.len() >= 6 { tilt } else { 0.0 };
        let coaxial = coaxial && rotors.len() >= 6;
        let text = random_spec(&rotors, radius, tilt, coaxial, thrust_to_weight);
        let spec = synth::load_str_designed(Path::new("random.toml"), text.clone());
        prop_assume!(spec.is_ok(), "refused: {:?}", spec.err());
        let Ok(spec) = spec else { unreachable!() };
        // Shown only when the case fails: the spec to reproduce it with `rotorgen allocate`.
        eprintln!("airframe under test (demand seed {seed}):\n{text}");
        let report = certify_airframe("random", &spec.airframe, 1_000, seed);
        prop_assert_eq!(report.f32_misses, 0, "{}", text);
    }
}

/// Airframes on which the random certification found faults, kept as drawn (proptest's saved
/// seeds stop reproducing them once its strategy changes): the certification must pass on each
/// with its original demand seed, and with a margin, since the second missed by 7.5e-5, inside
/// the 1e-4 tolerance (the third missed by 5e-3 before the held-set rounding check).
#[test]
fn airframes_found_by_the_random_certification() {
    for (file, seed) in [
        ("perturbed_hexa_weak_direction", 16_200_185_988_962_664_623),
        (
            "perturbed_hexa_dropped_direction",
            13_594_003_062_553_721_924,
        ),
        (
            "random_coax10_weak_free_direction",
            17_297_784_451_727_431_829,
        ),
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/allocation")
            .join(format!("{file}.toml"));
        let spec = synth::load_designed(&path).unwrap_or_else(|e| panic!("{e}"));
        let report = certify_airframe(file, &spec.airframe, 1_000, seed);
        assert!(
            report.worst_relative <= 1e-5,
            "{file}: worst relative excess {:e}",
            report.worst_relative
        );
    }
}

/// Mean and maximum iterations of `solver` over `walk`, carrying the active set between calls
/// (`warm`) or resetting it before each (cold).
fn iterations_over(
    solver: &EmbeddedAllocator,
    walk: &[synth::allocation::demands::Demand],
    warm: bool,
) -> (f64, u32) {
    let mut active = WarmStart::default();
    let (mut total, mut max) = (0u64, 0u32);
    for d in walk {
        if !warm {
            active.clear();
        }
        let a = solver.solve(&d.wrench, &d.lo, &d.hi, &mut active);
        assert_ne!(a.status, AllocationStatus::IterationLimit);
        total += u64::from(a.iterations);
        max = max.max(a.iterations);
    }
    (total as f64 / walk.len().max(1) as f64, max)
}

/// On consecutive calls as a vehicle makes them, remembering the active set must pay: the warm
/// start needs clearly fewer iterations on average than starting cold every call, and never
/// more in the worst case. (On unrelated demands, as in the certification set, it must not
/// hurt: that set alternates warm and cold runs and its maximum is checked against the bound.)
#[test]
fn warm_start_pays_on_correlated_demands() {
    for name in ["hexa_x", "coax_x8", "quad_x"] {
        let spec = synth::load_designed(&spec_path(name)).expect("example spec");
        let problem = AllocationProblem::new(
            &spec.airframe,
            AllocationSettings::from_spec(&spec.airframe),
        );
        let tables = EmbeddedTables::new(&problem).expect("tables");
        let solver = EmbeddedAllocator::new(&tables).expect("rotor count");
        let mut walk = Vec::new();
        for (k, start) in demand_set(&spec.airframe, &problem, 20, 7)
            .iter()
            .enumerate()
        {
            let mut active = WarmStart::default();
            walk.extend(demand_walk(
                &spec.airframe,
                &problem,
                start,
                200,
                k as u64,
                |v, lo, hi| solver.solve(v, lo, hi, &mut active).rotor_speed,
            ));
        }
        let (warm_mean, warm_max) = iterations_over(&solver, &walk, true);
        let (cold_mean, cold_max) = iterations_over(&solver, &walk, false);
        eprintln!(
            "{name}: {} calls, iterations warm mean {warm_mean:.2} max {warm_max}, cold mean {cold_mean:.2} max {cold_max}",
            walk.len()
        );
        assert!(
            warm_mean < 0.8 * cold_mean,
            "{name}: warm {warm_mean} vs cold {cold_mean}"
        );
        assert!(
            warm_max <= cold_max,
            "{name}: warm max {warm_max} vs cold {cold_max}"
        );
    }
}

/// A larger sweep with other seeds: `cargo test -p synth --release --test allocation_certification -- --ignored`.
#[test]
#[ignore = "large sweep, run on demand"]
fn large_sweep_all_examples() {
    for name in [
        "quad_x",
        "quad_plus",
        "seed000_hexa",
        "hexa_x",
        "hexa_x_ppnnpn",
        "seed004_hexa",
        "coax_x8",
        "tilted_hexa",
        "coax_hexa12",
    ] {
        for seed in 1..=10u64 {
            certify(name, 20_000, seed);
        }
    }
}

/// After a rotor stops, the cold start must be judged against the optimum with that rotor
/// held, not against the precomputed unconstrained one (which still counts on the stopped
/// rotor and so leaves the others' boxes): in flight after a failure each call's box is one
/// 1 ms motor step around the speeds the previous call chose, and on demands near hover
/// (each component within 0.5 % of its row scale of the hover wrench) under every
/// controllable single failure a call started cold needs one solve or two, and stays exact.
/// Before the failure-aware start coax_x8's took 11.90 on average here (at most 20), and a
/// twelve-rotor frame's design flights spent most of their allocation on such calls.
#[test]
fn a_stopped_rotor_does_not_mislead_the_cold_start() {
    for name in ["coax_x8", "hexa_x_ppnnpn", "coax_hexa12"] {
        let spec = synth::load_designed(&spec_path(name)).expect("example spec");
        let airframe = &spec.airframe;
        let problem = AllocationProblem::new(airframe, AllocationSettings::from_spec(airframe));
        let tables = EmbeddedTables::new(&problem).expect("tables");
        let solver = EmbeddedAllocator::new(&tables).expect("rotor count");
        let failures: Vec<u32> = synth::allocation::demands::controllable_failures(airframe)
            .into_iter()
            .filter(|mask| mask.count_ones() == 1)
            .collect();
        assert!(
            !failures.is_empty(),
            "{name} has no controllable single failure"
        );
        let max_step: Vec<f64> = airframe
            .rotors
            .iter()
            .map(|r| r.max_acceleration * 1e-3)
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(41);
        let hover = [0.0, 0.0, -airframe.body.weight(), 0.0, 0.0, 0.0];
        let mut calls = Vec::new();
        for &failed_mask in &failures {
            // Start at the trim of the failed frame, as the flight settles to it.
            let (lo, hi) = problem.failed_bounds(failed_mask);
            let mut speed = solver
                .solve(&hover, &lo, &hi, &mut WarmStart::default())
                .rotor_speed;
            let mut active = WarmStart::default();
            for _ in 0..50 {
                let mut wrench = hover;
                for (w, scale) in wrench.iter_mut().zip(&problem.row_scale) {
                    *w += 0.005 * scale * rng.random_range(-1.0..1.0);
                }
                let (lo, hi) = problem.rate_bounds(&speed, &max_step, failed_mask);
                speed = solver.solve(&wrench, &lo, &hi, &mut active).rotor_speed;
                calls.push(synth::allocation::demands::Demand {
                    wrench,
                    lo,
                    hi,
                    failed_mask,
                });
            }
        }
        let (mean, max) = iterations_over(&solver, &calls, false);
        eprintln!(
            "{name}: {} cold calls under {} single failures, iterations mean {mean:.2} max {max}",
            calls.len(),
            failures.len()
        );
        assert!(
            mean <= 1.5 && max <= 4,
            "{name}: {mean} solves a cold call on average, at most {max}"
        );
        for (k, d) in calls.iter().enumerate() {
            let a = solver.solve(&d.wrench, &d.lo, &d.hi, &mut WarmStart::default());
            let reference = reference::solve(&problem, &d.wrench, &d.lo, &d.hi).expect("clarabel");
            let excess = problem.objective(&a.u, &d.wrench) - reference.objective;
            assert!(
                excess <= ABSOLUTE_TOLERANCE || excess / reference.objective <= RELATIVE_TOLERANCE,
                "{name} call {k}: excess {excess:e} over {:e}",
                reference.objective
            );
        }
    }
}
