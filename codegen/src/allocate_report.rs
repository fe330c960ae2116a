//! `rotorgen allocate`: one allocation by the embedded solver, with the clarabel optimum beside
//! it and, in JSON, the whole problem so anyone can check the answer.

use std::fmt::Write as _;

use serde::Serialize;
use synth::allocation::embedded::{EmbeddedAllocator, EmbeddedSolution, EmbeddedTables, WarmStart};
use synth::allocation::reference::{ActiveBound, ReferenceSolution};
use synth::allocation::{AllocationProblem, AllocationSettings, reference};
use synth::effectiveness::WRENCH_AXES;
use synth::spec::LoadedSpec;

/// Why the allocation could not be reported.
#[derive(Debug)]
pub enum AllocateError {
    /// The user asked for something invalid (message says what); exit 2.
    Usage(String),
    /// A solver failed; exit 1.
    Internal(String),
}

/// Parses `fx,fy,fz,mx,my,mz`.
pub fn parse_wrench(text: &str) -> Result<[f64; 6], AllocateError> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 6 {
        return Err(AllocateError::Usage(format!(
            "--wrench: found {} values in {text:?}, expected 6: fx,fy,fz,mx,my,mz (N and N m, body FRD; hover thrust is a negative fz)",
            parts.len()
        )));
    }
    let mut out = [0.0; 6];
    for (k, (slot, p)) in out.iter_mut().zip(&parts).enumerate() {
        match p.parse::<f64>() {
            Ok(x) if x.is_finite() => *slot = x,
            _ => {
                return Err(AllocateError::Usage(format!(
                    "--wrench: {} = {p:?} is not a finite number",
                    WRENCH_AXES[k]
                )));
            }
        }
    }
    Ok(out)
}

/// How many times what the rotors together can make a demanded component may be. Beyond it the
/// demand is no test of saturation but a number out of range (f32 overflows at 3.4e38 and the
/// reference solver's scaling breaks down long before).
pub const WRENCH_SCALE_LIMIT: f64 = 1e3;

/// Refuses a demand component beyond [`WRENCH_SCALE_LIMIT`] times the airframe's capacity on
/// that kind of axis (force or torque: the sum over rotors of `|B_ki| u_max_i`, the largest over
/// the three axes of its kind, so that an axis the rotors cannot make at all is bounded too).
fn check_wrench_scale(problem: &AllocationProblem, wrench: &[f64; 6]) -> Result<(), AllocateError> {
    let capacity = |k: usize| -> f64 {
        (0..problem.rotor_count())
            .map(|i| problem.b[(k, i)].abs() * problem.u_max[i])
            .sum()
    };
    let force = (0..3).map(capacity).fold(0.0, f64::max);
    let torque = (3..6).map(capacity).fold(0.0, f64::max);
    for (k, &x) in wrench.iter().enumerate() {
        let (limit, unit) = if k < 3 {
            (WRENCH_SCALE_LIMIT * force, "N")
        } else {
            (WRENCH_SCALE_LIMIT * torque, "N m")
        };
        if x.abs() > limit {
            return Err(AllocateError::Usage(format!(
                "--wrench: {} = {x:e} {unit} is beyond {WRENCH_SCALE_LIMIT} times what the rotors together can make on that kind of axis; expected |{}| <= {limit:.4e} {unit}",
                WRENCH_AXES[k],
                WRENCH_AXES[k].to_lowercase()
            )));
        }
    }
    Ok(())
}

/// Parses `2,5` (1-based rotor numbers) into a mask.
pub fn parse_failed(text: Option<&str>, rotors: usize) -> Result<u32, AllocateError> {
    let Some(text) = text else { return Ok(0) };
    if text.trim().is_empty() {
        return Err(AllocateError::Usage(format!(
            "--failed: found an empty list, expected 1-based rotor numbers separated by commas (1 to {rotors}), e.g. 2,5"
        )));
    }
    let mut mask = 0u32;
    for p in text.split(',').map(str::trim) {
        if p.is_empty() {
            return Err(AllocateError::Usage(format!(
                "--failed: found an empty item in {text:?}, expected 1-based rotor numbers separated by commas (1 to {rotors})"
            )));
        }
        let i: usize = p.parse().map_err(|_| {
            AllocateError::Usage(format!(
                "--failed: {p:?} is not a rotor number (expected 1 to {rotors})"
            ))
        })?;
        if i == 0 || i > rotors {
            return Err(AllocateError::Usage(format!(
                "--failed: rotor {i} does not exist, expected 1 to {rotors}"
            )));
        }
        if mask & (1 << (i - 1)) != 0 {
            return Err(AllocateError::Usage(format!(
                "--failed: rotor {i} is listed twice in {text:?}, expected each failed rotor once"
            )));
        }
        mask |= 1 << (i - 1);
    }
    if mask.count_ones() as usize == rotors {
        return Err(AllocateError::Usage(
            "--failed: every rotor is failed; nothing can be allocated".into(),
        ));
    }
    Ok(mask)
}

