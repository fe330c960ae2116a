//! Design to the acceptance criteria: after the analytic design, fly the acceptance scenarios
//! (the same [`crate::verify`] checks a generated crate's tests assert, on the nonlinear model)
//! and, when one fails, search the free choices of the design ([`Tuning`]) for one that passes
//! every check with the margins held; or say which criterion no tuning meets, by how much, and
//! which spec fields limit it.
//!
//! The search is deterministic and bounded: for each loop structure of [`STRUCTURES`] in order,
//! the designs along a damping path ([`DAMPING`]) are made analytically (one whose loops miss
//! the margins is skipped without flying), fly the step side by side (the cheapest check, and
//! the one the damping trades against disturbance rejection), and the least damped that passes
//! flies the acceptance: first its [`SCREEN`], the flights that fail most often, with every
//! check that failed an earlier acceptance of the same search, and the rest only when those
//! pass; when only turbulence fails it, or every failing figure is within [`NEAR_MISS`] of
//! its limit, the path's most damped point that passes the step flies one more. When the torque authority caps the rate loop below what the
//! margins allow ([`RateLimit::authority_binds`]), the structures are walked twice, capped and
//! then uncapped. An LQR spec is designed at each of [`LQR_TRACKING_SHARES`] in turn instead;
//! a spec that leaves `synthesis` out and whose cascade tunings all fail gets the same LQR
//! designs after them, and the LQR law where one passes. At most [`MAX_DESIGNS`] designs and
//! steps and [`MAX_FULL_EVALUATIONS`] acceptances, whatever the airframe.

use rayon::prelude::*;
use serde::Serialize;

use crate::control::{Design, DesignError, RateLimit, Tuning, design_tuned_within};
use crate::model::Model;
use crate::sim::Scenario;
use crate::spec::Airframe;
use crate::spec::sensors::PositionSourceKind;
use crate::verify::{Check, Criterion, Thresholds, controllable_failures, criteria};

/// Most acceptances (screened or whole) one search flies: one per loop structure, and a second
/// on the structure's most damped point when only turbulence failed the first.
/// Twice that when the torque authority caps the rate loop (the structures are walked capped,
/// then uncapped).
/// One more for each LQR design ([`LQR_TRACKING_SHARES`]).
pub const MAX_FULL_EVALUATIONS: usize = 2 * 2 * STRUCTURES.len() + LQR_TRACKING_SHARES.len();

/// Most designs (and steps) one search makes: every point of every structure's damping path,
/// twice when the torque authority caps the rate loop, and the LQR designs.
pub const MAX_DESIGNS: usize = 2 * STRUCTURES.len() * DAMPING.len() + LQR_TRACKING_SHARES.len();

/// The LQR law's tracking shares the search designs, in order ([`Tuning::lqr_tracking_share`]:
/// the position and velocity excursions of Bryson's rule, as a share of
/// `control::lqr::STATE_SCALE`'s): the default, then tighter. An LQR spec is designed at each
/// in turn until one passes; so is a spec that leaves `synthesis` out once every cascade
/// tuning has failed. Measured on the CI sample's random airframes refused in unmodelled
/// aerodynamics (2026-12-24; `rotorgen check` with `synthesis = "lqr"` added): at 0.25 four of
/// the twenty pass, at 0.125 three more, at 0.0625 one more, while one of the first four then
/// fails a rotor failure's yaw rate, so the shares are tried loosest first.
pub const LQR_TRACKING_SHARES: [f64; 3] =
    [crate::control::lqr::DEFAULT_TRACKING_SHARE, 0.125, 0.0625];

/// The checks an acceptance flies first, side by side; the rest fly only when these pass. Over
/// the examples and `tests/acceptance/` every acceptance that failed failed the circle in
/// unmodelled aerodynamics, often with its helix (measured 2026-12-22), so a design that will
/// fail is known after two flights instead of all of them: a tenth of the simulated time.
/// A design that passes flies every check, so what passes is unchanged.
pub const SCREEN: [Check; 2] = [Check::AeroCircle, Check::AeroHelix];

/// Loop structures the search tries, in order: `(rate_fraction, attitude_separation,
/// velocity_separation)`. The default first; then a slower rate loop with the outer loops
/// closer (for airframes whose outer loops are too slow), a faster rate loop with the attitude
/// loop further out (for slow motors whose velocity loop misses its margins), and the
/// combinations between, from the grid study in docs/control.md; last, the fastest rate loop
/// with the velocity loop closest (for airframes whose position loop is too slow to follow the
/// drag of unmodelled aerodynamics around the circle: the tilted hexacopter's); after it, a
/// rate loop at 0.9 of its largest crossover with the attitude loop 4 and 5 times below (for
/// slow frames whose outer loops settle the step too late: three of the CI sample's random
/// airframes at 2.4 to 2.9 s instead of 3.0 to 3.4).
pub const STRUCTURES: [(f64, f64, f64); 10] = [
    (0.6, 4.0, 3.0),
    (0.45, 4.0, 2.5),
    (0.75, 5.0, 2.5),
    (0.6, 5.0, 3.0),
    (0.45, 4.0, 4.0),
    (0.75, 4.0, 3.0),
    (0.45, 3.0, 3.0),
    (0.75, 4.0, 2.5),
    (0.9, 4.0, 2.5),
    (0.9, 5.0, 2.5),
];

/// How far past its limit (a fraction of the limit) every failing figure of an acceptance may
/// be for the path's most damped point that passes the step to fly one more.
pub const NEAR_MISS: f64 = 0.25;

/// Damping steps along each structure's path, in (0..=1): the position loop moves from 2 to 3
/// times below the velocity loop and the velocity integral's corner from 4 to 16 times below
/// its crossover. The least damping that passes the step is kept: more damping slows the
/// rejection of disturbances that the helices and turbulence judge.
pub const DAMPING: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];

/// The tuning of `structure` at damping `d`, its rate fraction taken of the authority's cap
/// too when `authority_capped` ([`Tuning::authority_capped`]).
pub fn tuning_at(structure: (f64, f64, f64), d: f64, authority_capped: bool) -> Tuning {
    Tuning {
        rate_fraction: structure.0,
        attitude_separation: structure.1,
        velocity_separation: structure.2,
        position_separation: 2.0 + d,
        integral_ratio: 4.0 * 4f64.powf(d),
        authority_capped,
        lqr_tracking_share: None,
    }
}

/// What one step of the search designs: a loop structure along its damping path, capped by
/// the torque authority or not, or the LQR law at one tracking share (its cascade gains, the
/// non-finite-input fallback, at the default structure, unsearched).
#[derive(Debug, Clone, Copy)]
enum Candidate {
    Cascade {
        capped: bool,
        structure: (f64, f64, f64),
    },
    Lqr {
        share: f64,
    },
}

impl Candidate {
    /// Whether its design's law is not the spec's: the LQR law on a spec that left the law out
    /// (its cascade default).
    fn switches_law(self, airframe: &Airframe) -> bool {
        matches!(self, Candidate::Lqr { .. })
            && airframe.control.synthesis == crate::spec::Synthesis::Cascade
    }

    /// Its tuning at damping `d`.
    fn tuning(self, d: f64) -> Tuning {
        match self {
            Candidate::Cascade { capped, structure } => tuning_at(structure, d, capped),
            Candidate::Lqr { share } => Tuning {
                lqr_tracking_share: Some(share),
                ..tuning_at(STRUCTURES[0], DAMPING[0], true)
            },
        }
    }
}

/// The search's candidates for `airframe`, in order: an LQR spec's LQR shares; else the
/// cascade's structures (capped, then uncapped where the torque authority binds), followed,
/// when the spec leaves `synthesis` out, by the LQR shares.
fn candidates(airframe: &Airframe, limit: &RateLimit) -> Vec<Candidate> {
    use crate::spec::Synthesis;
    let lqr = LQR_TRACKING_SHARES
        .iter()
        .map(|&share| Candidate::Lqr { share });
    if airframe.control.synthesis == Synthesis::Lqr {
        return lqr.collect();
    }
    // Where the torque authority caps the rate loop below what the margins allow, the
    // structures are walked capped first (a rate loop that saturates on ordinary rate errors
    // falls into a limit cycle with the loops around it), then once more uncapped: a frame
    // whose capped designs all fail may still pass, or come closer, with the faster rate loop
    // (the heavy-inertia fixture's disturbance rejection needs it).
    let phases: &[bool] = if limit.authority_binds() {
        &[true, false]
    } else {
        &[true]
    };
    let cascade = phases.iter().flat_map(|&capped| {
        STRUCTURES
            .iter()
            .map(move |&structure| Candidate::Cascade { capped, structure })
    });
    // The seeds' laws walk the cascade's structures too: their tuning shapes the cascade
    // gains they start from.
    if airframe.control.synthesis == Synthesis::Cascade && !airframe.control.synthesis_given {
        cascade.chain(lqr).collect()
    } else {
        cascade.collect()
    }
}

