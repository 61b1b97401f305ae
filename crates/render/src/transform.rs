//! Helpers for model matrices (`m[row][column]`, column vectors: `p' = M p`).
//!
//! Compose with [`mul`]: `mul(a, b)` applies `b` first, then `a`.

/// A 4x4 matrix, `m[row][column]`, acting on column vectors.
pub type Mat4 = [[f32; 4]; 4];

/// The identity matrix.
pub fn identity() -> Mat4 {
    [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

/// Translation by `t` (model units).
pub fn translate(t: [f32; 3]) -> Mat4 {
    let mut m = identity();
    m[0][3] = t[0];
    m[1][3] = t[1];
    m[2][3] = t[2];
    m
}

/// Scaling by `s` along x, y and z.
pub fn scale(s: [f32; 3]) -> Mat4 {
    let mut m = identity();
    m[0][0] = s[0];
    m[1][1] = s[1];
    m[2][2] = s[2];
    m
}

/// Rotation about the x axis by `angle` radians (right-handed: y turns toward z).
pub fn rotate_x(angle: f32) -> Mat4 {
    let (s, c) = angle.sin_cos();
    let mut m = identity();
    m[1][1] = c;
    m[1][2] = -s;
    m[2][1] = s;
    m[2][2] = c;
    m
}

/// Rotation about the y axis by `angle` radians (right-handed: z turns toward x).
pub fn rotate_y(angle: f32) -> Mat4 {
    let (s, c) = angle.sin_cos();
    let mut m = identity();
    m[0][0] = c;
    m[0][2] = s;
    m[2][0] = -s;
    m[2][2] = c;
    m
}

/// Rotation about the z axis by `angle` radians (right-handed: x turns toward y).
pub fn rotate_z(angle: f32) -> Mat4 {
    let (s, c) = angle.sin_cos();
    let mut m = identity();
    m[0][0] = c;
    m[0][1] = -s;
    m[1][0] = s;
    m[1][1] = c;
    m
}

/// The product `a * b`: applies `b` first, then `a`.
pub fn mul(a: Mat4, b: Mat4) -> Mat4 {
    let mut r = [[0.0f32; 4]; 4];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

/// `M p` for the point `p` (w = 1), returning the homogeneous result.
pub(crate) fn apply4(m: &Mat4, p: [f32; 3]) -> [f32; 4] {
    let mut r = [0.0f32; 4];
    for (i, v) in r.iter_mut().enumerate() {
        *v = m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2] + m[i][3];
    }
    r
}

pub(crate) fn add3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub(crate) fn sub3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn dot3(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn cross3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `v / |v|`, or `None` if `v` is zero or not finite.
pub(crate) fn normalize3(v: [f32; 3]) -> Option<[f32; 3]> {
    let l = dot3(v, v).sqrt();
    if l.is_finite() && l > 0.0 {
        Some([v[0] / l, v[1] / l, v[2] / l])
    } else {
        None
    }
}

/// The cofactor matrix of the upper-left 3x3 block (= det * inverse transpose), rows.
pub(crate) fn cofactor3(m: &Mat4) -> ([[f32; 3]; 3], f32) {
    let r0 = [m[0][0], m[0][1], m[0][2]];
    let r1 = [m[1][0], m[1][1], m[1][2]];
    let r2 = [m[2][0], m[2][1], m[2][2]];
    let c0 = cross3(r1, r2);
    let c1 = cross3(r2, r0);
    let c2 = cross3(r0, r1);
    let det = dot3(r0, c0);
    ([c0, c1, c2], det)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotate_y_turns_z_toward_x() {
        let p = apply4(&rotate_y(std::f32::consts::FRAC_PI_2), [0.0, 0.0, 1.0]);
        assert!((p[0] - 1.0).abs() < 1e-6 && p[2].abs() < 1e-6);
    }

    #[test]
    fn mul_applies_right_first() {
        let m = mul(translate([1.0, 0.0, 0.0]), scale([2.0, 2.0, 2.0]));
        let p = apply4(&m, [1.0, 1.0, 1.0]);
        assert_eq!(p, [3.0, 2.0, 2.0, 1.0]);
    }

    #[test]
    fn cofactor_is_det_times_inverse_transpose() {
        let m = mul(rotate_x(0.3), scale([2.0, 3.0, 4.0]));
        let (c, det) = cofactor3(&m);
        assert!((det - 24.0).abs() < 1e-4);
        // c^T m = det * I
        for i in 0..3 {
            for j in 0..3 {
                let v: f32 = (0..3).map(|k| c[k][i] * m[k][j]).sum();
                let e = if i == j { det } else { 0.0 };
                assert!((v - e).abs() < 1e-4, "{i} {j} {v}");
            }
        }
    }
}
