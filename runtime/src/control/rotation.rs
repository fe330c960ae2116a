//! The little 3-D algebra the loops need, on plain arrays (no heap, no indexing that could
//! panic): vectors `[f32; 3]` and row-major rotation matrices `[[f32; 3]; 3]` whose columns are
//! the body axes seen in the world frame (`v_world = R v_body`).

use crate::math::sqrt;

/// A 3-vector.
pub type Vec3 = [f32; 3];
/// A row-major 3x3 matrix.
pub type Mat3 = [[f32; 3]; 3];

/// The identity rotation.
pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// `a . b`.
pub fn dot(a: &Vec3, b: &Vec3) -> f32 {
    let ([ax, ay, az], [bx, by, bz]) = (*a, *b);
    ax * bx + ay * by + az * bz
}

/// `a x b`.
pub fn cross(a: &Vec3, b: &Vec3) -> Vec3 {
    let ([ax, ay, az], [bx, by, bz]) = (*a, *b);
    [ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx]
}

/// `s a`.
pub fn scale(a: &Vec3, s: f32) -> Vec3 {
    let [x, y, z] = *a;
    [s * x, s * y, s * z]
}

/// `a + b`.
pub fn add(a: &Vec3, b: &Vec3) -> Vec3 {
    let ([ax, ay, az], [bx, by, bz]) = (*a, *b);
    [ax + bx, ay + by, az + bz]
}

/// `a - b`.
pub fn sub(a: &Vec3, b: &Vec3) -> Vec3 {
    let ([ax, ay, az], [bx, by, bz]) = (*a, *b);
    [ax - bx, ay - by, az - bz]
}

/// `|a|`.
pub fn norm(a: &Vec3) -> f32 {
    sqrt(dot(a, a))
}

/// `M v`.
pub fn mul_vec(m: &Mat3, v: &Vec3) -> Vec3 {
    let [r0, r1, r2] = m;
    [dot(r0, v), dot(r1, v), dot(r2, v)]
}

/// `M^T v`.
pub fn mul_transpose_vec(m: &Mat3, v: &Vec3) -> Vec3 {
    let [[a, b, c], [d, e, f], [g, h, i]] = *m;
    let [x, y, z] = *v;
    [
        a * x + d * y + g * z,
        b * x + e * y + h * z,
        c * x + f * y + i * z,
    ]
}

/// `A B`.
pub fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let bt = transpose(b);
    let [r0, r1, r2] = a;
    let [c0, c1, c2] = &bt;
    [
        [dot(r0, c0), dot(r0, c1), dot(r0, c2)],
        [dot(r1, c0), dot(r1, c1), dot(r1, c2)],
        [dot(r2, c0), dot(r2, c1), dot(r2, c2)],
    ]
}

/// `M^T`.
pub fn transpose(m: &Mat3) -> Mat3 {
    let [[a, b, c], [d, e, f], [g, h, i]] = *m;
    [[a, d, g], [b, e, h], [c, f, i]]
}

/// Column `k` (0, 1, 2: body x, y, z in the world frame); the z column for other `k`.
pub fn column(m: &Mat3, k: usize) -> Vec3 {
    let [[a, b, c], [d, e, f], [g, h, i]] = *m;
    match k {
        0 => [a, d, g],
        1 => [b, e, h],
        _ => [c, f, i],
    }
}

/// The matrix with columns `x`, `y`, `z`.
pub fn from_columns(x: &Vec3, y: &Vec3, z: &Vec3) -> Mat3 {
    let ([a, d, g], [b, e, h], [c, f, i]) = (*x, *y, *z);
    [[a, b, c], [d, e, f], [g, h, i]]
}

