//! The drag the spec models (`body.drag` and `[aero]`), as an acceleration the thrust must
//! make up: the rotor-drag compensation of Faessler, Franchi and Scaramuzza (2018). The position
//! loop cancels the drag its reference velocity will produce, and the velocity observer's model
//! explains the drag of the measured velocity, so the observer estimates only what the model
//! does not know (wind, coefficient errors) and nothing is counted twice.
//!
//! In the body frame the drag acceleration of a body moving at `v` through still air is
//! `-(L v + q |v| v)` (component-wise for the quadratic part): `L` the linear drag per unit
//! mass at hover (rotor drag, induced inflow and body drag at the hover rotor speeds), `q` the
//! parasitic drag per unit mass.
//!
//! ```
//! use rotorgen_runtime::control::drag::DragModel;
//! let drag = DragModel {
//!     linear: [[0.3, 0.0, 0.0], [0.0, 0.3, 0.0], [0.0, 0.0, 0.1]],
//!     quadratic: [0.02; 3],
//! };
//! let level = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
//! // 2 m/s north, level: 0.3 * 2 + 0.02 * 4 = 0.68 m/s^2 against the motion.
//! let a = drag.acceleration(&level, &[2.0, 0.0, 0.0]);
//! assert!((a[0] + 0.68).abs() < 1e-6 && a[1] == 0.0 && a[2] == 0.0);
//! ```

use super::rotation::{Mat3, Vec3, all_finite, column, dot, mul_transpose_vec, mul_vec};

/// The modelled drag, per unit mass, body FRD.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragModel {
    /// Linear drag per unit mass at hover, 1/s: the body acceleration is `-linear v_body`.
    pub linear: Mat3,
    /// Quadratic (parasitic) drag per unit mass along body x, y, z, 1/m.
    pub quadratic: Vec3,
}

impl DragModel {
    /// No modelled drag (a spec without `body.drag` or `[aero]`).
    pub const NONE: DragModel = DragModel {
        linear: [[0.0; 3]; 3],
        quadratic: [0.0; 3],
    };

    /// Whether this model has any drag.
    pub fn is_none(&self) -> bool {
        *self == Self::NONE
    }

    /// The drag's acceleration, world NED, m/s^2, of a body at attitude `r` (body to world)
    /// moving at `velocity` (world, m/s, relative to the air). Zero for non-finite input or
    /// a result that overflows. (The cascade calls [`DragModel::accelerations`] once per
    /// period; this evaluates the one velocity twice, which costs nothing on that path.)
    pub fn acceleration(&self, r: &Mat3, velocity: &Vec3) -> Vec3 {
        self.accelerations(r, velocity, velocity).0
    }

    /// [`DragModel::acceleration`] at two velocities with the same attitude (the measured and
    /// the reference, once per period), the model's form read once.
    pub fn accelerations(&self, r: &Mat3, a: &Vec3, b: &Vec3) -> (Vec3, Vec3) {
        let [[l00, l01, l02], [l10, l11, l12], [l20, l21, l22]] = self.linear;
        let symmetric = l01 == 0.0
            && l02 == 0.0
            && l10 == 0.0
            && l12 == 0.0
            && l20 == 0.0
            && l21 == 0.0
            && l00 == l11
            && self.quadratic == [0.0; 3];
        let finite = |x: Vec3| if all_finite(&x) { x } else { [0.0; 3] };
        if !symmetric {
            return (
                finite(self.through_body(r, a)),
                finite(self.through_body(r, b)),
            );
        }
        if l00 == 0.0 && l22 == 0.0 {
            return ([0.0; 3], [0.0; 3]);
        }
        // `L = a I + (c - a) e3 e3^T` (a frame symmetric about body z, no quadratic part):
        // `R L R^T v = a v + (c - a) (r3 . v) r3`, with no change of frame.
        let r3 = column(r, 2);
        let about_z = |v: &Vec3| {
            let k = (l22 - l00) * dot(&r3, v);
            let [v0, v1, v2] = *v;
            let [z0, z1, z2] = r3;
            finite([
                -(l00 * v0 + k * z0),
                -(l00 * v1 + k * z1),
                -(l00 * v2 + k * z2),
            ])
        };
        (about_z(a), about_z(b))
    }

