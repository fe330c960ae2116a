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

fn f32_matrix<const K: usize>(rows: &[Vec<f64>; K]) -> TokenStream {
    let rows = rows.iter().map(|r| {
        let v: Vec<TokenStream> = r.iter().map(|x| (*x as f32).emit()).collect();
        quote!([#(#v),*])
    });
    quote!([#(#rows),*])
}

fn f32_row(values: &[f64]) -> TokenStream {
    let v = values.iter().map(|x| (*x as f32).emit());
    quote!([#(#v),*])
}

/// The tokens of `src/lib.rs`.
pub fn lib_rs(f: &Facts) -> TokenStream {
    let n = f.rotor_count.emit();
    let crate_docs = inner_docs(&f.crate_doc());
    let period = (f.period_s as f32).emit();
    let every = |n: u32| {
        if n <= 1 {
            "on every call".to_string()
        } else {
            format!("every {n} calls")
        }
    };
    let period_doc = docs(&format!(
        "Base control period, s ({:.0} Hz): call [`Controller::step`] at this period. The rate\n\
         loop, allocation and motor map run on every call, the attitude loop {} and the\n\
         position loop {}.",
        1.0 / f.period_s,
        every(f.attitude_divider),
        every(f.position_divider)
    ));
    let b = f32_matrix::<6>(&f.effectiveness);
    let u_min = f32_row(&f.u_min);
    let u_max = f32_row(&f.u_max);
    let w_v = f32_row(&f.output_weights);
    let w_u = f32_row(&f.input_weights);
    let u_pref = f32_row(&f.u_pref);
    let hover = f32_row(&f.hover_speed);
    let part_items = f.config.parts.iter().map(|(name, ty, value)| {
        let ident = format_ident!("{}", name);
        let doc = docs(super::part_doc(name));
        quote!(#doc pub const #ident: #ty = #value;)
    });
    let config = &f.config.config;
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
        use rotorgen_runtime::control::cascade::CascadeConfig;
        use rotorgen_runtime::control::lqr::LqrGains;
        use rotorgen_runtime::control::motor::{MotorMap, SpeedGains};
        use rotorgen_runtime::control::position::{PositionGains, VehicleLimits};
        use rotorgen_runtime::control::rate::RateGains;

        pub use rotorgen_runtime::allocation::{ActiveSet, AllocationStatus};
        pub use rotorgen_runtime::control::cascade::ControlStatus as Status;
        pub use rotorgen_runtime::control::cascade::VehicleState;
        pub use rotorgen_runtime::control::cascade::CascadeOutput;

        /// Number of rotors; index `i` of every per-rotor array is rotor `i + 1` of the spec.
        pub const ROTOR_COUNT: usize = #n;

        #period_doc
        pub const CONTROL_PERIOD_S: f32 = #period;

        /// Effectiveness matrix: rows Fx, Fy, Fz (N), Mx, My, Mz (N m), body FRD about the centre
        /// of gravity, per unit `w^2` (rad^2/s^2) of each rotor. Computed in f64 from the spec's
        /// rotor positions, axes, spins, `ct` and `cm`, rounded once.
        pub const EFFECTIVENESS: [[f32; ROTOR_COUNT]; 6] = #b;

        /// Lower bound on `u = w^2` per rotor: `omega_min^2`, rad^2/s^2.
        pub const U_MIN: [f32; ROTOR_COUNT] = #u_min;

        /// Upper bound on `u = w^2` per rotor: `omega_max^2`, rad^2/s^2.
        pub const U_MAX: [f32; ROTOR_COUNT] = #u_max;

        /// Diagonal of `Wv`: allocation minimises `|Wv (B u - v)|^2 + |Wu (u - U_PREFERRED)|^2`.
        /// Each axis's priority from the spec's `[allocation]` divided by that axis's scale (the
        /// wrench all rotors at full speed could give it); 0 for axes the airframe cannot
        /// produce independently.
        pub const ALLOCATION_OUTPUT_WEIGHTS: [f32; 6] = #w_v;

        /// Diagonal of `Wu` (see [`ALLOCATION_OUTPUT_WEIGHTS`]): `sqrt(regularization)` over
        /// each rotor's `U_MAX`, per rad^2/s^2.
        pub const ALLOCATION_INPUT_WEIGHTS: [f32; ROTOR_COUNT] = #w_u;

        /// Preferred `u = w^2`: the hover solution, clamped into the speed limits, rad^2/s^2.
        pub const U_PREFERRED: [f32; ROTOR_COUNT] = #u_pref;

        /// Rotor speeds that hold hover with no wind, rad/s.
        pub const HOVER_ROTOR_SPEED: [f32; ROTOR_COUNT] = #hover;

        #(#part_items)*

        /// Everything the runtime cascade needs for this airframe.
        pub const CONFIG: CascadeConfig<ROTOR_COUNT> = #config;

        /// The measured vehicle state, from the firmware's estimator: `position` (world NED, m),
        /// `velocity` (world NED, m/s), `attitude` (quaternion `[w, x, y, z]` rotating body FRD
        /// into world NED), `angular_velocity` (body FRD, rad/s). `State::LEVEL` is at rest at
        /// the origin, level, facing north.
        pub type State = VehicleState;

        /// What the vehicle should do, world NED: `position` (m), `velocity` (m/s) and
        /// `acceleration` (m/s^2) feedforward, `yaw` (rad, 0 = north, positive clockwise seen
        /// from above) and `yaw_rate` (rad/s).
        pub type Setpoint = rotorgen_runtime::control::api::Setpoint;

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
        /// setpoints), `step_with_jerk` and `step_with_rotor_speeds`. Position, attitude and rate
        /// loops, constrained allocation and the motor map; fixed size, no heap, bounded work.
        pub type Controller = rotorgen_runtime::control::api::Controller<Frame, ROTOR_COUNT>;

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
            rotorgen_runtime::control::api::allocate_within(&ALLOCATOR, &U_MIN, &U_MAX, wrench, failed_mask, warm)
        }
    }
}