/// The acceptance verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Every criterion passes (at its relaxed value where the user relaxed it).
    Pass,
    /// No tuning passes every criterion: `generate` refuses.
    Refused,
}

/// What the acceptance search found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Acceptance {
    /// Pass or refused.
    pub verdict: Verdict,
    /// Every criterion of the chosen design, its figure and its limit (nominal model).
    pub criteria: Vec<Criterion>,
    /// With a refusal: the criterion, the figure reached and the spec fields that limit it.
    pub cause: Option<String>,
    /// The tuning of the chosen design.
    pub tuning: Tuning,
    /// Whether the chosen design's law is not the spec's: the LQR law, which the search
    /// designs for a spec that leaves `synthesis` out once every cascade tuning has failed.
    pub law_from_search: bool,
    /// Tunings whose design was computed.
    pub designs_tried: usize,
    /// Steps flown.
    pub steps_flown: usize,
    /// Whole acceptances flown (every check).
    pub full_evaluations: usize,
    /// Acceptances stopped after their [`SCREEN`] failed (the rest not flown).
    pub screened_out: usize,
    /// Designs whose acceptance passed and that then flew what a generated crate's tests fly
    /// beyond it ([`crate_tests_fail`], the [`CRATE_TESTS`] criterion); with a pass, the last
    /// of them is the design.
    pub crate_checks: usize,
    /// Criteria the user relaxed, with the value they are judged at.
    pub relaxed: Vec<(String, f64)>,
    /// Every threshold the criteria were judged at.
    pub thresholds: Thresholds,
    /// The criteria under the Monte Carlo model spreads ([`under_spreads`]), when asked for
    /// (`rotorgen check` does; the search does not fly them).
    pub under_spreads: Vec<Criterion>,
    /// With a refusal whose cause is the rotors' own angular momentum (re-allocating a stopped
    /// rotor's share alone turns the body at half the failure yaw-rate limit or more): the
    /// rotor whose spin's momentum changes most, 0-based, where the refusal is located.
    #[serde(skip)]
    pub momentum_limited_rotor: Option<usize>,
    /// With a refusal: the spec fields its cause names, in its order (`body.mass`,
    /// `control.rate_hz`, `aero`, ...), for the pipeline to locate it at the first one the
    /// spec writes.
    #[serde(skip)]
    pub limiting_fields: Vec<&'static str>,
}

/// The acceptance checks of `airframe`: the step, the two helices, turbulence and every
/// controllable rotor failure.
pub fn checks(airframe: &Airframe) -> Vec<Check> {
    let mut out = vec![
        Check::Hover,
        Check::Step,
        Check::Helix,
        Check::OctagonalHelix,
        Check::Turbulence,
        Check::AeroHelix,
        Check::AeroCircle,
        Check::AeroOctagonalHelix,
    ];
    out.extend(
        controllable_failures(airframe)
            .into_iter()
            .map(Check::RotorFailure),
    );
    out
}

/// The step settling time the search prefers, as a fraction of its limit: a design that settles
/// within 2 % of the limit on the true state can miss it on estimates.
pub const STEP_ROOM: f64 = 0.98;

/// Draws of the model spreads [`under_spreads`] flies each check with.
pub const SPREAD_DRAWS: u64 = 3;

/// The spreads of the Monte Carlo campaign (`Scenario::monte_carlo`): mass, inertia, `ct` and
/// `cm` each off by up to 20 %.
pub const SPREADS: crate::sim::Uncertainty = crate::sim::Uncertainty {
    mass: 0.2,
    inertia: 0.2,
    ct: 0.2,
    cm: 0.2,
    aero: 0.0,
};

/// The acceptance criteria under the Monte Carlo campaign's model spreads: hover, step,
/// helices and turbulence (not the rotor failures, which the campaign does not draw), each
/// flown [`SPREAD_DRAWS`] times with the model drawn off by [`SPREADS`] (seeds 1 to
/// `SPREAD_DRAWS`); per criterion the worst figure over the draws, passed when every draw
/// passed. A prediction of how the design does on a vehicle unlike its model, which the
/// search does not optimise for.
pub fn under_spreads(
    airframe: &Airframe,
    design: &Design,
    thresholds: &Thresholds,
) -> Vec<Criterion> {
    let model = Model::from_airframe(airframe);
    let flights: Vec<(Check, u64)> = [
        Check::Hover,
        Check::Step,
        Check::Helix,
        Check::OctagonalHelix,
        Check::Turbulence,
    ]
    .into_iter()
    .flat_map(|c| (1..=SPREAD_DRAWS).map(move |seed| (c, seed)))
    .collect();
    let judged: Vec<Vec<Criterion>> = flights
        .par_iter()
        .map(|&(c, seed)| {
            let Some(mut scenario) = scenario_of(airframe, c) else {
                return vec![unflyable(c)];
            };
            scenario.uncertainty = SPREADS;
            scenario.seed = seed;
            let truth = crate::verify::truth_for(&model, c);
            match crate::verify::fly(&truth, airframe, design, &scenario) {
                Some(run) => criteria(c, &scenario, &model, &run, thresholds),
                None => vec![unflyable(c)],
            }
        })
        .collect();
    let mut worst: Vec<Criterion> = Vec::new();
    for c in judged.into_iter().flatten() {
        match worst.iter_mut().find(|w| w.name == c.name) {
            Some(w) => {
                if c.figure.total_cmp(&w.figure).is_gt() || c.figure.is_nan() {
                    w.figure = c.figure;
                }
                w.passed &= c.passed;
            }
            None => worst.push(c),
        }
    }
    worst
}

/// Flies `checks` with `design` (in parallel) and judges them by `thresholds`.
pub fn evaluate(
    airframe: &Airframe,
    design: &Design,
    checks: &[Check],
    thresholds: &Thresholds,
) -> Vec<Criterion> {
    evaluate_each(airframe, design, checks, thresholds)
        .into_iter()
        .flatten()
        .collect()
}

/// The criteria of each of `checks`, in their order, flown side by side, longest first.
fn evaluate_each(
    airframe: &Airframe,
    design: &Design,
    checks: &[Check],
    thresholds: &Thresholds,
) -> Vec<Vec<Criterion>> {
    let model = Model::from_airframe(airframe);
    let flights: Vec<(Check, Option<Scenario>)> = checks
        .iter()
        .map(|&c| (c, scenario_of(airframe, c)))
        .collect();
    map_longest_first(
        &flights,
        // A rotor failure flies twice more, on estimates (two at once, after the true state).
        |(c, s)| {
            let flights = if matches!(c, Check::RotorFailure(_)) {
                2.0
            } else {
                1.0
            };
            flights * s.as_ref().map_or(0.0, |s| s.duration)
        },
        |(c, scenario)| {
            let Some(scenario) = scenario else {
                return vec![unflyable(*c)];
            };
            let truth = crate::verify::truth_for(&model, *c);
            match crate::verify::fly(&truth, airframe, design, scenario) {
                Some(run) => {
                    let mut judged = criteria(*c, scenario, &model, &run, thresholds);
                    if let Check::RotorFailure(k) = *c {
                        judged.extend(failure_on_estimates(airframe, design, k, &run, thresholds));
                    }
                    judged
                }
                None => vec![unflyable(*c)],
            }
        },
    )
}