    /// [`DragModel::acceleration`] the general way: into the body frame and back.
    fn through_body(&self, r: &Mat3, velocity: &Vec3) -> Vec3 {
        let v = mul_transpose_vec(r, velocity);
        let linear = mul_vec(&self.linear, &v);
        let mut body = [0.0; 3];
        for (k, b) in body.iter_mut().enumerate() {
            let (vk, lk, qk) = (
                v.get(k).copied().unwrap_or(0.0),
                linear.get(k).copied().unwrap_or(0.0),
                self.quadratic.get(k).copied().unwrap_or(0.0),
            );
            *b = -(lk + qk * vk.abs() * vk);
        }
        mul_vec(r, &body)
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    const LEVEL: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

    #[test]
    fn drag_opposes_the_motion_in_the_body_frame() {
        let drag = DragModel {
            linear: [[0.4, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.0]],
            quadratic: [0.0; 3],
        };
        // Yawed 90 degrees: body x points east, so an eastward motion meets body x's drag.
        let yawed = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        let a = drag.acceleration(&yawed, &[0.0, 1.0, 0.0]);
        assert!((a[1] + 0.4).abs() < 1e-6 && a[0].abs() < 1e-6, "{a:?}");
        let a = drag.acceleration(&LEVEL, &[0.0, 1.0, 0.0]);
        assert!((a[1] + 0.2).abs() < 1e-6, "{a:?}");
        // Vertical motion, no vertical drag: none.
        assert_eq!(drag.acceleration(&LEVEL, &[0.0, 0.0, 3.0])[2], 0.0);
    }

    #[test]
    fn the_symmetric_shortcut_is_the_body_frame_formula() {
        // A frame symmetric about body z (the shortcut) against the general path, over
        // attitudes and velocities spread about the sphere.
        let drag = DragModel {
            linear: [[0.7, 0.0, 0.0], [0.0, 0.7, 0.0], [0.0, 0.0, 0.2]],
            quadratic: [0.0; 3],
        };
        for k in 0..50 {
            let t = k as f32 * 0.37;
            let (s, c) = crate::math::sin_cos(t);
            let q = [c, 0.3 * s, -0.5 * s, 0.8 * s];
            // `from_quaternion` normalises; a quaternion of norm about one always has a matrix.
            let r = super::super::rotation::from_quaternion(&q);
            assert!(r.is_some(), "{q:?}");
            let r = r.unwrap_or(LEVEL);
            let v = [3.0 * s, -2.0 * c, 1.0 + s];
            let (fast, general) = (drag.acceleration(&r, &v), drag.through_body(&r, &v));
            for i in 0..3 {
                assert!((fast[i] - general[i]).abs() < 1e-5, "{fast:?} {general:?}");
            }
        }
    }

    #[test]
    fn quadratic_drag_keeps_the_sign_of_the_motion() {
        let drag = DragModel {
            linear: [[0.0; 3]; 3],
            quadratic: [0.1; 3],
        };
        let a = drag.acceleration(&LEVEL, &[-2.0, 0.0, 1.0]);
        assert!(
            (a[0] - 0.4).abs() < 1e-6 && (a[2] + 0.1).abs() < 1e-6,
            "{a:?}"
        );
    }

    #[test]
    fn no_drag_and_hostile_input_give_zero() {
        assert_eq!(
            DragModel::NONE.acceleration(&LEVEL, &[5.0, 1.0, 0.0]),
            [0.0; 3]
        );
        let drag = DragModel {
            linear: [[0.3, 0.0, 0.0], [0.0, 0.3, 0.0], [0.0, 0.0, 0.1]],
            quadratic: [0.02; 3],
        };
        for bad in [f32::NAN, f32::INFINITY, f32::MAX] {
            assert_eq!(drag.acceleration(&LEVEL, &[bad, 0.0, 0.0]), [0.0; 3]);
        }
    }
}
