//! The generated crate's `src/lib.rs`: the airframe's constants and the public API
//! (`Controller`, `State`, `Setpoint`, `Output`, `allocate`) as thin wrappers around the
//! runtime crate, which holds the algorithms once for every airframe.

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

use super::Facts;
use super::literal::Emit;

/// Doc attributes for `text`, one per line (so no line break in user text can end a comment).
pub fn docs(text: &str) -> TokenStream {
    let lines = text.lines().map(|l| format!(" {l}").trim_end().to_string());
    quote!(#(#[doc = #lines])*)
}

/// Inner doc attributes for `text`, one per line.
fn inner_docs(text: &str) -> TokenStream {
    let lines = text.lines().map(|l| format!(" {l}").trim_end().to_string());
    quote!(#(#![doc = #lines])*)
}

fn f32_row(values: &[f64]) -> TokenStream {
    let v = values.iter().map(|x| (*x as f32).emit());
    quote!([#(#v),*])
}

/// The tokens of `src/lib.rs`.
pub fn lib_rs(f: &Facts) -> TokenStream {
    let n = f.rotor_count.emit();
    let crate_docs = inner_docs(&f.crate_doc());
    let every = super::text::every;
    let period_doc = docs(&format!(
        "Base control period, s ({:.0} Hz): call [`Controller::step`] at this period. The rate\n\
         loop, allocation and motor map run on every call, the attitude loop {} and the\n\
         position loop {}.",
        1.0 / f.period_s,
        every(f.attitude_divider),
        every(f.position_divider)
    ));
    let hover = f32_row(&f.hover_speed);
    let w_u = f32_row(&f.input_weights);
    let spec_hash = &f.hash;
    let rotorgen_version = super::ROTORGEN_VERSION;
    let runtime_version = rotorgen_runtime::VERSION;
    let part_items = f.config.parts.iter().map(|(name, ty, value)| {
        let ident = format_ident!("{}", name);
        let doc = docs(super::part_doc(name));
        quote!(#doc pub const #ident: #ty = #value;)
    });
    let config = &f.config.config;
    let law_imports = &f.config.law_imports;
    let estimator = &f.estimator;
    let estimator_doc = docs(&format!(
        "The estimator's gains, computed by rotorgen in f64 from `[sensors]` ({}): the\n\
         attitude filter's crossovers from the gyro, accelerometer and motion-capture noise, the\n\
         position filter's steady-state Kalman gains from the discrete Riccati equation.",
        super::sensors_summary(&f.sensors)
    ));
    let by_source = f.estimator_by_source.iter().map(|(kind, tokens)| {
        let upper = kind.as_str().to_uppercase();
        let (config, suite) = (
            format_ident!("{}_ESTIMATOR_CONFIG", upper),
            format_ident!("{}Suite", upper[..1].to_string() + &kind.as_str()[1..]),
        );
        let doc = docs(&format!(
            "[`ESTIMATOR_CONFIG`] for a `{}` position source: the spec's figures if it is the\n\
             spec's source, the defaults otherwise (README, \"State estimation\").",
            kind.as_str()
        ));
        let suite_doc = docs(&format!(
            "The sensors of [`{config}`], for [`EstimatorFor`]."
        ));
        quote! {
            #doc
            pub const #config: rotorgen_runtime::estimation::EstimatorConfig = #tokens;
            #suite_doc
            #[derive(Debug, Clone, Copy, PartialEq, Eq)]
            pub struct #suite;
            impl rotorgen_runtime::estimation::Sensors for #suite {
                const CONFIG: &'static rotorgen_runtime::estimation::EstimatorConfig = &#config;
            }
        }
    });
    quote! {
        #crate_docs
        #![no_std]
        #![forbid(unsafe_code)]
        #![deny(missing_docs)]
        #![deny(clippy::unwrap_used)]
        #![deny(clippy::expect_used)]
        #![deny(clippy::panic)]
        #![deny(clippy::indexing_slicing)]

        use rotorgen_runtime::allocation::AllocatorData;
        use rotorgen_runtime::control::attitude::{AttitudeGains, AttitudeLaw};
        use rotorgen_runtime::control::cascade::{CascadeConfig, ControlLaw};
        #law_imports
        use rotorgen_runtime::control::drag::DragModel;
        use rotorgen_runtime::control::motor::{MotorMap, SpeedGains};
        use rotorgen_runtime::control::observer::ObserverGains;
        use rotorgen_runtime::control::position::{PositionGains, VehicleLimits};
        use rotorgen_runtime::control::rate::RateGains;
        use rotorgen_runtime::control::transition::TransitionGains;

        pub use rotorgen_runtime::allocation::{ActiveSet, AllocationStatus, BoundState};
        pub use rotorgen_runtime::control::cascade::ControlStatus as Status;
        pub use rotorgen_runtime::control::cascade::VehicleState;
        pub use rotorgen_runtime::control::cascade::CascadeOutput;

        /// Number of rotors; index `i` of every per-rotor array is rotor `i + 1` of the spec.
        pub const ROTOR_COUNT: usize = #n;

        #period_doc
        pub const CONTROL_PERIOD_S: f32 = CONFIG.period;

        /// SHA-256 of the spec text this crate was generated from (hex), as in the `@generated`
        /// line of every file.
        pub const SPEC_SHA256: &str = #spec_hash;

        /// Version of rotorgen that generated this crate.
        pub const ROTORGEN_VERSION: &str = #rotorgen_version;

        /// Version of `rotorgen-runtime` this crate was generated for; the build fails against
        /// any other.
        pub const RUNTIME_VERSION: &str = #runtime_version;

        const _: () = assert!(
            rotorgen_runtime::tables::same_text(rotorgen_runtime::VERSION, RUNTIME_VERSION),
            "built against a rotorgen-runtime other than the one this crate was generated for"
        );

        #(#part_items)*

        /// Everything the runtime cascade needs for this airframe.
        pub const CONFIG: CascadeConfig<ROTOR_COUNT> = #config;

        /// Effectiveness matrix: rows Fx, Fy, Fz (N), Mx, My, Mz (N m), body FRD about the centre
        /// of gravity, per unit `w^2` (rad^2/s^2) of each rotor. Computed in f64 from the spec's
        /// rotor positions, axes, spins, `ct` and `cm`, rounded once: the allocator's own
        /// table ([`ALLOCATOR`]), transposed.
        pub const EFFECTIVENESS: [[f32; ROTOR_COUNT]; 6] =
            rotorgen_runtime::tables::effectiveness(&ALLOCATOR);

        /// Lower bound on `u = w^2` per rotor, rad^2/s^2: [`OMEGA_MIN`] squared, as the
        /// allocator's bounds are formed.
        pub const U_MIN: [f32; ROTOR_COUNT] = rotorgen_runtime::tables::squared(&OMEGA_MIN);

        /// Upper bound on `u = w^2` per rotor, rad^2/s^2: [`OMEGA_MAX`] squared.
        pub const U_MAX: [f32; ROTOR_COUNT] = rotorgen_runtime::tables::squared(&OMEGA_MAX);

        /// Diagonal of `Wv`: allocation minimises `|Wv (B u - v)|^2 + |Wu (u - U_PREFERRED)|^2`.
        /// Each axis's priority from the spec's `[allocation]` divided by that axis's scale (the
        /// wrench all rotors at full speed could give it); 0 for axes the airframe cannot
        /// produce independently. From [`ALLOCATOR`].
        pub const ALLOCATION_OUTPUT_WEIGHTS: [f32; 6] =
            rotorgen_runtime::tables::output_weights(&ALLOCATOR);

        /// Diagonal of `Wu` (see [`ALLOCATION_OUTPUT_WEIGHTS`]): `sqrt(regularization)` over
        /// each rotor's `U_MAX`, per rad^2/s^2 (asserted at compile time against the
        /// allocator's `gamma` and `u_scale`, 1e-5 relative).
        pub const ALLOCATION_INPUT_WEIGHTS: [f32; ROTOR_COUNT] = #w_u;

        const _: () = assert!(
            rotorgen_runtime::tables::input_weights_match(&ALLOCATION_INPUT_WEIGHTS, &ALLOCATOR, 1e-5),
            "ALLOCATION_INPUT_WEIGHTS disagrees with the allocator's regularisation"
        );

        /// Preferred `u = w^2`: the hover solution, clamped into the speed limits, rad^2/s^2.
        /// From [`ALLOCATOR`].
        pub const U_PREFERRED: [f32; ROTOR_COUNT] = rotorgen_runtime::tables::preferred(&ALLOCATOR);

        /// Rotor speeds that hold hover with no wind, rad/s (the hover trim of `rotorgen
        /// check`). Squared, it is [`U_PREFERRED`] wherever that is inside the speed limits
        /// (asserted at compile time, 1e-5 relative).
        pub const HOVER_ROTOR_SPEED: [f32; ROTOR_COUNT] = #hover;

        const _: () = assert!(
            rotorgen_runtime::tables::hover_matches(&HOVER_ROTOR_SPEED, &U_PREFERRED, &U_MIN, &U_MAX, 1e-5),
            "HOVER_ROTOR_SPEED disagrees with the allocator's preferred command"
        );


        /// The measured vehicle state, from the firmware's estimator: `position` (world NED, m),
        /// `velocity` (world NED, m/s), `attitude` (quaternion `[w, x, y, z]` rotating body FRD
        /// into world NED), `angular_velocity` (body FRD, rad/s). `State::LEVEL` is at rest at
        /// the origin, level, facing north.
        pub type State = VehicleState;

        /// What the vehicle should do, world NED: `position` (m), `velocity` (m/s) and
        /// `acceleration` (m/s^2) feedforward, `yaw` (rad, 0 = north, positive clockwise seen
        /// from above) and `yaw_rate` (rad/s).
        pub type Setpoint = rotorgen_runtime::control::api::Setpoint;

        /// An attitude command for `Controller::step_attitude` (stabilised flight): `angles`
        /// (Z-Y-X Euler roll, pitch, yaw, rad, body FRD to world NED) and `thrust` (collective,
        /// N, held within the thrust limits).
        pub type AttitudeSetpoint = rotorgen_runtime::control::cascade::AttitudeSetpoint;

        /// One step's commands and how the step went: `rotor_speed` (rad/s, 0 for stopped
        /// rotors), `throttle` (0 to 1, from the motor map), `u = w^2` (rad^2/s^2), `wrench` (asked
        /// of the allocator: Fx, Fy, Fz in N, Mx, My, Mz in N m, body FRD) and `status`
        /// (saturation, the wrench that could not be allocated, limits hit, input faults).
        pub type Output = CascadeOutput<ROTOR_COUNT>;

        /// This airframe's constants, for the runtime's controller.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub struct Frame;

        impl rotorgen_runtime::control::api::Airframe<ROTOR_COUNT> for Frame {
            const CONFIG: &'static CascadeConfig<ROTOR_COUNT> = &CONFIG;
        }

        /// The whole flight controller for this airframe: `new()` (const), `reset`,
        /// `set_failed_rotors` (bit `i` = rotor `i + 1`), `failed_rotors`, `step` (every
        /// [`CONTROL_PERIOD_S`]; the jerk feedforward is estimated from successive acceleration
        /// setpoints), `step_with_jerk`, `step_with_rotor_speeds` and `step_attitude` (an
        /// attitude and a thrust instead of a position). Position, attitude and rate
        /// loops, constrained allocation and the motor map; fixed size, no heap, bounded work.
        pub type Controller = rotorgen_runtime::control::api::Controller<Frame, ROTOR_COUNT>;

        pub use rotorgen_runtime::estimation::{EstimatorStatus, FixOutcome, PositionFix};

        #estimator_doc
        pub const ESTIMATOR_CONFIG: rotorgen_runtime::estimation::EstimatorConfig = #estimator;

        /// Nominal period of [`Estimator::update_imu`], s: the IMU rate the gains were designed
        /// for (`[sensors] imu_rate_hz`, default the control rate).
        pub const IMU_PERIOD_S: f32 = ESTIMATOR_CONFIG.imu_period_s;

        /// This airframe's sensors, for the runtime's estimator.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub struct SensorSuite;

        impl rotorgen_runtime::estimation::Sensors for SensorSuite {
            const CONFIG: &'static rotorgen_runtime::estimation::EstimatorConfig = &ESTIMATOR_CONFIG;
        }

        /// The state estimator for this airframe's sensors: `new()` (const), `reset`,
        /// `update_imu(gyro, accel, dt)` (every [`IMU_PERIOD_S`]), `update_mag(field)`,
        /// `update_position(fix)` (position, optional velocity and attitude, age),
        /// `update_baro(height)`, `state()` (the [`State`] [`Controller::step`] takes) and
        /// `status()`. Seed 002's complementary filter on SO(3) with gyro-bias estimation and a
        /// fixed-gain Kalman filter per axis with late fixes replayed; fixed size, no heap,
        /// bounded work, a state that is always finite.
        pub type Estimator = rotorgen_runtime::estimation::Estimator<SensorSuite>;

        /// The estimator with the gains of another sensor suite ([`GnssSuite`], [`MocapSuite`]):
        /// the same methods as [`Estimator`].
        pub type EstimatorFor<S> = rotorgen_runtime::estimation::Estimator<S>;

        #(#by_source)*

        /// Result of [`allocate`]: `u` (rad^2/s^2), `rotor_speed` (rad/s), the achieved and the
        /// unallocated wrench, the active set, the status and the iterations used.
        pub type Allocation = rotorgen_runtime::allocation::Allocation<ROTOR_COUNT>;

        /// Allocates `wrench` (Fx, Fy, Fz in N, Mx, My, Mz in N m, body FRD) within the speed
        /// limits with the rotors in `failed_mask` stopped (bit `i` = rotor `i + 1`), from a cold
        /// start and with no rate limit: the allocator alone, for firmware that keeps its own
        /// attitude control.
        pub fn allocate(wrench: &[f32; 6], failed_mask: u32) -> Allocation {
            let mut warm = ActiveSet::new();
            allocate_warm(wrench, failed_mask, &mut warm)
        }

        /// [`allocate`] warm-started from (and updating) the active set of the previous call.
        pub fn allocate_warm(wrench: &[f32; 6], failed_mask: u32, warm: &mut ActiveSet<ROTOR_COUNT>) -> Allocation {
            rotorgen_runtime::control::api::allocate_within(&CONFIG, wrench, failed_mask, warm)
        }
    }
}
