//! Runtime values as Rust expressions: every constant a generated crate holds is emitted from
//! the very value the host flies, so the crate and the host verification cannot drift apart.
//!
//! Floats are printed in their shortest form that reads back to the same `f32`, so the
//! emitted constant is bit-for-bit the value computed here.

use proc_macro2::{Literal, TokenStream};
use quote::quote;
use rotorgen_runtime::allocation::AllocatorData;
use rotorgen_runtime::control::attitude::{AttitudeGains, AttitudeLaw};
use rotorgen_runtime::control::backstepping::{BacksteppingGains, DifferentiatorGains};
use rotorgen_runtime::control::cascade::{CascadeConfig, ControlLaw};
use rotorgen_runtime::control::drag::DragModel;
use rotorgen_runtime::control::euler_pid::EulerPidGains;
use rotorgen_runtime::control::fuzzy::{FuzzyGains, Tsk};
use rotorgen_runtime::control::lqr::LqrGains;
use rotorgen_runtime::control::motor::{MotorMap, SpeedGains};
use rotorgen_runtime::control::observer::ObserverGains;
use rotorgen_runtime::control::position::{PositionGains, VehicleLimits};
use rotorgen_runtime::control::rate::RateGains;
use rotorgen_runtime::control::transition::TransitionGains;

/// A value that can be written as a Rust constant expression.
pub trait Emit {
    /// The expression.
    fn emit(&self) -> TokenStream;
}

/// The shortest decimal text that parses back to exactly `v` (finite `v`), always in float
/// syntax (`1.0`, `2.5e-7`), without sign.
pub fn float_text(v: f32) -> String {
    let a = v.abs();
    let text = if a != 0.0 && !(1e-4..1e7).contains(&a) {
        format!("{a:e}")
    } else {
        format!("{a}")
    };
    if text.contains(['.', 'e']) {
        text
    } else {
        format!("{text}.0")
    }
}