/// Rotor `k`'s failure flown again as a generated crate's tests fly it, on motion-capture
/// and on GNSS estimates (the host build of the crate's controller and estimator,
/// `verify::check_estimated_yaw`), `truth` the same failure on the true state: one criterion
/// each, `rotor_failure_<k>_<source>_yaw_rate_rad_s`, the flight's largest yaw rate against
/// the failure yaw-rate limit, passed when the crate's test would pass (motion capture: every
/// limit of the failure and at most `verify::ESTIMATE_ERROR_RATIO` times the true state's RMS
/// error; GNSS: in the envelope within `verify::GNSS_HOLD_M`, the yaw rate within its limit).
/// On the true state a failure's yaw rate can pass and on estimates not: measured on the CI
/// sample's random airframes 2, 32, 33 and 35 (2026-12-24), which passed their acceptance
/// with crates whose `rotor_<k>_failure_on_*_estimates` tests then failed (1.6 to 3.1 rad/s).
fn failure_on_estimates(
    airframe: &Airframe,
    design: &Design,
    k: usize,
    truth: &crate::sim::RunResult,
    thresholds: &Thresholds,
) -> Vec<Criterion> {
    let check = Check::RotorFailure(k);
    let on = |source: PositionSourceKind| {
        let truth = (source == PositionSourceKind::Mocap).then_some(truth);
        let (verdict, yaw) = fly_on_estimates(airframe, design, source, check, truth, thresholds);
        let (passed, figure) = (verdict.is_ok(), yaw.unwrap_or(f64::NAN));
        Criterion {
            name: format!("rotor_failure_{k}_{}_yaw_rate_rad_s", source.as_str()),
            threshold: "failure_yaw_rate_rad_s",
            figure,
            limit: thresholds.failure_yaw_rate_rad_s,
            passed,
        }
    };
    let (mocap, gnss) = rayon::join(
        || on(PositionSourceKind::Mocap),
        || on(PositionSourceKind::Gnss),
    );
    vec![mocap, gnss]
}

/// `check` flown as a generated crate's test flies it on `source`'s estimates: the host build
/// of `design`'s controller and estimator, the sensors resolved at the crate's f32 period,
/// `truth` the same check on the true state (motion capture is judged against it). The verdict
/// and the flight's largest yaw rate, rad/s (`None` when nothing flew).
fn fly_on_estimates(
    airframe: &Airframe,
    design: &Design,
    source: PositionSourceKind,
    check: Check,
    truth: Option<&crate::sim::RunResult>,
    thresholds: &Thresholds,
) -> (Result<crate::verify::EstimatedVerdict, String>, Option<f64>) {
    let rate_hz = 1.0 / f64::from(design.period() as f32);
    let sensors = airframe.sensors.resolve(rate_hz, Some(source));
    let config = match crate::estimation::config_for(&sensors, airframe.body.gravity) {
        Ok(c) => c,
        Err(e) => return (Err(format!("estimator gains: {e}")), None),
    };
    let Some(mut controller) = crate::control::FlightController::new(airframe, design) else {
        return (Err("no host controller for this design".into()), None);
    };
    let mut estimator = crate::verify::HostEstimator::new(config);
    let mut yaw = None;
    let verdict = crate::verify::check_estimated_yaw(
        airframe,
        &sensors,
        check,
        &mut controller,
        &mut estimator,
        truth,
        thresholds,
        &mut yaw,
    );
    (verdict, yaw)
}

/// `f` of each of `items` on the rayon pool, results in the order of `items`. Each worker
/// takes the costliest item not yet started (greedy list scheduling, longest first): an
/// acceptance's flights last 8 to 50 s, and split in halves, as a parallel iterator splits
/// them, both 50 s flights could fall to one core while the other ran out of short ones; the
/// whole acceptance takes about as long as its longest flights. Each result depends only on
/// its item, so the output is the same whatever the thread count or the timing.
fn map_longest_first<T: Sync, R: Send>(
    items: &[T],
    cost: impl Fn(&T) -> f64,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let mut order: Vec<usize> = (0..items.len()).collect();
    let costs: Vec<f64> = items.iter().map(cost).collect();
    // Stable: equal costs keep their order.
    order.sort_by(|&a, &b| costs[b].total_cmp(&costs[a]));
    let next = AtomicUsize::new(0);
    let done: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::with_capacity(items.len()));
    let workers = rayon::current_num_threads().clamp(1, items.len().max(1));
    rayon::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|_| {
                let mut mine = Vec::new();
                while let Some((i, item)) = order
                    .get(next.fetch_add(1, Ordering::Relaxed))
                    .and_then(|&i| items.get(i).map(|item| (i, item)))
                {
                    mine.push((i, f(item)));
                }
                done.lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .extend(mine);
            });
        }
    });
    let mut done = done
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
}

/// The check's standard scenario (the one `verify` judges it on).
fn scenario_of(airframe: &Airframe, check: Check) -> Option<Scenario> {
    crate::verify::check_scenario(airframe, check).ok()
}

/// A check that could not be flown (no runtime controller for this rotor count): failed.
fn unflyable(check: Check) -> Criterion {
    Criterion {
        name: format!("{check:?}_flown").to_lowercase(),
        threshold: "envelope",
        figure: 1.0,
        limit: 0.0,
        passed: false,
    }
}

/// Total shortfall of `criteria` (0 when all pass): how a refused search picks the design it
/// reports.
fn score(criteria: &[Criterion]) -> (usize, f64) {
    let failed = criteria.iter().filter(|c| !c.passed).count();
    // A failed [`CRATE_TESTS`] counts as a failure but adds no shortfall: it is flown only
    // once every other criterion passed, so such a design is the closest of its count, and
    // the refusal names what no `--accept` can relax rather than a criterion relaxing
    // which would only lead back to it.
    let shortfall = criteria
        .iter()
        .filter(|c| c.name != CRATE_TESTS)
        .map(Criterion::shortfall)
        .sum();
    (failed, shortfall)
}

