//! The `[aero]` section, and the `rotor_drag` a `[[rotor]]` table may give for itself.

use nalgebra::Vector3;
use toml::de::DeTable;

use super::super::aero::AeroSpec;
use super::super::bounds;
use super::walker::{Value, Walker, get};

pub(super) const AERO_FIELDS: &[&str] = &[
    "rotor_drag",
    "induced_inflow",
    "translational_lift",
    "parasitic_drag",
    "blade_flapping",
];

impl Walker {
    /// The `[aero]` table; `mass` (kg, when the body parsed) scales the parasitic-drag bound.
    pub(super) fn aero(&mut self, t: &DeTable<'_>, mass: Option<f64>) -> AeroSpec {
        self.known_keys(t, "aero", AERO_FIELDS);
        let mut number = |key: &str, bound: &bounds::Bound| {
            let v = get(t, key)?;
            self.bounded(&format!("aero.{key}"), v, bound)
        };
        let mut spec = AeroSpec {
            rotor_drag: number("rotor_drag", &bounds::ROTOR_DRAG).unwrap_or(0.0),
            induced_inflow: number("induced_inflow", &bounds::INDUCED_INFLOW).unwrap_or(0.0),
            translational_lift: number("translational_lift", &bounds::TRANSLATIONAL_LIFT)
                .unwrap_or(0.0),
            blade_flapping: number("blade_flapping", &bounds::BLADE_FLAPPING).unwrap_or(0.0),
            ..AeroSpec::NONE
        };
        if let Some(v) = get(t, "parasitic_drag") {
            spec.parasitic_drag = self.parasitic_drag(v, mass).unwrap_or_else(Vector3::zeros);
        }
        spec
    }

    fn parasitic_drag(&mut self, v: &Value<'_>, mass: Option<f64>) -> Option<Vector3<f64>> {
        let field = "aero.parasitic_drag";
        let d = self.vector3(field, v, "quadratic drag in N/(m/s)^2 along body x, y, z")?;
        if d.iter().any(|x| x.is_nan() || *x < 0.0) {
            self.error(
                field,
                v.span(),
                format!(
                    "found [{}, {}, {}], expected coefficients >= 0 (drag opposes motion)",
                    d.x, d.y, d.z
                ),
            );
            return None;
        }
        let mass = mass?;
        let per_mass = d.max() / mass;
        let bound = bounds::PARASITIC_DRAG_PER_MASS;
        if !bound.contains(per_mass) {
            self.error(
                field,
                v.span(),
                format!(
                    "found [{}, {}, {}] for a mass of {mass} kg ({per_mass:e} per kg), expected {}: at most {} N/(m/s)^2 on each axis",
                    d.x,
                    d.y,
                    d.z,
                    bound.expected(),
                    bound.max * mass
                ),
            );
            return None;
        }
        Some(d)
    }

    /// A `[[rotor]]` table's own `rotor_drag` (`path` is `rotor[i]`).
    pub(super) fn own_rotor_drag(&mut self, t: &DeTable<'_>, path: &str) -> Option<f64> {
        let v = get(t, "rotor_drag")?;
        self.bounded(&format!("{path}.rotor_drag"), v, &bounds::ROTOR_DRAG)
    }
}
