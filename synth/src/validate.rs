//! Checks on the physics of a field-valid airframe: can it make independent thrust, roll, pitch
//! and yaw, can it carry its own weight within its rotor speed limits, and can the embedded
//! allocator's tables be built?

use crate::analysis::{hover_feasible_within_limits, hover_wrench, minimum_norm_solution};
use crate::effectiveness::{FZ, MX, MY, MZ, WRENCH_AXES, effectiveness, rank_of_rows};
use crate::spec::{Airframe, Diagnostic};

const AXIS_MEANING: [&str; 6] = [
    "forward force",
    "lateral force",
    "thrust",
    "roll torque",
    "pitch torque",
    "yaw torque",
];

/// Errors and warnings about what the airframe can physically do (the controller is designed
/// afterwards, by `synth::pipeline::design`).
pub fn check_physics(airframe: &Airframe) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    let b = effectiveness(&airframe.rotors);
    let rotor_span = airframe.rotors_span();

    if !crate::effectiveness::is_computable(&b, &airframe.rotors)
        || !airframe.body.weight().is_finite()
    {
        out.push(Diagnostic::error(
            "rotor_defaults",
            rotor_span,
            "`rotor_defaults`: the rotor coefficients, positions and speed limits overflow when combined (ct * omega_max^2 or arm * thrust is not a finite number); expected physical magnitudes".to_string(),
        ));
        return out;
    }

    let core = [FZ, MX, MY, MZ];
    let r = rank_of_rows(&b, &core);
    if r < 4 {
        // An axis is dependent when dropping it does not lower the rank.
        let dependent: Vec<String> = core
            .iter()
            .filter(|&&k| {
                let rest: Vec<usize> = core.iter().copied().filter(|&j| j != k).collect();
                rank_of_rows(&b, &rest) == r
            })
            .map(|&k| format!("{} ({})", WRENCH_AXES[k], AXIS_MEANING[k]))
            .collect();
        let field = if airframe.spans.layout.is_some() {
            "layout"
        } else {
            "rotor"
        };
        out.push(Diagnostic::error(
            field,
            rotor_span.clone(),
            format!(
                "`{field}`: the thrust/torque rows (Fz, Mx, My, Mz) of the effectiveness matrix have rank {r}, expected 4: the rotors cannot produce thrust and independent roll, pitch and yaw torque; not independent: {} (check spins, positions, axes and cm)",
                dependent.join(", ")
            ),
        ));
        return out;
    }

    let weight = airframe.body.weight();
    let upward = |u_of: fn(&crate::spec::Rotor) -> f64| -> f64 {
        airframe
            .rotors
            .iter()
            .enumerate()
            .map(|(i, rotor)| -b[(FZ, i)] * u_of(rotor))
            .sum()
    };
    let max_up = upward(crate::spec::Rotor::u_max);
    let min_up = upward(crate::spec::Rotor::u_min);
    match hover_feasible_within_limits(airframe, &b) {
        Ok(true) => {}
        Ok(false) => {
            let (_, exact) = minimum_norm_solution(&b, &hover_wrench(airframe));
            let balanced_max = crate::analysis::max_upward_thrust(airframe, &b);
            let why = if weight > max_up {
                format!(
                    "the weight {weight:.3} N exceeds the {max_up:.3} N of upward thrust with every rotor at omega_max"
                )
            } else if weight > balanced_max {
                format!(
                    "the weight {weight:.3} N exceeds the {balanced_max:.3} N of upward thrust the rotors can make with zero torque and zero lateral force (every rotor at omega_max would make {max_up:.3} N, but not balanced)"
                )
            } else if weight < min_up {
                format!(
                    "the weight {weight:.3} N is below the {min_up:.3} N of upward thrust with every rotor at omega_min, so the vehicle climbs at idle"
                )
            } else if !exact {
                "no rotor speeds give thrust equal to the weight with zero torque and zero lateral force (the layout is unbalanced)".to_string()
            } else {
                format!(
                    "no rotor speeds within the limits give thrust equal to the weight ({weight:.3} N) with zero torque; upward thrust ranges {min_up:.3} N to {max_up:.3} N but the balance point needs some rotor outside its speed limits"
                )
            };
            out.push(Diagnostic::error(
                "body.mass",
                airframe.spans.mass.clone(),
                format!("`body.mass`: hover is infeasible: {why}"),
            ));
        }
        Err(e) => out.push(Diagnostic::error(
            "body.mass",
            airframe.spans.mass.clone(),
            format!("`body.mass`: the hover feasibility check could not be solved: {e}"),
        )),
    }
    if max_up > crate::spec::bounds::THRUST_TO_WEIGHT_MAX * weight {
        out.push(Diagnostic::error(
            "body.mass",
            airframe.spans.mass.clone(),
            format!(
                "`body.mass`: the rotors' {max_up:.3e} N of upward thrust is {:.3e} times the weight {weight:.3e} N, expected a thrust-to-weight ratio of at most {} (rotorgen's plausibility bound; racing quadrotors reach about 20): check ct, omega_max and the mass",
                max_up / weight,
                crate::spec::bounds::THRUST_TO_WEIGHT_MAX
            ),
        ));
    }
    if out.iter().any(Diagnostic::is_error) {
        return out;
    }
    let problem = crate::allocation::AllocationProblem::new(
        airframe,
        crate::allocation::AllocationSettings::from_spec(airframe),
    );
    if let Err(e) = crate::allocation::embedded::EmbeddedTables::new(&problem) {
        let (field, span) = match &airframe.spans.allocation {
            Some(span) => ("allocation", span.clone()),
            None => ("layout", rotor_span.clone()),
        };
        out.push(Diagnostic::error(
            field,
            span,
            format!("`{field}`: the embedded allocator cannot be built: {e}; expected priorities that allocate thrust and torque"),
        ));
        return out;
    }
    out
}