/// Designs the controller of `airframe` to its acceptance criteria at `thresholds`. For each
/// loop structure of [`STRUCTURES`] in order, the designs along its [`DAMPING`] path that keep
/// the margins fly the step (side by side); the least damped that passes flies the whole
/// acceptance, and the first to pass everything is the design. When none does, the design that
/// came closest is returned with a refusal naming why. An error only when no tuning gives a
/// design with the margins at all (the default tuning's own error is returned then).
pub fn design_accepted(
    airframe: &Airframe,
    thresholds: &Thresholds,
) -> Result<(Design, Acceptance), DesignError> {
    let thresholds = &with_spec_values(airframe, thresholds);
    let checks = checks(airframe);
    let mut tally = Tally::default();
    // The closest design so far, with how much of its acceptance was flown.
    let mut best: Option<(Design, Vec<Criterion>, Flown)> = None;
    // The same for every tuning: found once.
    let limit = RateLimit::of(airframe);
    let finish =
        |design: Design, criteria, verdict, cause, counts: (usize, usize, usize, usize, usize)| {
            let acceptance = Acceptance {
                verdict,
                criteria,
                cause,
                tuning: design.tuning,
                law_from_search: design.synthesis != airframe.control.synthesis,
                designs_tried: counts.0,
                steps_flown: counts.1,
                full_evaluations: counts.2,
                screened_out: counts.3,
                crate_checks: counts.4,
                relaxed: relaxed(thresholds),
                thresholds: *thresholds,
                under_spreads: Vec::new(),
                momentum_limited_rotor: None,
                limiting_fields: Vec::new(),
            };
            (design, acceptance)
        };
    for candidate in candidates(airframe, &limit) {
        // An LQR design's loops do not depend on the damping (its cascade gains serve only
        // the fallback), so only the first is tried.
        let damping = match candidate {
            Candidate::Lqr { .. } => &DAMPING[..1],
            Candidate::Cascade { .. } => &DAMPING[..],
        };
        // The least damped alone first: most airframes pass there, and the rest of the path
        // is designed and flown (side by side) only when it does not.
        let fly_path = |ds: &[f64]| -> Vec<PathPoint> {
            ds.par_iter()
                .map(|&d| {
                    let design = design_tuned_within(airframe, &candidate.tuning(d), &limit);
                    let step = match &design {
                        Ok(x) if x.first_non_finite().is_none() => {
                            Some(evaluate(airframe, x, &[Check::Step], thresholds))
                        }
                        _ => None,
                    };
                    (design, step)
                })
                .collect()
        };
        // The LQR law on a spec that left the law out is a design only where it passes: the
        // closest design a refusal reports (and `--accept` generates) stays the spec's law.
        let keep = !candidate.switches_law(airframe);
        let mut flown = fly_path(&damping[..1]);
        let first_passes = flown
            .first()
            .and_then(|(_, s)| s.as_ref())
            .is_some_and(|s| s.iter().all(|c| c.passed));
        if !first_passes {
            flown.extend(fly_path(&damping[1..]));
        }
        let mut path = Vec::new();
        let mut steps = Vec::new();
        tally.path(flown, &mut path, &mut steps);
        let Some(k) = chosen_point(&steps) else {
            for (design, step) in path.into_iter().zip(steps).filter(|_| keep) {
                keep_best(&mut best, design, step, Flown::Step);
            }
            continue;
        };
        // `remove`, not `swap_remove`: the path stays in order of damping.
        let design = path.remove(k);
        let step = steps.remove(k);
        let (judged, flown, passed) =
            tally.acceptance(airframe, &design, &checks, thresholds, step);
        // A design whose acceptance passes is chosen only if a crate made from it would pass
        // its own tests too; one that would not fails the `crate_tests` criterion and the
        // search goes on.
        let (judged, passed) = tally.gate(airframe, &design, judged, passed, thresholds);
        if passed {
            return Ok(finish(design, judged, Verdict::Pass, None, tally.counts()));
        }
        // The LQR law on a spec that left the law out is not the closest design to refuse
        // with, whatever it failed.
        if !keep {
            continue;
        }
        // Turbulence alone failing: more damping of the position loop may calm it (the
        // planned stops let a lightly damped point pass the step, and a lightly damped
        // position loop tilts more in gusts), so the most damped point of this path that
        // passes the step flies one more acceptance. The rest of the path is flown first if
        // only its least damped point was; either way the points left after `k` are the more
        // damped ones.
        // Judged on what was flown: a screen that failed on turbulence alone (once a
        // turbulence failure has joined it, `Tally::learned`) counts too, although the
        // checks it did not fly might have failed as well; the retry costs at most one
        // acceptance, and a pass it finds has flown every check.
        // Since steps are shaped (`rotorgen_runtime::control::transition`) the least damped
        // point passes the step far more often, and a near miss elsewhere (every failing
        // figure within [`NEAR_MISS`] of its limit) gets the same retry: the 25 kg X8's
        // helix in unmodelled aerodynamics misses by 12 % at the least damped point and
        // passes at the middle one.
        let failing = || judged.iter().filter(|c| !c.passed);
        let turbulence_only = failing().all(|c| c.name.starts_with("turbulence_"));
        // A design that failed only a crate's own tests (a Monte Carlo run with the model
        // off, a flight on estimates) is retried more damped as a near miss is.
        let near_miss = failing().all(|c| c.shortfall() <= NEAR_MISS || c.name == CRATE_TESTS);
        keep_best(&mut best, design, judged, flown);
        if turbulence_only || near_miss {
            if first_passes {
                tally.path(fly_path(&damping[1..]), &mut path, &mut steps);
            }
            if let Some(last) = steps
                .iter()
                .skip(k)
                .rposition(|s| s.iter().all(|c| c.passed))
                .map(|i| i + k)
            {
                let damped = path.remove(last);
                let step = steps.remove(last);
                let (judged, flown, passed) =
                    tally.acceptance(airframe, &damped, &checks, thresholds, step);
                let (judged, passed) = tally.gate(airframe, &damped, judged, passed, thresholds);
                if passed {
                    return Ok(finish(damped, judged, Verdict::Pass, None, tally.counts()));
                }
                keep_best(&mut best, damped, judged, flown);
            }
        }
        for (design, step) in path.into_iter().zip(steps) {
            keep_best(&mut best, design, step, Flown::Step);
        }
    }
    let Some((design, mut judged, flown)) = best else {
        return Err(tally.first_error.unwrap_or(DesignError::NoMargin {
            loop_name: "every".into(),
            phase_margin_deg: f64::NAN,
            gain_margin_db: f64::NAN,
            rate_hz: airframe
                .control
                .rate_hz
                .as_ref()
                .map_or(crate::control::design::DEFAULT_RATE_HZ, |r| r.value),
        }));
    };
    // The closest design's whole acceptance, so the refusal names every criterion.
    if flown != Flown::Whole {
        tally.full_evaluations += 1;
        judged = evaluate(airframe, &design, &checks, thresholds);
        let passed = judged.iter().all(|c| c.passed);
        judged = tally.gate(airframe, &design, judged, passed, thresholds).0;
    }
    let counts = tally.counts();
    if judged.iter().all(|c| c.passed) {
        return Ok(finish(design, judged, Verdict::Pass, None, counts));
    }
    // An allocation that drops an axis is the cause before any physics (`limiting_fields`).
    let momentum = worst_failing(&judged)
        .filter(|_| ignored_axes(airframe).is_empty())
        .and_then(|w| momentum_limit(airframe, w));
    let crate_failure = tally
        .crate_failures
        .iter()
        .find(|(tuning, _)| *tuning == design.tuning)
        .map(|(_, why)| why.as_str());
    let (cause, named) =
        refusal_cause(airframe, &design, &judged, momentum.as_ref(), crate_failure);
    let (design, mut acceptance) = finish(design, judged, Verdict::Refused, Some(cause), counts);
    acceptance.momentum_limited_rotor = momentum.map(|m| m.largest - 1);
    acceptance.limiting_fields = named;
    Ok((design, acceptance))
}

/// One point of a damping path: its design (or why there is none) and its step's criteria
/// (`None` when the design has a non-finite figure and is not flown).
type PathPoint = (Result<Design, DesignError>, Option<Vec<Criterion>>);

/// What a search has made and flown so far, and the first design error it met.
#[derive(Default)]
struct Tally {
    designs_tried: usize,
    steps_flown: usize,
    full_evaluations: usize,
    screened_out: usize,
    /// Designs whose acceptance passed and that then flew what a generated crate's tests fly
    /// ([`crate_tests_fail`]).
    crate_checks: usize,
    /// Each design that failed [`CRATE_TESTS`], by its tuning, with the failing flight's
    /// message: a refusal on it quotes the message instead of flying those tests again.
    crate_failures: Vec<(Tuning, String)>,
    first_error: Option<DesignError>,
    /// Checks that failed a whole acceptance of this search: every later acceptance flies
    /// them in its screen, with [`SCREEN`]'s.
    learned: Vec<Check>,
}

impl Tally {
    /// Sorts the points of a damping path into the designs that flew their step (in order of
    /// damping), counting them and keeping the first design error.
    fn path(
        &mut self,
        flown: Vec<PathPoint>,
        path: &mut Vec<Design>,
        steps: &mut Vec<Vec<Criterion>>,
    ) {
        for (design, step) in flown {
            self.designs_tried += 1;
            match (design, step) {
                (Ok(d), Some(s)) => {
                    self.steps_flown += 1;
                    path.push(d);
                    steps.push(s);
                }
                (Ok(_), None) => {}
                (Err(e), _) => {
                    self.first_error.get_or_insert(e);
                }
            }
        }
    }

    /// Flies `design`'s acceptance (screened) and counts it, the step's criteria `step` taken
    /// from the damping path that flew it; whether it passed all of it.
    fn acceptance(
        &mut self,
        airframe: &Airframe,
        design: &Design,
        checks: &[Check],
        thresholds: &Thresholds,
        step: Vec<Criterion>,
    ) -> (Vec<Criterion>, Flown, bool) {
        let (judged, flown, failed) =
            evaluate_screened(airframe, design, checks, thresholds, step, &self.learned);
        match flown {
            Flown::Whole => self.full_evaluations += 1,
            _ => self.screened_out += 1,
        }
        for c in failed {
            if !self.learned.contains(&c) && !SCREEN.contains(&c) {
                self.learned.push(c);
            }
        }
        let passed = flown == Flown::Whole && judged.iter().all(|c| c.passed);
        (judged, flown, passed)
    }

    /// `judged` with the [`CRATE_TESTS`] criterion added when its acceptance `passed`: what a
    /// generated crate's tests fly beyond the acceptance ([`crate_tests_fail`]), and whether
    /// everything now passes. An acceptance that failed is returned as it was: those flights
    /// (a hundred Monte Carlo runs among them) are paid for only by a design that would
    /// otherwise be chosen.
    fn gate(
        &mut self,
        airframe: &Airframe,
        design: &Design,
        mut judged: Vec<Criterion>,
        passed: bool,
        thresholds: &Thresholds,
    ) -> (Vec<Criterion>, bool) {
        if !passed {
            return (judged, false);
        }
        self.crate_checks += 1;
        let failure = crate_tests_fail(airframe, design, thresholds);
        let failed = failure.is_some();
        if let Some(why) = failure {
            self.crate_failures.push((design.tuning, why));
        }
        judged.push(crate_tests_criterion(failed));
        (judged, !failed)
    }

