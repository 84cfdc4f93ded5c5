//! robosuite's rotation helpers with robosuite's own arithmetic. Under numba (robosuite's
//! default, `macros.ENABLE_NUMBA`), `transform_utils.quat2mat` works in float32: the quaternion is
//! cast to f32, its squared norm is numpy/OpenBLAS `sdot` (f32 products summed in f64, rounded
//! to f32), it is rescaled in f64 and rounded back to f32, the outer product is f32, the diagonal
//! entries are `1.0 - a - b` in f64 and the off-diagonal ones `a +- b` in f32. The goal
//! orientation of OSC_POSE goes through it, so the native step reproduces it exactly
//! (`envs/tests/test_native_control.py` checks the torques against robosuite itself).

/// `transform_utils.axisangle2quat`: (x, y, z, w). `math.isclose(angle, 0.0)` with its default
/// tolerances is true only for an angle of exactly zero.
pub fn axisangle2quat(v: [f64; 3]) -> [f64; 4] {
    let angle = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if angle == 0.0 {
        return [0.0, 0.0, 0.0, 1.0];
    }
    let axis = [v[0] / angle, v[1] / angle, v[2] / angle];
    let s = (angle / 2.0).sin();
    [axis[0] * s, axis[1] * s, axis[2] * s, (angle / 2.0).cos()]
}

/// `transform_utils.quat2mat` for an (x, y, z, w) quaternion; row-major 3x3.
pub fn quat2mat(q: [f64; 4]) -> [f64; 9] {
    let q32 = [q[3] as f32, q[0] as f32, q[1] as f32, q[2] as f32];
    let mut sum = 0.0f64;
    for x in q32 {
        sum += (x * x) as f64;
    }
    let n = sum as f32;
    if (n as f64) < 4.0 * f64::EPSILON {
        return [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    }
    let scale = (2.0 / n as f64).sqrt();
    let mut qs = [0.0f32; 4];
    for i in 0..4 {
        qs[i] = (q32[i] as f64 * scale) as f32;
    }
    let o = |i: usize, j: usize| qs[i] * qs[j];
    let d = |a: f32, b: f32| 1.0 - a as f64 - b as f64;
    [
        d(o(2, 2), o(3, 3)),
        (o(1, 2) - o(3, 0)) as f64,
        (o(1, 3) + o(2, 0)) as f64,
        (o(1, 2) + o(3, 0)) as f64,
        d(o(1, 1), o(3, 3)),
        (o(2, 3) - o(1, 0)) as f64,
        (o(1, 3) - o(2, 0)) as f64,
        (o(2, 3) + o(1, 0)) as f64,
        d(o(1, 1), o(2, 2)),
    ]
}

/// `control_utils.orientation_error(desired, current)`: half the sum of the cross products of
/// the matching columns (row-major 3x3 inputs).
pub fn orientation_error(desired: &[f64; 9], current: &[f64; 9]) -> [f64; 3] {
    let col = |m: &[f64; 9], j: usize| [m[j], m[3 + j], m[6 + j]];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let c1 = cross(col(current, 0), col(desired, 0));
    let c2 = cross(col(current, 1), col(desired, 1));
    let c3 = cross(col(current, 2), col(desired, 2));
    [
        0.5 * (c1[0] + c2[0] + c3[0]),
        0.5 * (c1[1] + c2[1] + c3[1]),
        0.5 * (c1[2] + c2[2] + c3[2]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_rotation_is_identity() {
        assert_eq!(axisangle2quat([0.0; 3]), [0.0, 0.0, 0.0, 1.0]);
        let m = quat2mat([0.0, 0.0, 0.0, 1.0]);
        assert_eq!(m, [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn quarter_turn_about_z() {
        let q = axisangle2quat([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        let m = quat2mat(q);
        // Rz(90 deg) = [[0, -1, 0], [1, 0, 0], [0, 0, 1]], to float32 precision.
        let want = [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        for (a, b) in m.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{m:?}");
        }
    }

    #[test]
    fn orientation_error_of_small_rotation_is_its_axis_angle() {
        // current = I, desired = Rz(t): error ~ (0, 0, sin t) for the column-cross formula.
        let t: f64 = 0.1;
        let desired = [t.cos(), -t.sin(), 0.0, t.sin(), t.cos(), 0.0, 0.0, 0.0, 1.0];
        let ident = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let e = orientation_error(&desired, &ident);
        assert!((e[0]).abs() < 1e-15 && (e[1]).abs() < 1e-15);
        assert!((e[2] - t.sin()).abs() < 1e-15);
    }
}