/// Body-to-world matrix of Z-Y-X Euler angles `[roll, pitch, yaw]` (rad): `R = Rz(yaw)
/// Ry(pitch) Rx(roll)`, the inverse of the angles `attitude::euler` reads off.
pub fn from_euler(angles: &Vec3) -> Mat3 {
    let [roll, pitch, yaw] = *angles;
    let (sr, cr) = crate::math::sin_cos(roll);
    let (sp, cp) = crate::math::sin_cos(pitch);
    let (sy, cy) = crate::math::sin_cos(yaw);
    [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
}

/// Rotation matrix of a quaternion `[w, x, y, z]`, normalised first; `None` when its norm is
/// not a usable finite positive number.
pub fn from_quaternion(q: &[f32; 4]) -> Option<Mat3> {
    let [w, x, y, z] = *q;
    let n2 = w * w + x * x + y * y + z * z;
    if !(n2.is_finite() && n2 > 1.0e-6) {
        return None;
    }
    let s = 2.0 / n2;
    let (xx, yy, zz) = (x * x * s, y * y * s, z * z * s);
    let (xy, xz, yz) = (x * y * s, x * z * s, y * z * s);
    let (wx, wy, wz) = (w * x * s, w * y * s, w * z * s);
    Some([
        [1.0 - yy - zz, xy - wz, xz + wy],
        [xy + wz, 1.0 - xx - zz, yz - wx],
        [xz - wy, yz + wx, 1.0 - xx - yy],
    ])
}

/// `vee((A - A^T) / 2)`: the axial vector of a matrix's skew part.
pub fn skew_vee(m: &Mat3) -> Vec3 {
    let [[_, b, c], [d, _, f], [g, h, _]] = *m;
    [0.5 * (h - f), 0.5 * (c - g), 0.5 * (d - b)]
}

/// The shortest rotation taking unit vector `from` onto unit vector `to` (Rodrigues' formula,
/// no trigonometry). Antiparallel vectors get the half turn about `fallback_axis` (a unit
/// vector perpendicular to `from`).
pub fn shortest_arc(from: &Vec3, to: &Vec3, fallback_axis: &Vec3) -> Mat3 {
    let c = dot(from, to);
    if 1.0 + c < 1.0e-6 {
        let [x, y, z] = *fallback_axis;
        return [
            [2.0 * x * x - 1.0, 2.0 * x * y, 2.0 * x * z],
            [2.0 * y * x, 2.0 * y * y - 1.0, 2.0 * y * z],
            [2.0 * z * x, 2.0 * z * y, 2.0 * z * z - 1.0],
        ];
    }
    let [kx, ky, kz] = cross(from, to);
    let f = 1.0 / (1.0 + c);
    // I + [k]x + [k]x^2 / (1 + c)
    [
        [
            1.0 - f * (ky * ky + kz * kz),
            -kz + f * kx * ky,
            ky + f * kx * kz,
        ],
        [
            kz + f * kx * ky,
            1.0 - f * (kx * kx + kz * kz),
            -kx + f * ky * kz,
        ],
        [
            -ky + f * kx * kz,
            kx + f * ky * kz,
            1.0 - f * (kx * kx + ky * ky),
        ],
    ]
}

/// Every element finite.
pub fn all_finite(values: &[f32]) -> bool {
    values.iter().all(|v| v.is_finite())
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    fn close(a: &Mat3, b: &Mat3, tol: f32) -> bool {
        a.iter()
            .flatten()
            .zip(b.iter().flatten())
            .all(|(x, y)| (x - y).abs() <= tol)
    }

    #[test]
    fn quaternion_of_a_yaw_turn_maps_north_to_east() {
        let h = core::f32::consts::FRAC_1_SQRT_2;
        let r = from_quaternion(&[h, 0.0, 0.0, h]).unwrap_or(IDENTITY);
        let east = mul_vec(&r, &[1.0, 0.0, 0.0]);
        assert!((east[1] - 1.0).abs() < 1e-6 && east[0].abs() < 1e-6);
        assert!(from_quaternion(&[0.0; 4]).is_none());
        assert!(from_quaternion(&[f32::NAN, 0.0, 0.0, 1.0]).is_none());
    }

    #[test]
    fn shortest_arc_rotates_onto_the_target_and_is_a_rotation() {
        let from = [0.0, 0.0, 1.0];
        let to = [0.6, 0.0, 0.8];
        let r = shortest_arc(&from, &to, &[1.0, 0.0, 0.0]);
        let got = mul_vec(&r, &from);
        assert!(got.iter().zip(&to).all(|(a, b)| (a - b).abs() < 1e-6));
        assert!(close(&mul(&r, &transpose(&r)), &IDENTITY, 1e-6));
        // Antiparallel: a half turn about the fallback axis.
        let flip = shortest_arc(&from, &[0.0, 0.0, -1.0], &[1.0, 0.0, 0.0]);
        assert!((mul_vec(&flip, &from)[2] + 1.0).abs() < 1e-6);
    }
}