    fn counts(&self) -> (usize, usize, usize, usize, usize) {
        (
            self.designs_tried,
            self.steps_flown,
            self.full_evaluations,
            self.screened_out,
            self.crate_checks,
        )
    }
}

/// The point of a path whose design flies the acceptance: the least damped whose step settles
/// with a little room to spare (a flight on estimates settles a few milliseconds later than
/// on the true state), else the least damped that passes at all.
fn chosen_point(steps: &[Vec<Criterion>]) -> Option<usize> {
    let roomy = |step: &[Criterion]| {
        step.iter()
            .all(|c| c.passed && (c.name != "step_settling_s" || c.figure <= STEP_ROOM * c.limit))
    };
    steps
        .iter()
        .position(|s| roomy(s))
        .or_else(|| steps.iter().position(|s| s.iter().all(|c| c.passed)))
}

/// How much of a design's acceptance was flown, least first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Flown {
    /// The step alone.
    Step,
    /// The step (in the damping path) and the [`SCREEN`], which failed.
    Screen,
    /// Every check.
    Whole,
}

/// The acceptance of `design`: the [`SCREEN`] checks of `checks` and those `learned` from
/// this search's earlier acceptances first and, only when they all pass, the rest; criteria in
/// the order of `checks` either way, and the checks that failed. The step is not flown again:
/// `step` holds its criteria from the damping path, the same flight of the same design.
fn evaluate_screened(
    airframe: &Airframe,
    design: &Design,
    checks: &[Check],
    thresholds: &Thresholds,
    step: Vec<Criterion>,
    learned: &[Check],
) -> (Vec<Criterion>, Flown, Vec<Check>) {
    let (screen, rest): (Vec<Check>, Vec<Check>) = checks
        .iter()
        .filter(|c| **c != Check::Step)
        .partition(|c| SCREEN.contains(c) || learned.contains(c));
    let judged = evaluate_each(airframe, design, &screen, thresholds);
    let failed_in = |flown: &[Check], judged: &[Vec<Criterion>]| -> Vec<Check> {
        flown
            .iter()
            .zip(judged)
            .filter(|(_, j)| j.iter().any(|c| !c.passed))
            .map(|(c, _)| *c)
            .collect()
    };
    let mut failed = failed_in(&screen, &judged);
    if !failed.is_empty() && !rest.is_empty() {
        return (
            judged.into_iter().flatten().collect(),
            Flown::Screen,
            failed,
        );
    }
    let rest_judged = evaluate_each(airframe, design, &rest, thresholds);
    failed.extend(failed_in(&rest, &rest_judged));
    if step.iter().any(|c| !c.passed) {
        failed.push(Check::Step);
    }
    // Back in the order of `checks`: each check's criteria from the flight that judged it.
    let mut by_check: Vec<(Check, Vec<Criterion>)> = screen
        .into_iter()
        .zip(judged)
        .chain(rest.into_iter().zip(rest_judged))
        .chain(std::iter::once((Check::Step, step)))
        .collect();
    let ordered = checks
        .iter()
        .flat_map(|c| {
            by_check
                .iter_mut()
                .find(|(k, _)| k == c)
                .map(|(_, v)| std::mem::take(v))
                .unwrap_or_default()
        })
        .collect();
    (ordered, Flown::Whole, failed)
}

/// Keeps the closer of `best` and `d`: a design with more of its acceptance flown beats one
/// with less (the whole acceptance beats a failed screen, which beats a step alone, whose other
/// checks are unknown); then fewer failures, then the smaller total shortfall.
fn keep_best(
    best: &mut Option<(Design, Vec<Criterion>, Flown)>,
    d: Design,
    judged: Vec<Criterion>,
    flown: Flown,
) {
    let better = match best {
        None => true,
        Some((_, b, b_flown)) => {
            let (nf, ns) = score(&judged);
            let (bf, bs) = score(b);
            (flown, std::cmp::Reverse(nf)) > (*b_flown, std::cmp::Reverse(bf))
                || (flown == *b_flown && nf == bf && ns < bs)
        }
    };
    if better {
        *best = Some((d, judged, flown));
    }
}

/// The thresholds that differ from the defaults, by name.
/// `thresholds` with the spec's `[acceptance]` values in every criterion the caller left at its
/// default: a value given on the command line (`--accept`) wins over the spec's.
pub fn with_spec_values(airframe: &Airframe, thresholds: &Thresholds) -> Thresholds {
    let mut out = *thresholds;
    for &(name, value) in &airframe.acceptance.criteria {
        let default = Thresholds::DEFAULT.get(name);
        if let Some(slot) = out.slot(name)
            && Some(*slot) == default
        {
            *slot = value;
        }
    }
    out
}

fn relaxed(thresholds: &Thresholds) -> Vec<(String, f64)> {
    thresholds
        .named()
        .into_iter()
        .zip(Thresholds::DEFAULT.named())
        .filter(|((_, v), (_, d))| v != d)
        .map(|((n, v), _)| (n.to_string(), v))
        .collect()
}

/// Names the worst failing criterion, its figure and limit, and what limits it on this airframe
/// with the spec fields that would change it.
fn refusal_cause(
    airframe: &Airframe,
    design: &Design,
    judged: &[Criterion],
    momentum: Option<&ReallocationYaw>,
    crate_failure: Option<&str>,
) -> (String, Vec<&'static str>) {
    let Some(worst) = worst_failing(judged) else {
        return ("every criterion passes".into(), Vec::new());
    };
    let (limiting, named) = limiting_fields(airframe, design, worst, momentum);
    let failed: Vec<&str> = judged
        .iter()
        .filter(|c| !c.passed)
        .map(|c| c.name.as_str())
        .collect();
    let reached = if worst.name == CRATE_TESTS {
        let why = crate_failure.unwrap_or("a flight failed");
        format!(
            "passed every other criterion, but a generated crate's own tests would fail ({}; `rotorgen verify SPEC --runs {CRATE_MONTE_CARLO_RUNS}` and `rotorgen simulate SPEC --estimated` fly them)",
            why
        )
    } else if worst.threshold == "envelope" {
        "the flight left its envelope".to_string()
    } else {
        format!(
            "reached {:.4} against a limit of {}",
            worst.figure, worst.limit
        )
    };
    let cause = format!(
        "no tuning of the design meets `{}`: the best {reached} (failing: {}); {limiting}",
        worst.name,
        failed.join(", ")
    );
    (cause, named)
}

/// The wrench axes a hovering controller needs (thrust, roll, pitch, yaw) that the spec's
/// allocation priorities set to zero.
pub fn ignored_axes(airframe: &Airframe) -> Vec<&'static str> {
    const NEEDED: [(usize, &str); 4] = [(2, "fz"), (3, "mx"), (4, "my"), (5, "mz")];
    NEEDED
        .iter()
        .filter(|(k, _)| {
            airframe
                .allocation
                .priority
                .get(*k)
                .copied()
                .flatten()
                .is_some_and(|p| p == 0.0)
        })
        .map(|(_, name)| *name)
        .collect()
}

/// The failing criterion with the largest shortfall, the one a refusal names.
fn worst_failing(judged: &[Criterion]) -> Option<&Criterion> {
    judged
        .iter()
        .filter(|c| !c.passed)
        .max_by(|a, b| a.shortfall().total_cmp(&b.shortfall()))
}

/// [`reallocation_yaw`] when it is at least half `worst`'s limit: the rotors' own momentum
/// explains the failure's yaw rate.
fn momentum_limit(airframe: &Airframe, worst: &Criterion) -> Option<ReallocationYaw> {
    reallocation_yaw(airframe, worst).filter(|m| m.yaw_rate_rad_s >= 0.5 * worst.limit)
}

/// The yaw rate that re-allocating a stopped rotor's share gives the body on its own. The
/// other rotors move from the hover speeds to those that hover without it, and the angular
/// momentum their spin gains or loses is the body's to give or take (the lost rotor's own
/// leaves with its propeller, [`crate::model::RotorHealth::Stopped`]); the drag torques, which
/// could take it back, balance at both hovers.
struct ReallocationYaw {
    /// The stopped rotor, 1-based.
    stopped: usize,
    /// The rotor whose spin's momentum changes most, 1-based (the refusal is located at its
    /// inertia).
    largest: usize,
    /// The largest change of a rotor's hover speed, rad/s.
    largest_speed_change_rad_s: f64,
    /// The rotors' angular momentum change about the body's z axis, kg m^2/s.
    yaw_momentum_change: f64,
    /// `J_zz`, kg m^2.
    yaw_inertia: f64,
    /// `|(J^-1 dH)_z|`, rad/s.
    yaw_rate_rad_s: f64,
}

