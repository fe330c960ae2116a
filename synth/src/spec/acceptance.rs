//! The optional `[acceptance]` section: acceptance criteria this airframe is judged at its own
//! value instead of the default (`rotorgen generate --accept NAME=VALUE`, kept with the spec so
//! that every run of `generate` judges the airframe the same way). Each key names one
//! criterion (the same names `--accept` takes, `crate::verify::Thresholds::named`) and its
//! value is in that criterion's unit; a `#` comment beside it is where the reason belongs.

/// Every criterion `[acceptance]` may set, in `crate::verify::Thresholds::named`'s order
/// (`synth/tests/tidy.rs` holds the two lists equal).
pub const CRITERIA: &[&str] = &[
    "hover_error_m",
    "step_settling_s",
    "step_overshoot_pct",
    "helix_error_m",
    "octagonal_helix_error_m",
    "turbulence_rms_m",
    "turbulence_max_m",
    "turbulence_tilt_deg",
    "aero_helix_error_m",
    "aero_circle_error_m",
    "aero_octagonal_helix_error_m",
    "failure_error_m",
    "failure_yaw_rate_rad_s",
];

/// The `[acceptance]` section: each criterion the spec sets, with its value, in file order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AcceptanceSpec {
    /// `(criterion, value)`: a name of [`CRITERIA`] and a finite positive value in its unit.
    pub criteria: Vec<(&'static str, f64)>,
}
