//! The Monte Carlo campaign, written once: run `k` flies `Scenario::monte_carlo(seed)` (model
//! error, wind, gust, sensor errors drawn from the seed) with a design's runtime cascade, in
//! parallel on the caller's rayon pool; and the order statistics the front ends report.

use std::ops::RangeInclusive;

use rayon::prelude::*;
use serde::Serialize;

use crate::control::{Design, FlightController};
use crate::model::{Model, TruthAero};
use crate::sim::Scenario;
use crate::spec::Airframe;

/// One run's outcome.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CampaignRun {
    /// Seed of `Scenario::monte_carlo`.
    pub seed: u64,
    /// Largest position error after start-up, m.
    pub max_position_error_m: f64,
    /// Largest tilt, degrees.
    pub max_tilt_deg: f64,
    /// Stayed inside the envelope.
    pub envelope_ok: bool,
    /// How the estimator did, for a campaign flown on estimates.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub estimation: Option<crate::verify::EstimationMetrics>,
}

/// Flies every seed in `seeds` (in parallel, on the current rayon pool), calling `done` after
/// each run (for progress). Results are in seed order; `None` when the airframe has more
/// rotors than the runtime supports.
/// `truth` replaces the runs' truth-model aerodynamics (`None`: what the spec says, with the
/// campaign's spreads).
pub fn run(
    airframe: &Airframe,
    design: &Design,
    truth: Option<TruthAero>,
    seeds: RangeInclusive<u64>,
    done: &(dyn Fn() + Sync),
) -> Option<Vec<CampaignRun>> {
    run_on(airframe, design, None, truth, seeds, done)
}

/// [`run`], with the controller flying on the runtime's estimator fed by `estimated` (the
/// sensors and the estimator's configuration for them) when given.
pub fn run_on(
    airframe: &Airframe,
    design: &Design,
    estimated: Option<(
        &crate::spec::sensors::Sensors,
        &rotorgen_runtime::estimation::EstimatorConfig,
    )>,
    truth: Option<TruthAero>,
    seeds: RangeInclusive<u64>,
    done: &(dyn Fn() + Sync),
) -> Option<Vec<CampaignRun>> {
    let model = Model::from_airframe(airframe);
    let covariance = match estimated {
        Some((sensors, _)) => crate::estimation::horizontal_covariance_after_fix(sensors).ok()?,
        None => None,
    };
    seeds
        .into_par_iter()
        .map(|seed| {
            let mut controller = FlightController::new(airframe, design)?;
            let scenario = Scenario::monte_carlo(seed).with_truth_aero(truth);
            let (r, estimation) = match estimated {
                Some((sensors, config)) => {
                    let mut estimator = crate::verify::HostEstimator::new(*config);
                    let (r, m) = crate::verify::fly_with(
                        &model,
                        &scenario,
                        sensors,
                        covariance,
                        &mut controller,
                        &mut estimator,
                    );
                    (r, Some(m))
                }
                None => (
                    crate::verify::fly_api(&model, &scenario, &mut controller),
                    None,
                ),
            };
            done();
            Some(CampaignRun {
                seed,
                max_position_error_m: r.metrics.max_position_error_m,
                max_tilt_deg: r.metrics.max_tilt_deg,
                envelope_ok: r.metrics.envelope_ok,
                estimation,
            })
        })
        .collect()
}

/// Order statistics of one figure over a campaign (nearest-rank on the sorted values; NaN for
/// an empty campaign).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Distribution {
    /// Smallest.
    pub min: f64,
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest.
    pub max: f64,
}

impl Distribution {
    /// The statistics of `values`.
    pub fn of(mut values: Vec<f64>) -> Self {
        values.sort_by(f64::total_cmp);
        let at = |q: f64| {
            let i = ((values.len() as f64 - 1.0) * q).round() as usize;
            values.get(i).copied().unwrap_or(f64::NAN)
        };
        Self {
            min: at(0.0),
            median: at(0.5),
            p95: at(0.95),
            max: at(1.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_statistics_are_nearest_rank() {
        let d = Distribution::of((1..=101).rev().map(f64::from).collect());
        assert_eq!((d.min, d.median, d.p95, d.max), (1.0, 51.0, 96.0, 101.0));
        assert!(Distribution::of(Vec::new()).median.is_nan());
    }
}