/// [`ReallocationYaw`] for a failure's yaw-rate criterion; `None` for any other criterion or
/// without both hovers ([`hovers_around_stop`]).
fn reallocation_yaw(airframe: &Airframe, criterion: &Criterion) -> Option<ReallocationYaw> {
    if criterion.threshold != "failure_yaw_rate_rad_s" {
        return None;
    }
    let k = criterion.failed_rotor()?.checked_sub(1)?;
    let (before, after) = hovers_around_stop(airframe, k)?;
    let mut change = nalgebra::Vector3::zeros();
    let (mut largest, mut largest_momentum, mut largest_speed_change) = (k, 0.0f64, 0.0f64);
    for (i, (r, (w0, w1))) in airframe
        .rotors
        .iter()
        .zip(before.iter().zip(&after))
        .enumerate()
    {
        if i == k {
            continue;
        }
        let dw = w1 - w0;
        let dh = r.axis * (r.inertia * r.spin.sign() * dw);
        change += dh;
        if dh.norm() > largest_momentum {
            (largest, largest_momentum) = (i, dh.norm());
        }
        largest_speed_change = largest_speed_change.max(dw.abs());
    }
    let j = airframe.body.inertia;
    let turn = j.try_inverse()? * change;
    Some(ReallocationYaw {
        stopped: k + 1,
        largest: largest + 1,
        largest_speed_change_rad_s: largest_speed_change,
        yaw_momentum_change: change.z,
        yaw_inertia: j[(2, 2)],
        yaw_rate_rad_s: turn.z.abs(),
    })
}

/// The rotor speeds (rad/s) the allocator holds the hover with, all rotors working and with
/// rotor `k` (0-based) stopped: the exact optima of the design's allocation problem. `None`
/// for a rotor the airframe lacks (or past the 32-bit failure mask the parser caps the rotor
/// count at) or when the reference solver fails.
fn hovers_around_stop(airframe: &Airframe, k: usize) -> Option<(Vec<f64>, Vec<f64>)> {
    use crate::allocation::{AllocationProblem, AllocationSettings, reference};
    airframe.rotors.get(k)?;
    let stopped = 1u32.checked_shl(u32::try_from(k).ok()?)?;
    let problem = AllocationProblem::new(airframe, AllocationSettings::from_spec(airframe));
    let hover = [0.0, 0.0, -airframe.body.weight(), 0.0, 0.0, 0.0];
    let speeds = |mask: u32| {
        let (lo, hi) = problem.failed_bounds(mask);
        let solution = reference::solve(&problem, &hover, &lo, &hi).ok()?;
        Some(solution.u.iter().map(|u| u.max(0.0).sqrt()).collect())
    };
    Some((speeds(0)?, speeds(stopped)?))
}

/// The spec fields a refusal can name, by cause, in the order the cause names them (the
/// first the spec writes locates the refusal, [`crate::pipeline::refusal`]).
mod fields {
    /// An allocation that drops an axis.
    pub const ALLOCATION: &[&str] = &["allocation.priority"];
    /// The rotors' angular momentum exchanged with the body when a failure is re-allocated.
    pub const MOMENTUM: &[&str] = &[
        "rotor_defaults.inertia",
        "body.inertia",
        "rotor_defaults.omega_max",
        "rotor_defaults.cm",
    ];
    /// A rotor failure the rest cannot hold.
    pub const FAILURE: &[&str] = &[
        "rotor_defaults.omega_max",
        "rotor_defaults.ct",
        "rotor_defaults.cm",
        "layout.count",
    ];
    /// A law without a velocity observer, named before [`DISTURBANCE`].
    pub const LAW: &str = "control.synthesis";
    /// The velocity observer switched off, named before [`DISTURBANCE`].
    pub const OBSERVER: &str = "control.disturbance_observer";
    /// A flight in aerodynamics the spec does not declare, named before [`DISTURBANCE`].
    pub const AERO: &str = "aero";
    /// The body's inertia, which with the torque authority caps the rate loop.
    pub const INERTIA: &str = "body.inertia";
    /// The roll/pitch rotors' spin-up reaction opposing their torque (tilted rotors), named
    /// before [`DISTURBANCE`] or [`STEP`] where it holds the rate loop.
    pub const REACTION: &[&str] = &["rotor_defaults.inertia", "rotor.axis"];
    /// Disturbance rejection (turbulence, helices, unmodelled aerodynamics).
    pub const DISTURBANCE: &[&str] = &[
        "rotor_defaults.time_constant",
        "control.rate_hz",
        "rotor_defaults.omega_max",
        "body.mass",
    ];
    /// The step.
    pub const STEP: &[&str] = &[
        "rotor_defaults.time_constant",
        "control.rate_hz",
        "control.max_tilt_deg",
        "rotor_defaults.omega_max",
        "body.mass",
    ];
}

/// What limits the worst criterion on this airframe, as text ending in the spec fields that
/// would change it, and those fields (one list: the text is made from it).
fn limiting_fields(
    airframe: &Airframe,
    design: &Design,
    worst: &Criterion,
    momentum: Option<&ReallocationYaw>,
) -> (String, Vec<&'static str>) {
    let with = |why: String, fields: Vec<&'static str>| {
        (format!("{why} (fields: {})", fields.join(", ")), fields)
    };
    let ignored = ignored_axes(airframe);
    if !ignored.is_empty() {
        return with(
            format!(
                "the allocation gives no priority to {} (`allocation.priority`), so the controller's demands on them are dropped",
                ignored.join(", ")
            ),
            fields::ALLOCATION.to_vec(),
        );
    }
    let weight = airframe.body.weight();
    let t_w = design.limits.max_thrust_n / 0.9 / weight.max(f64::MIN_POSITIVE);
    let tau_ms = design.motor_time_constant_s * 1e3;
    let name = worst.name.as_str();
    if let Some(momentum) = momentum {
        return with(
            format!(
                "re-allocating a stopped rotor's thrust exchanges angular momentum between the rotors and the body: with rotor {} stopped the others' hover speeds change by up to {:.0} rad/s and their spin's angular momentum about yaw by {:.2e} kg m^2/s (rotor {}'s the most), which alone turns the body at {:.2} rad/s against a yaw inertia of {:.2e} kg m^2 before the drag torques can take it back (yaw authority {:.3} N m, thrust-to-weight {t_w:.2})",
                momentum.stopped,
                momentum.largest_speed_change_rad_s,
                momentum.yaw_momentum_change.abs(),
                momentum.largest,
                momentum.yaw_rate_rad_s,
                momentum.yaw_inertia,
                design.limits.max_torque_nm[2]
            ),
            fields::MOMENTUM.to_vec(),
        );
    }
    if name.starts_with("rotor_failure") {
        return with(
            format!(
                "with a rotor stopped the rest must hold the weight and the yaw torque: thrust-to-weight {t_w:.2}, yaw authority {:.3} N m",
                design.limits.max_torque_nm[2]
            ),
            fields::FAILURE.to_vec(),
        );
    }
    if name.starts_with("turbulence")
        || name.contains("helix")
        || name.starts_with("aero_")
        || name == CRATE_TESTS
    {
        let mut named = Vec::new();
        // Without the velocity observer the loops alone reject the disturbance: say so first.
        let law_without_observer = design.synthesis != crate::spec::Synthesis::Cascade;
        let observer = if design.velocity_observer.is_none() && law_without_observer {
            named.push(fields::LAW);
            format!(
                "the `{}` law runs no velocity disturbance observer (`control.synthesis`), and ",
                design.synthesis.name()
            )
        } else if design.velocity_observer.is_none() {
            named.push(fields::OBSERVER);
            format!(
                "the velocity disturbance observer is off (`control.disturbance_observer = \"{}\"`{}), and ",
                design.disturbance_observer.name(),
                if design.disturbance_observer.velocity() {
                    ", fitted off for the margins"
                } else {
                    ""
                }
            )
        } else {
            String::new()
        };
        // A flight in aerodynamics the spec leaves out: declaring them lets the drag
        // feedforward cancel what the loops now chase.
        let aero = if name.starts_with("aero_") {
            named.push(fields::AERO);
            "the flight's aerodynamics (`--truth-aero typical`) are not the ones the design models (drag declared in `[aero]` is cancelled by the position loop's feedforward, the rest the observers chase), "
        } else {
            ""
        };
        let limit = rate_limit_words(design, tau_ms, &mut named);
        named.extend_from_slice(fields::DISTURBANCE);
        let capped = authority_cap(design, &mut named);
        return with(
            format!(
                "{observer}{aero}disturbance rejection is bounded by the loops' bandwidths, which {limit} limit (largest rate crossover {:.2} Hz{capped}) and by the thrust margin (thrust-to-weight {t_w:.2})",
                design.achievable_rate_bandwidth_hz
            ),
            named,
        );
    }
    let mut named = Vec::new();
    let limit = rate_limit_words(design, tau_ms, &mut named);
    named.extend_from_slice(fields::STEP);
    let capped = authority_cap(design, &mut named);
    with(
        format!(
            "the step is shaped by the largest rate crossover {limit} allow ({:.2} Hz{capped}), the tilt limit {:.1} deg and the thrust-to-weight {t_w:.2}",
            design.achievable_rate_bandwidth_hz,
            design.limits.max_tilt_rad.to_degrees()
        ),
        named,
    )
}