#[derive(Serialize)]
struct Json<'a> {
    name: &'a str,
    wrench: [f64; 6],
    failed: Vec<usize>,
    #[serde(rename = "B")]
    b: Vec<Vec<f64>>,
    output_weights: [f64; 6],
    input_weights: &'a [f64],
    u_pref: &'a [f64],
    lo: &'a [f64],
    hi: &'a [f64],
    u: &'a [f64],
    rotor_speed: &'a [f64],
    achieved: [f64; 6],
    unallocated: [f64; 6],
    active: Vec<&'static str>,
    status: String,
    iterations: u32,
    iteration_bound: u32,
    objective: f64,
    reference_u: &'a [f64],
    reference_achieved: [f64; 6],
    reference_active: &'a [ActiveBound],
    reference_objective: f64,
    dropped_axes: Vec<String>,
}

/// Runs both solvers and renders the result.
pub fn run(
    spec: &LoadedSpec,
    wrench: [f64; 6],
    failed_mask: u32,
    json: bool,
) -> Result<String, AllocateError> {
    let problem = AllocationProblem::new(
        &spec.airframe,
        AllocationSettings::from_spec(&spec.airframe),
    );
    check_wrench_scale(&problem, &wrench)?;
    let tables = EmbeddedTables::new(&problem)
        .map_err(|e| AllocateError::Internal(format!("allocator tables: {e}")))?;
    let solver = EmbeddedAllocator::new(&tables)
        .ok_or_else(|| AllocateError::Internal("rotor count outside 1..=32".into()))?;
    let (lo, hi) = problem.failed_bounds(failed_mask);
    let mut warm = WarmStart::default();
    let e: EmbeddedSolution = solver.solve(&wrench, &lo, &hi, &mut warm);
    let r: ReferenceSolution = reference::solve(&problem, &wrench, &lo, &hi)
        .map_err(|err| AllocateError::Internal(format!("clarabel reference failed: {err}")))?;
    let objective = problem.objective(&e.u, &wrench);
    let failed: Vec<usize> = (0..problem.rotor_count())
        .filter(|i| failed_mask & (1 << i) != 0)
        .map(|i| i + 1)
        .collect();
    if json {
        let doc = Json {
            name: &spec.airframe.name,
            wrench,
            failed,
            b: (0..6)
                .map(|k| problem.b.row(k).iter().copied().collect())
                .collect(),
            output_weights: problem.output_weights,
            input_weights: &problem.input_weights,
            u_pref: &problem.u_pref,
            lo: &lo,
            hi: &hi,
            u: &e.u,
            rotor_speed: &e.rotor_speed,
            achieved: e.achieved,
            unallocated: e.unallocated,
            active: e
                .active
                .iter()
                .map(|s| rotorgen_runtime::allocation::BoundState::name(*s))
                .collect(),
            status: format!("{:?}", e.status),
            iterations: e.iterations,
            iteration_bound: tables.max_iterations,
            objective,
            reference_u: &r.u,
            reference_achieved: r.achieved,
            reference_active: &r.active,
            reference_objective: r.objective,
            dropped_axes: problem.dropped.iter().map(|d| d.describe()).collect(),
        };
        return serde_json::to_string_pretty(&doc)
            .map_err(|err| AllocateError::Internal(err.to_string()));
    }
    let mut out = String::new();
    let w = &mut out;
    let _ = writeln!(
        w,
        "rotorgen allocate: {} ({})",
        spec.airframe.name,
        spec.path.display()
    );
    let _ = writeln!(w, "  demand   {}", fmt6(&wrench));
    let _ = writeln!(w, "  achieved {}", fmt6(&e.achieved));
    let _ = writeln!(w, "  left     {}", fmt6(&e.unallocated));
    let _ = writeln!(
        w,
        "  status {:?} after {} iteration(s) (bound {}), objective {:.6e} (clarabel {:.6e})",
        e.status, e.iterations, tables.max_iterations, objective, r.objective
    );
    if !failed.is_empty() {
        let _ = writeln!(w, "  failed rotors: {failed:?}");
    }
    let _ = writeln!(
        w,
        "\n  {:>5}  {:>10}  {:>14}  {:>7}  {:>14}  {:>7}",
        "rotor", "w (rad/s)", "u (rad^2/s^2)", "bound", "clarabel u", "bound"
    );
    for i in 0..problem.rotor_count() {
        let _ = writeln!(
            w,
            "  {:>5}  {:>10.2}  {:>14.1}  {:>7}  {:>14.1}  {:>7}",
            i + 1,
            e.rotor_speed[i],
            e.u[i],
            rotorgen_runtime::allocation::BoundState::name(e.active[i]),
            r.u[i],
            format!("{:?}", r.active[i]).to_lowercase()
        );
    }
    for d in &problem.dropped {
        let _ = writeln!(w, "  not allocated: {}", d.describe());
    }
    Ok(out)
}

fn fmt6(v: &[f64; 6]) -> String {
    v.iter()
        .zip(WRENCH_AXES)
        .map(|(x, n)| format!("{n} {x:+.4}"))
        .collect::<Vec<_>>()
        .join("  ")
}