impl Emit for f32 {
    fn emit(&self) -> TokenStream {
        let v = *self;
        if v.is_nan() {
            return quote!(f32::NAN);
        }
        if v.is_infinite() {
            return if v > 0.0 {
                quote!(f32::INFINITY)
            } else {
                quote!(f32::NEG_INFINITY)
            };
        }
        let lit: TokenStream = match float_text(v).parse() {
            Ok(t) => t,
            // float_text only produces digits, '.', 'e' and '-' in the exponent.
            Err(_) => quote!(f32::NAN),
        };
        if v.is_sign_negative() {
            quote!(-#lit)
        } else {
            lit
        }
    }
}

impl Emit for u32 {
    fn emit(&self) -> TokenStream {
        let lit = Literal::u32_unsuffixed(*self);
        quote!(#lit)
    }
}

impl Emit for usize {
    fn emit(&self) -> TokenStream {
        let lit = Literal::usize_unsuffixed(*self);
        quote!(#lit)
    }
}

impl Emit for bool {
    fn emit(&self) -> TokenStream {
        if *self { quote!(true) } else { quote!(false) }
    }
}

impl<T: Emit, const K: usize> Emit for [T; K] {
    fn emit(&self) -> TokenStream {
        let items = self.iter().map(Emit::emit);
        quote!([#(#items),*])
    }
}

impl<T: Emit> Emit for Option<T> {
    fn emit(&self) -> TokenStream {
        match self {
            Some(v) => {
                let v = v.emit();
                quote!(Some(#v))
            }
            None => quote!(None),
        }
    }
}

// The structs below are destructured exhaustively: a field added to a runtime type fails to
// compile here instead of silently taking a default in generated crates.

impl Emit for VehicleLimits {
    fn emit(&self) -> TokenStream {
        let Self {
            mass,
            gravity,
            min_thrust,
            max_thrust,
        } = self;
        let (mass, gravity, min_thrust, max_thrust) = (
            mass.emit(),
            gravity.emit(),
            min_thrust.emit(),
            max_thrust.emit(),
        );
        quote!(VehicleLimits { mass: #mass, gravity: #gravity, min_thrust: #min_thrust,
            max_thrust: #max_thrust })
    }
}

impl Emit for PositionGains {
    fn emit(&self) -> TokenStream {
        let Self {
            kp,
            kv,
            ki,
            max_speed,
            max_accel,
            max_integral,
            tan_max_tilt,
            max_brake,
        } = self;
        let (kp, kv, ki) = (kp.emit(), kv.emit(), ki.emit());
        let (max_speed, max_accel, max_integral, tan_max_tilt, max_brake) = (
            max_speed.emit(),
            max_accel.emit(),
            max_integral.emit(),
            tan_max_tilt.emit(),
            max_brake.emit(),
        );
        quote!(PositionGains { kp: #kp, kv: #kv, ki: #ki, max_speed: #max_speed,
            max_accel: #max_accel, max_integral: #max_integral, tan_max_tilt: #tan_max_tilt,
            max_brake: #max_brake })
    }
}

impl Emit for AttitudeLaw {
    fn emit(&self) -> TokenStream {
        match self {
            AttitudeLaw::Geometric => quote!(AttitudeLaw::Geometric),
            AttitudeLaw::Euler => quote!(AttitudeLaw::Euler),
        }
    }
}

impl Emit for AttitudeGains {
    fn emit(&self) -> TokenStream {
        let Self {
            kp,
            max_rate,
            max_accel,
        } = self;
        let (kp, max_rate, max_accel) = (kp.emit(), max_rate.emit(), max_accel.emit());
        quote!(AttitudeGains { kp: #kp, max_rate: #max_rate, max_accel: #max_accel })
    }
}

impl Emit for RateGains<f32> {
    fn emit(&self) -> TokenStream {
        let Self {
            kp,
            ki,
            kd,
            derivative_cutoff,
            error_limit,
            output_limit,
            integral_limit,
        } = self;
        let (kp, ki, kd, cutoff) = (kp.emit(), ki.emit(), kd.emit(), derivative_cutoff.emit());
        let (error_limit, output_limit, integral_limit) = (
            error_limit.emit(),
            output_limit.emit(),
            integral_limit.emit(),
        );
        quote!(RateGains { kp: #kp, ki: #ki, kd: #kd, derivative_cutoff: #cutoff,
            error_limit: #error_limit, output_limit: #output_limit,
            integral_limit: #integral_limit })
    }
}

impl<const N: usize> Emit for AllocatorData<N, f32> {
    fn emit(&self) -> TokenStream {
        let Self {
            rotor_wrench,
            rows,
            row_index,
            row_weight,
            columns,
            gram,
            inverse_hessian,
            u_scale,
            u_scale_inv,
            gamma,
            x_pref,
            wrench_gain,
            u_offset,
            multiplier_tolerance,
            max_iterations,
        } = self;
        let (rotor_wrench, rows, row_index, row_weight) = (
            rotor_wrench.emit(),
            rows.emit(),
            row_index.emit(),
            row_weight.emit(),
        );
        let (columns, u_scale, u_scale_inv, gamma) = (
            columns.emit(),
            u_scale.emit(),
            u_scale_inv.emit(),
            gamma.emit(),
        );
        let (gram, x_pref, wrench_gain, u_offset) = (
            gram.emit(),
            x_pref.emit(),
            wrench_gain.emit(),
            u_offset.emit(),
        );
        let (tolerance, max_iterations) = (multiplier_tolerance.emit(), max_iterations.emit());
        let inverse_hessian = inverse_hessian.emit();
        quote!(AllocatorData { rotor_wrench: #rotor_wrench, rows: #rows, row_index: #row_index,
            row_weight: #row_weight, columns: #columns, gram: #gram,
            inverse_hessian: #inverse_hessian, u_scale: #u_scale,
            u_scale_inv: #u_scale_inv, gamma: #gamma, x_pref: #x_pref,
            wrench_gain: #wrench_gain, u_offset: #u_offset, multiplier_tolerance: #tolerance,
            max_iterations: #max_iterations })
    }
}

impl<const N: usize> Emit for MotorMap<N> {
    fn emit(&self) -> TokenStream {
        let Self { slope, offset } = self;
        let (slope, offset) = (slope.emit(), offset.emit());
        quote!(MotorMap { slope: #slope, offset: #offset })
    }
}

impl Emit for SpeedGains {
    fn emit(&self) -> TokenStream {
        let Self {
            kp,
            ki,
            max_integral,
        } = self;
        let (kp, ki, max_integral) = (kp.emit(), ki.emit(), max_integral.emit());
        quote!(SpeedGains { kp: #kp, ki: #ki, max_integral: #max_integral })
    }
}

impl Emit for TransitionGains {
    fn emit(&self) -> TokenStream {
        if *self == TransitionGains::OFF {
            return quote!(TransitionGains::OFF);
        }
        let Self {
            min_duration,
            min_jump,
            max_speed,
            max_accel,
        } = self;
        let (min_duration, min_jump, max_speed, max_accel) = (
            min_duration.emit(),
            min_jump.emit(),
            max_speed.emit(),
            max_accel.emit(),
        );
        quote!(TransitionGains {
            min_duration: #min_duration, min_jump: #min_jump, max_speed: #max_speed,
            max_accel: #max_accel })
    }
}

impl Emit for ObserverGains {
    fn emit(&self) -> TokenStream {
        let Self {
            gamma,
            chi,
            layer,
            max_estimate,
            model_lag,
            lead,
        } = self;
        let (gamma, chi, layer, max_estimate, model_lag, lead) = (
            gamma.emit(),
            chi.emit(),
            layer.emit(),
            max_estimate.emit(),
            model_lag.emit(),
            lead.emit(),
        );
        quote!(ObserverGains {
            gamma: #gamma, chi: #chi, layer: #layer, max_estimate: #max_estimate,
            model_lag: #model_lag, lead: #lead })
    }
}

impl Emit for DragModel {
    fn emit(&self) -> TokenStream {
        let Self { linear, quadratic } = self;
        let (linear, quadratic) = (linear.emit(), quadratic.emit());
        quote!(DragModel { linear: #linear, quadratic: #quadratic })
    }
}

impl Emit for LqrGains {
    fn emit(&self) -> TokenStream {
        let Self {
            k,
            lag_decay,
            max_position_error,
            columns,
        } = self;
        let (k, lag_decay, max_position_error) =
            (k.emit(), lag_decay.emit(), max_position_error.emit());
        // Binary, a bit per state column: the sparsity reads off the literal.
        // (A binary literal always parses; decimal is the same value should it not.)
        let columns = columns.iter().map(|m| {
            format!("0b{m:032b}")
                .parse::<Literal>()
                .unwrap_or_else(|_| Literal::u32_unsuffixed(*m))
        });
        quote!(LqrGains {
            k: #k,
            lag_decay: #lag_decay,
            max_position_error: #max_position_error,
            columns: [#(#columns),*]
        })
    }
}

impl Emit for DifferentiatorGains {
    fn emit(&self) -> TokenStream {
        let Self {
            kappa,
            r11,
            r21,
            r12,
            r22,
            max_derivative,
        } = self;
        let (kappa, r11, r21, r12, r22, max_derivative) = (
            kappa.emit(),
            r11.emit(),
            r21.emit(),
            r12.emit(),
            r22.emit(),
            max_derivative.emit(),
        );
        quote!(DifferentiatorGains {
            kappa: #kappa, r11: #r11, r21: #r21, r12: #r12, r22: #r22,
            max_derivative: #max_derivative })
    }
}

impl Emit for BacksteppingGains {
    fn emit(&self) -> TokenStream {
        let Self {
            lambda,
            kr,
            ki,
            max_integral,
            c_attitude,
            c_rate,
            coupling,
            differentiator,
        } = self;
        let (lambda, kr, ki, max_integral) =
            (lambda.emit(), kr.emit(), ki.emit(), max_integral.emit());
        let (c_attitude, c_rate, coupling, differentiator) = (
            c_attitude.emit(),
            c_rate.emit(),
            coupling.emit(),
            differentiator.emit(),
        );
        quote!(BacksteppingGains {
            lambda: #lambda, kr: #kr, ki: #ki, max_integral: #max_integral,
            c_attitude: #c_attitude, c_rate: #c_rate, coupling: #coupling,
            differentiator: #differentiator })
    }
}

impl Emit for EulerPidGains {
    fn emit(&self) -> TokenStream {
        let Self {
            position_kp,
            position_ki,
            integral_weight,
            position_kd,
            max_position_integral,
            attitude_kp,
            attitude_ki,
            attitude_kd,
            max_attitude_integral,
        } = self;
        let (position_kp, position_ki, position_kd, max_position_integral) = (
            position_kp.emit(),
            position_ki.emit(),
            position_kd.emit(),
            max_position_integral.emit(),
        );
        let integral_weight = integral_weight.emit();
        let (attitude_kp, attitude_ki, attitude_kd, max_attitude_integral) = (
            attitude_kp.emit(),
            attitude_ki.emit(),
            attitude_kd.emit(),
            max_attitude_integral.emit(),
        );
        quote!(EulerPidGains {
            position_kp: #position_kp, position_ki: #position_ki,
            integral_weight: #integral_weight, position_kd: #position_kd,
            max_position_integral: #max_position_integral,
            attitude_kp: #attitude_kp, attitude_ki: #attitude_ki, attitude_kd: #attitude_kd,
            max_attitude_integral: #max_attitude_integral })
    }
}

impl Emit for Tsk {
    fn emit(&self) -> TokenStream {
        let Self {
            error_scale,
            rate_scale,
            consequents,
        } = self;
        let (error_scale, rate_scale, consequents) =
            (error_scale.emit(), rate_scale.emit(), consequents.emit());
        quote!(Tsk { error_scale: #error_scale, rate_scale: #rate_scale, consequents: #consequents })
    }
}

impl Emit for FuzzyGains {
    fn emit(&self) -> TokenStream {
        let Self { position, attitude } = self;
        let (position, attitude) = (position.emit(), attitude.emit());
        quote!(FuzzyGains { position: #position, attitude: #attitude })
    }
}

impl Emit for ControlLaw {
    fn emit(&self) -> TokenStream {
        match self {
            ControlLaw::Cascade => quote!(ControlLaw::Cascade),
            ControlLaw::Lqr(gains) => {
                let gains = gains.emit();
                quote!(ControlLaw::Lqr(#gains))
            }
            ControlLaw::Backstepping(gains) => {
                let gains = gains.emit();
                quote!(ControlLaw::Backstepping(#gains))
            }
            ControlLaw::EulerPid(gains) => {
                let gains = gains.emit();
                quote!(ControlLaw::EulerPid(#gains))
            }
            ControlLaw::Fuzzy(gains) => {
                let gains = gains.emit();
                quote!(ControlLaw::Fuzzy(#gains))
            }
        }
    }
}

/// Whether an emitted expression holds a non-finite float (`f32::NAN`, `f32::INFINITY` or
/// `f32::NEG_INFINITY`: the only way [`Emit`] writes one). Generation refuses such a constant:
/// a NaN gain would fly as a silent input fault, an infinite limit as no limit.
pub fn has_non_finite(tokens: &TokenStream) -> bool {
    tokens.clone().into_iter().any(|t| match t {
        proc_macro2::TokenTree::Ident(i) => {
            matches!(i.to_string().as_str(), "NAN" | "INFINITY" | "NEG_INFINITY")
        }
        proc_macro2::TokenTree::Group(g) => has_non_finite(&g.stream()),
        _ => false,
    })
}

/// The pieces of a [`CascadeConfig`], each emitted as its own documented constant; the
/// configuration itself refers to them by these names.
pub struct ConfigParts {
    /// `(constant name, type, expression)` per part, in the order the config lists them.
    pub parts: Vec<(&'static str, TokenStream, TokenStream)>,
    /// The `CascadeConfig` expression referring to the parts.
    pub config: TokenStream,
    /// `use` items for the gain types of the law the configuration runs (only those: an
    /// unused import would warn in the generated crate).
    pub law_imports: TokenStream,
}

/// Splits `config` into named constants.
pub fn config_parts<const N: usize>(config: &CascadeConfig<N>) -> ConfigParts {
    let CascadeConfig {
        period,
        attitude_divider,
        position_divider,
        vehicle,
        inertia,
        inertia_inverse,
        position,
        attitude_law,
        attitude,
        rate,
        allocator,
        omega_min,
        omega_max,
        max_step,
        motor,
        law,
        speed_loop,
        rate_observer,
        velocity_observer,
        drag,
        transition,
    } = config;
    let parts = vec![
        ("VEHICLE_LIMITS", quote!(VehicleLimits), vehicle.emit()),
        ("INERTIA", quote!([[f32; 3]; 3]), inertia.emit()),
        ("POSITION_GAINS", quote!(PositionGains), position.emit()),
        ("ATTITUDE_LAW", quote!(AttitudeLaw), attitude_law.emit()),
        ("ATTITUDE_GAINS", quote!(AttitudeGains), attitude.emit()),
        ("RATE_GAINS", quote!(RateGains<f32>), rate.emit()),
        (
            "ALLOCATOR",
            quote!(AllocatorData<ROTOR_COUNT>),
            allocator.emit(),
        ),
        ("OMEGA_MIN", quote!([f32; ROTOR_COUNT]), omega_min.emit()),
        ("OMEGA_MAX", quote!([f32; ROTOR_COUNT]), omega_max.emit()),
        (
            "MAX_SPEED_STEP",
            quote!([f32; ROTOR_COUNT]),
            max_step.emit(),
        ),
        ("MOTOR_MAP", quote!(MotorMap<ROTOR_COUNT>), motor.emit()),
        ("CONTROL_LAW", quote!(ControlLaw), law.emit()),
        ("SPEED_LOOP", quote!(Option<SpeedGains>), speed_loop.emit()),
        (
            "INERTIA_INVERSE",
            quote!([[f32; 3]; 3]),
            inertia_inverse.emit(),
        ),
        ("RATE_OBSERVER", quote!(ObserverGains), rate_observer.emit()),
        (
            "VELOCITY_OBSERVER",
            quote!(ObserverGains),
            velocity_observer.emit(),
        ),
        ("DRAG", quote!(DragModel), drag.emit()),
        ("TRANSITION", quote!(TransitionGains), transition.emit()),
    ];
    let (period, attitude_divider, position_divider) = (
        period.emit(),
        attitude_divider.emit(),
        position_divider.emit(),
    );
    let config = quote!(CascadeConfig {
        period: #period,
        attitude_divider: #attitude_divider,
        position_divider: #position_divider,
        vehicle: VEHICLE_LIMITS,
        inertia: INERTIA,
        position: POSITION_GAINS,
        attitude_law: ATTITUDE_LAW,
        attitude: ATTITUDE_GAINS,
        rate: RATE_GAINS,
        allocator: ALLOCATOR,
        omega_min: OMEGA_MIN,
        omega_max: OMEGA_MAX,
        max_step: MAX_SPEED_STEP,
        motor: MOTOR_MAP,
        law: CONTROL_LAW,
        speed_loop: SPEED_LOOP,
        inertia_inverse: INERTIA_INVERSE,
        rate_observer: RATE_OBSERVER,
        velocity_observer: VELOCITY_OBSERVER,
        drag: DRAG,
        transition: TRANSITION,
    });
    let law_imports = match law {
        ControlLaw::Cascade => quote!(),
        ControlLaw::Lqr(_) => quote!(
            use rotorgen_runtime::control::lqr::LqrGains;
        ),
        ControlLaw::Backstepping(_) => quote!(
            use rotorgen_runtime::control::backstepping::{BacksteppingGains, DifferentiatorGains};
        ),
        ControlLaw::EulerPid(_) => quote!(
            use rotorgen_runtime::control::euler_pid::EulerPidGains;
        ),
        ControlLaw::Fuzzy(_) => quote!(
            use rotorgen_runtime::control::fuzzy::{FuzzyGains, Tsk};
        ),
    };
    ConfigParts {
        parts,
        config,
        law_imports,
    }
}

// The estimator's gains: emitted with full paths, since the control laws' `AttitudeGains` and
// `PositionGains` hold the short names in a generated crate.

impl Emit for rotorgen_runtime::estimation::attitude::AttitudeGains {
    fn emit(&self) -> TokenStream {
        let Self {
            kp,
            ki,
            mag_weight,
            gravity,
            accel_tolerance,
            mag_reference,
            max_bias,
            attitude_kp,
            attitude_ki,
            history_period_s,
            aided_accel_weight,
            aided_bias_rate,
        } = self;
        let (kp, ki, mag_weight, gravity, accel_tolerance) = (
            kp.emit(),
            ki.emit(),
            mag_weight.emit(),
            gravity.emit(),
            accel_tolerance.emit(),
        );
        let (mag_reference, max_bias, attitude_kp, attitude_ki, history_period_s) = (
            mag_reference.emit(),
            max_bias.emit(),
            attitude_kp.emit(),
            attitude_ki.emit(),
            history_period_s.emit(),
        );
        let (aided_accel_weight, aided_bias_rate) =
            (aided_accel_weight.emit(), aided_bias_rate.emit());
        quote!(rotorgen_runtime::estimation::attitude::AttitudeGains {
            kp: #kp, ki: #ki, mag_weight: #mag_weight, gravity: #gravity,
            accel_tolerance: #accel_tolerance, mag_reference: #mag_reference,
            max_bias: #max_bias, attitude_kp: #attitude_kp, attitude_ki: #attitude_ki,
            history_period_s: #history_period_s, aided_accel_weight: #aided_accel_weight,
            aided_bias_rate: #aided_bias_rate })
    }
}

impl Emit for rotorgen_runtime::estimation::position::AxisGains {
    fn emit(&self) -> TokenStream {
        let Self {
            kp,
            kv,
            kb,
            innovation_sigma,
        } = self;
        let (kp, kv, kb, sigma) = (kp.emit(), kv.emit(), kb.emit(), innovation_sigma.emit());
        quote!(rotorgen_runtime::estimation::position::AxisGains {
            kp: #kp, kv: #kv, kb: #kb, innovation_sigma: #sigma })
    }
}

impl Emit for rotorgen_runtime::estimation::position::VelocityFixGains {
    fn emit(&self) -> TokenStream {
        let Self {
            position,
            velocity,
            position_sigma,
            velocity_sigma,
        } = self;
        let (p, v, ps, vs) = (
            position.emit(),
            velocity.emit(),
            position_sigma.emit(),
            velocity_sigma.emit(),
        );
        quote!(rotorgen_runtime::estimation::position::VelocityFixGains {
            position: #p, velocity: #v, position_sigma: #ps, velocity_sigma: #vs })
    }
}

impl Emit for rotorgen_runtime::estimation::position::PositionGains {
    fn emit(&self) -> TokenStream {
        let Self {
            horizontal,
            vertical,
            horizontal_velocity,
            vertical_velocity,
            baro,
            gate_sigma,
            history_period_s,
            output_smoothing_s,
            gravity,
        } = self;
        let (h, v, hv, vv, b) = (
            horizontal.emit(),
            vertical.emit(),
            horizontal_velocity.emit(),
            vertical_velocity.emit(),
            baro.emit(),
        );
        let (gate, history, smoothing, gravity) = (
            gate_sigma.emit(),
            history_period_s.emit(),
            output_smoothing_s.emit(),
            gravity.emit(),
        );
        quote!(rotorgen_runtime::estimation::position::PositionGains {
            horizontal: #h, vertical: #v, horizontal_velocity: #hv, vertical_velocity: #vv,
            baro: #b, gate_sigma: #gate, history_period_s: #history,
            output_smoothing_s: #smoothing, gravity: #gravity })
    }
}

impl Emit for rotorgen_runtime::estimation::EstimatorConfig {
    fn emit(&self) -> TokenStream {
        let Self {
            attitude,
            position,
            imu_period_s,
            bias_settle_s,
        } = self;
        let (a, p, imu, settle) = (
            attitude.emit(),
            position.emit(),
            imu_period_s.emit(),
            bias_settle_s.emit(),
        );
        quote!(rotorgen_runtime::estimation::EstimatorConfig {
            attitude: #a, position: #p, imu_period_s: #imu, bias_settle_s: #settle })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn every_finite_f32_reads_back_bit_for_bit(bits in any::<u32>()) {
            let v = f32::from_bits(bits);
            prop_assume!(v.is_finite());
            let text = float_text(v);
            let back: f32 = text.parse().map_err(|e| TestCaseError::fail(format!("{text}: {e}")))?;
            prop_assert_eq!(back.to_bits(), v.abs().to_bits(), "{}", text);
            // Rust float-literal syntax: a '.' or an exponent, so `1` never reads as an integer.
            prop_assert!(text.contains(['.', 'e']));
        }
    }

    #[test]
    fn non_finite_values_are_found_at_any_depth() {
        assert!(!has_non_finite(&[1.0f32, -2.5e-7].emit()));
        assert!(has_non_finite(&[[0.0f32, f32::NAN]].emit()));
        assert!(has_non_finite(&[1.0f32, f32::NEG_INFINITY].emit()));
        assert!(has_non_finite(&f32::INFINITY.emit()));
    }

    #[test]
    fn negative_values_and_specials_emit_as_expressions() {
        assert_eq!((-2.5f32).emit().to_string(), "- 2.5");
        assert_eq!(1e-7f32.emit().to_string(), "1e-7");
        assert_eq!(f32::INFINITY.emit().to_string(), "f32 :: INFINITY");
        assert_eq!([1.0f32, 0.0].emit().to_string(), "[1.0 , 0.0]");
    }
}