/// What holds the rate loop's largest crossover, as words that read after "which": the
/// rotors' spin-up reaction where it binds ([`crate::control::design::ReactionLimit`]), its
/// fields added to `named` first, else the motors' time constant and the loop rate
/// (`tau_ms`, ms; their fields are the caller's).
fn rate_limit_words(design: &Design, tau_ms: f64, named: &mut Vec<&'static str>) -> String {
    match &design.reaction_limit {
        Some(r) => {
            named.extend_from_slice(fields::REACTION);
            format!(
                "the rotors' spin-up reactions (speeding a tilted rotor up for roll or pitch torque first twists the body the other way: a right-half-plane zero at {:.2} Hz from the rotors' inertia and tilt, where the motors' {tau_ms:.0} ms time constant and the {} Hz loop alone would allow a crossover of {:.2} Hz)",
                r.zero_hz, design.rate_hz, r.without_hz
            )
        }
        None => format!(
            "the motors' {tau_ms:.0} ms time constant and the {} Hz loop",
            design.rate_hz
        ),
    }
}

/// When `design`'s rate loop was held below the margins' limit by the torque authority
/// ([`crate::control::RateLimit::authority_rad_s`]), the words that say so, with the field
/// that changes it added to `named`; else nothing.
fn authority_cap(design: &Design, named: &mut Vec<&'static str>) -> String {
    if !(design.tuning.authority_capped && design.authority_binds()) {
        return String::new();
    }
    named.push(fields::INERTIA);
    format!(
        ", held to {:.2} Hz by the roll/pitch torque authority over the inertia, where a {} rad/s rate error asks for all of it",
        design.authority_rate_bandwidth_hz,
        crate::control::design::SATURATING_RATE_ERROR_RAD_S
    )
}

/// Monte Carlo runs a generated crate's tests fly (seeds 0 to this, each in the envelope).
pub const CRATE_MONTE_CARLO_RUNS: u64 = 100;

/// The criterion a design meets when a generated crate made from it would pass its own
/// tests beyond the acceptance ([`crate_tests_fail`]: the flights on estimates and the
/// [`CRATE_MONTE_CARLO_RUNS`] Monte Carlo runs). Judged only once every other criterion
/// passes; pass or fail (figure 1 when a test would fail), and not relaxable: `--accept`
/// relaxes the thresholds those tests assert, not the tests.
pub const CRATE_TESTS: &str = "crate_tests";

fn crate_tests_criterion(failed: bool) -> Criterion {
    Criterion {
        name: CRATE_TESTS.into(),
        threshold: "envelope",
        figure: if failed { 1.0 } else { 0.0 },
        limit: 0.0,
        passed: !failed,
    }
}

/// The flights on estimates a generated crate's tests make, beyond the acceptance on the true
/// state: hover on GNSS estimates (held within `verify::GNSS_HOLD_M`); hover, the step and the
/// helix on motion-capture estimates (as on the true state); each controllable failure on
/// both (on GNSS with the failure yaw-rate limit). The generator emits one test for each.
pub fn crate_estimated_checks(airframe: &Airframe) -> Vec<(PositionSourceKind, Check)> {
    use PositionSourceKind::{Gnss, Mocap};
    let mut out = vec![
        (Gnss, Check::Hover),
        (Mocap, Check::Hover),
        (Mocap, Check::Step),
        (Mocap, Check::Helix),
    ];
    for k in controllable_failures(airframe) {
        out.push((Mocap, Check::RotorFailure(k)));
        out.push((Gnss, Check::RotorFailure(k)));
    }
    out
}

/// What a generated crate's tests fly beyond the acceptance criteria, flown with the host
/// build of `design`'s controller and estimator (the same runtime code and constants as the
/// crate's, as `rotorgen simulate --estimated` flies them): the flights on estimates of
/// [`crate_estimated_checks`] but the rotor failures (the acceptance flies those on
/// estimates itself) and the [`CRATE_MONTE_CARLO_RUNS`] Monte Carlo runs. A
/// failure's message (the first in order: the flights after it stop), or `None` when every
/// one passes. The search asks this of every design whose acceptance passes (the
/// [`CRATE_TESTS`] criterion): at its tighter tracking shares the LQR law can pass every
/// acceptance criterion on the nominal model and still flip in a Monte Carlo run with the
/// model 20 % off (measured on a 17 kg eight-rotor random airframe at 250 Hz: 4 of 100 runs,
/// against none for its cascade design), and so can a cascade design (2 of 49 accepted
/// airframes among random seeds 1,000,000 to 1,000,119, Monte Carlo run 54 both times),
/// which the crate's tests would then fail.
pub fn crate_tests_fail(
    airframe: &Airframe,
    design: &Design,
    thresholds: &Thresholds,
) -> Option<String> {
    use crate::control::FlightController;
    use crate::verify::check_with;
    // The failures on estimates are in the acceptance itself (`failure_on_estimates`).
    let estimated = crate_estimated_checks(airframe);
    let flights: Vec<Option<(PositionSourceKind, Check)>> = estimated
        .into_iter()
        .filter(|(_, c)| !matches!(c, Check::RotorFailure(_)))
        .map(Some)
        .chain((0..CRATE_MONTE_CARLO_RUNS).map(|_| None))
        .collect();
    let on_truth = |check: Check| match FlightController::new(airframe, design) {
        Some(mut c) => check_with(airframe, check, &mut c, thresholds),
        None => Err("no host controller for this design".to_string()),
    };
    // The first failure in the list's order is the one reported (so a refusal's message is
    // the same whatever the thread count); the flights after a failure found stop.
    flights
        .par_iter()
        .enumerate()
        .find_map_first(|(i, flight)| match *flight {
            None => {
                let seed = (i - (flights.len() - CRATE_MONTE_CARLO_RUNS as usize)) as u64;
                on_truth(Check::MonteCarlo(seed)).err().map(|e| {
                    format!(
                        "Monte Carlo run {seed} (the model off by up to 20 %, wind, a gust, sensor errors): {}",
                        first_clause(&e)
                    )
                })
            }
            Some((source, check)) => {
                let truth = match source {
                    PositionSourceKind::Mocap => match on_truth(check) {
                        Ok(v) => Some(v.run),
                        Err(e) => return Some(format!("{check:?} on the true state: {e}")),
                    },
                    _ => None,
                };
                fly_on_estimates(airframe, design, source, check, truth.as_ref(), thresholds)
                    .0
                    .err()
                    .map(|e| {
                        format!(
                            "{check:?} on {} estimates: {}",
                            source.as_str(),
                            first_clause(&e)
                        )
                    })
            }
        })
}

/// A check's failure message up to its dump of metrics or estimation figures: the clause a
/// refusal quotes.
fn first_clause(message: &str) -> &str {
    ["; metrics", "; estimation"]
        .iter()
        .filter_map(|cut| message.find(cut))
        .min()
        .map_or(message, |end| &message[..end])
}

#[cfg(test)]
mod tests {
    use super::{
        Candidate, LQR_TRACKING_SHARES, STRUCTURES, candidates, fields, hovers_around_stop,
        reallocation_yaw,
    };
    use crate::control::RateLimit;
    use crate::spec::Synthesis;
    use crate::verify::Criterion;

    /// The LQR law is searched for an LQR spec alone, and after the cascade for a spec that
    /// leaves the law out; a spec that names the cascade (or a seed's law) never gets it.
    #[test]
    fn the_lqr_law_is_a_candidate_only_where_the_spec_leaves_the_law_to_the_search() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs/quad_x.toml");
        let base = crate::load(&path).expect("quad_x loads").airframe;
        let limit = RateLimit::of(&base);
        let shares = |c: &[Candidate]| -> Vec<f64> {
            c.iter()
                .filter_map(|c| match c {
                    Candidate::Lqr { share } => Some(*share),
                    Candidate::Cascade { .. } => None,
                })
                .collect()
        };
        let walk = |synthesis, given| {
            let mut a = base.clone();
            a.control.synthesis = synthesis;
            a.control.synthesis_given = given;
            candidates(&a, &limit)
        };
        let cascades = |c: &[Candidate]| c.len() - shares(c).len();
        let left_out = walk(Synthesis::Cascade, false);
        assert_eq!(shares(&left_out), LQR_TRACKING_SHARES);
        assert!(cascades(&left_out) >= STRUCTURES.len());
        // The LQR designs come after every cascade one.
        let first_lqr = left_out
            .iter()
            .position(|c| matches!(c, Candidate::Lqr { .. }))
            .expect("an LQR candidate");
        assert_eq!(first_lqr, cascades(&left_out));
        let named = walk(Synthesis::Cascade, true);
        assert!(shares(&named).is_empty());
        assert_eq!(cascades(&named), cascades(&left_out));
        let lqr = walk(Synthesis::Lqr, true);
        assert_eq!(shares(&lqr), LQR_TRACKING_SHARES);
        assert_eq!(cascades(&lqr), 0);
        for seed in [
            Synthesis::Backstepping,
            Synthesis::Fuzzy,
            Synthesis::EulerPid,
        ] {
            assert!(shares(&walk(seed, true)).is_empty(), "{seed:?}");
        }
    }

    #[test]
    fn every_field_a_refusal_names_is_a_field_of_the_spec() {
        // A cause once told users to change `control.max_tilt`, which no spec can hold (the
        // key is `max_tilt_deg`); every name is checked against the parser's own tables.
        let named = [
            fields::ALLOCATION,
            fields::MOMENTUM,
            fields::FAILURE,
            &[fields::LAW, fields::OBSERVER, fields::AERO, fields::INERTIA],
            fields::REACTION,
            fields::DISTURBANCE,
            fields::STEP,
        ];
        for field in named.into_iter().flatten() {
            assert!(
                crate::spec::is_field(field),
                "`{field}` is not a spec field"
            );
        }
        assert!(!crate::spec::is_field("control.max_tilt"));
    }

    #[test]
    fn a_rate_loop_held_by_the_rotors_reaction_is_named_with_the_fields_that_change_it() {
        let fixture = |name: &str| {
            let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join(format!("../tests/acceptance/{name}.toml"));
            crate::load(&p).expect("the fixture loads").airframe
        };
        let helix = Criterion {
            name: "helix_error_m".to_string(),
            threshold: "helix_error_m",
            figure: 0.08,
            limit: 0.05,
            passed: false,
        };
        let step = Criterion {
            name: "step_settling_s".to_string(),
            threshold: "step_settling_s",
            ..helix.clone()
        };
        let tilted = fixture("tilted30_hexa");
        let design = crate::control::design(&tilted).expect("design");
        let r = design
            .reaction_limit
            .expect("tilted30_hexa's reaction holds its rate loop");
        for worst in [&helix, &step] {
            let (text, named) = super::limiting_fields(&tilted, &design, worst, None);
            assert_eq!(&named[..2], fields::REACTION, "{text}");
            assert!(text.contains("spin-up reactions"), "{text}");
            assert!(text.contains(&format!("{:.2} Hz", r.without_hz)), "{text}");
            assert!(text.contains(&format!("{:.2} Hz", r.zero_hz)), "{text}");
        }
        // A planar frame's rate loop is held by its motors and loop rate, named first.
        let planar = example("hexa_x");
        let design = crate::control::design(&planar).expect("design");
        let (text, named) = super::limiting_fields(&planar, &design, &helix, None);
        assert_eq!(named[0], "rotor_defaults.time_constant", "{text}");
        assert!(!text.contains("spin-up"), "{text}");
    }

    /// A failing yaw-rate criterion named `name`.
    fn yaw_rate(name: &str) -> Criterion {
        Criterion {
            name: name.to_string(),
            threshold: "failure_yaw_rate_rad_s",
            figure: 3.0,
            limit: 1.0,
            passed: false,
        }
    }

    fn example(name: &str) -> crate::spec::Airframe {
        let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join(format!("../specs/{name}.toml"));
        crate::load(&p).expect("the example loads").airframe
    }

    /// The body's yaw rate after `model` hovers on the speeds `before`, loses rotor `k` (0-based)
    /// and is commanded the speeds `after`, open loop, for `duration` s.
    fn yaw_rate_after_reallocation(
        model: &crate::model::Model,
        k: usize,
        (before, after): (&[f64], &[f64]),
        duration: f64,
    ) -> f64 {
        use crate::model::{Environment, RotorHealth, rk4_step};
        let mut s = model.hover_trim().expect("hover");
        s.rotor_speed = before.to_vec();
        let mut health = vec![RotorHealth::Nominal; model.rotor_count()];
        health[k] = RotorHealth::Stopped;
        let h = 1.0e-4;
        for _ in 0..(duration / h).round() as usize {
            s = rk4_step(model, &s, after, &health, &Environment::default(), h);
        }
        s.angular_velocity.z
    }

    #[test]
    fn the_reallocation_yaw_rate_is_what_the_rotors_momentum_does_to_the_truth_model() {
        // coax_x8 hovers with yaw control on any seven of its rotors (hexa_x on no five).
        let a = example("coax_x8");
        let model = crate::model::Model::from_airframe(&a);
        let mut inertialess = model.clone();
        for r in &mut inertialess.rotors {
            r.inertia = 0.0;
        }
        for k in 1..=8 {
            let m = reallocation_yaw(&a, &yaw_rate(&format!("rotor_failure_{k}_yaw_rate_rad_s")))
                .expect("a failure criterion of an existing rotor");
            assert_eq!(m.stopped, k);
            assert!(m.largest != k && m.largest_speed_change_rad_s > 0.0);
            assert_eq!(m.yaw_inertia, a.body.inertia[(2, 2)]);
            // Fly the re-allocation open loop for ten motor time constants, with and without
            // the rotors' inertia: the thrust and drag are the same in both (the speeds follow
            // the same lags), so the difference in yaw rate is the momentum exchanged.
            let (before, after) = hovers_around_stop(&a, k - 1).expect("the allocated hovers");
            let t = 10.0 * model.rotors[0].time_constant;
            let speeds = (before.as_slice(), after.as_slice());
            let flown = yaw_rate_after_reallocation(&model, k - 1, speeds, t)
                - yaw_rate_after_reallocation(&inertialess, k - 1, speeds, t);
            // 0.1 % plus 1e-5 rad/s: the lags' last e^-10 and the gyroscopic coupling of the
            // roll and pitch rates the open-loop flight picks up (measured: 5e-5 relative).
            assert!(
                (flown.abs() - m.yaw_rate_rad_s).abs() <= 1.0e-3 * m.yaw_rate_rad_s + 1.0e-5,
                "rotor {k}: flown {flown}, estimated {}",
                m.yaw_rate_rad_s
            );
            assert!(m.yaw_rate_rad_s > 1.0e-3, "{}", m.yaw_rate_rad_s);
        }
    }

    #[test]
    fn only_an_existing_rotors_failure_yaw_rate_has_a_reallocation_yaw() {
        let a = example("hexa_x");
        for name in [
            "rotor_failure_0_yaw_rate_rad_s",
            "rotor_failure_7_yaw_rate_rad_s",
            "rotor_failure_x_yaw_rate_rad_s",
            "circle_error_m",
        ] {
            assert!(reallocation_yaw(&a, &yaw_rate(name)).is_none(), "{name}");
        }
        // A failure's other criteria are not its yaw rate.
        for (name, threshold) in [
            ("rotor_failure_1_envelope", "envelope"),
            ("rotor_failure_1_error_m", "failure_error_m"),
        ] {
            let c = Criterion {
                threshold,
                ..yaw_rate(name)
            };
            assert!(reallocation_yaw(&a, &c).is_none(), "{name}");
        }
    }
}
