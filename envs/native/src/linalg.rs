//! Small dense linear algebra for the operational-space controller: row-major `n x n` (n <= 8)
//! and `r x c` matrices in plain slices. The controller's matrices are tiny (6-7 joints), so
//! straightforward loops in a fixed order are both fast and reproducible.

/// `out = a (r x k) * b (k x c)`.
pub fn matmul(a: &[f64], b: &[f64], r: usize, k: usize, c: usize, out: &mut [f64]) {
    for i in 0..r {
        for j in 0..c {
            let mut s = 0.0;
            for l in 0..k {
                s += a[i * k + l] * b[l * c + j];
            }
            out[i * c + j] = s;
        }
    }
}

/// `out = a (r x k) * b^T` where `b` is `c x k`.
pub fn matmul_bt(a: &[f64], b: &[f64], r: usize, k: usize, c: usize, out: &mut [f64]) {
    for i in 0..r {
        for j in 0..c {
            let mut s = 0.0;
            for l in 0..k {
                s += a[i * k + l] * b[j * k + l];
            }
            out[i * c + j] = s;
        }
    }
}

/// `out = a (r x c) * x (c)`.
pub fn matvec(a: &[f64], x: &[f64], r: usize, c: usize, out: &mut [f64]) {
    for i in 0..r {
        let mut s = 0.0;
        for j in 0..c {
            s += a[i * c + j] * x[j];
        }
        out[i] = s;
    }
}

/// `out = a^T x` where `a` is `r x c` (so `out` has `c` entries).
pub fn matvec_t(a: &[f64], x: &[f64], r: usize, c: usize, out: &mut [f64]) {
    for j in 0..c {
        let mut s = 0.0;
        for i in 0..r {
            s += a[i * c + j] * x[i];
        }
        out[j] = s;
    }
}

/// Inverse of a square matrix by LU decomposition with partial pivoting (what LAPACK's getrf /
/// getri, behind `np.linalg.inv`, computes). `work` needs `n * n` entries. Returns false for a
/// singular matrix (an exactly zero pivot), like LAPACK's `info > 0`.
pub fn inverse(a: &[f64], n: usize, out: &mut [f64], work: &mut [f64]) -> bool {
    let lu = &mut work[..n * n];
    lu.copy_from_slice(&a[..n * n]);
    let mut piv = [0usize; 8];
    for (i, p) in piv.iter_mut().enumerate().take(n) {
        *p = i;
    }
    for k in 0..n {
        let mut p = k;
        let mut best = lu[k * n + k].abs();
        for i in k + 1..n {
            let v = lu[i * n + k].abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        if best == 0.0 {
            return false;
        }
        if p != k {
            for j in 0..n {
                lu.swap(k * n + j, p * n + j);
            }
            piv.swap(k, p);
        }
        let d = lu[k * n + k];
        for i in k + 1..n {
            let f = lu[i * n + k] / d;
            lu[i * n + k] = f;
            for j in k + 1..n {
                lu[i * n + j] -= f * lu[k * n + j];
            }
        }
    }
    // Solve L U X = P I, column by column.
    for col in 0..n {
        let mut x = [0.0f64; 8];
        for i in 0..n {
            let mut s = if piv[i] == col { 1.0 } else { 0.0 };
            for j in 0..i {
                s -= lu[i * n + j] * x[j];
            }
            x[i] = s;
        }
        for i in (0..n).rev() {
            let mut s = x[i];
            for j in i + 1..n {
                s -= lu[i * n + j] * x[j];
            }
            x[i] = s / lu[i * n + i];
        }
        for i in 0..n {
            out[i * n + col] = x[i];
        }
    }
    true
}

/// Eigen-decomposition of a symmetric matrix by cyclic Jacobi rotations: `vals` (n) and the
/// eigenvectors as the columns of `vecs` (n x n). Accurate to a few ulps for the tiny, well-scaled
/// matrices of the controller.
pub fn sym_eigen(a: &[f64], n: usize, vals: &mut [f64], vecs: &mut [f64]) {
    let mut m = [0.0f64; 64];
    m[..n * n].copy_from_slice(&a[..n * n]);
    for i in 0..n {
        for j in 0..n {
            vecs[i * n + j] = if i == j { 1.0 } else { 0.0 };
        }
    }
    for _sweep in 0..100 {
        let mut off = 0.0;
        let mut diag = 0.0;
        for i in 0..n {
            diag += m[i * n + i] * m[i * n + i];
            for j in 0..n {
                if i != j {
                    off += m[i * n + j] * m[i * n + j];
                }
            }
        }
        if off <= 1e-32 * diag || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = m[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let app = m[p * n + p];
                let aqq = m[q * n + q];
                let theta = (aqq - app) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let mkp = m[k * n + p];
                    let mkq = m[k * n + q];
                    m[k * n + p] = c * mkp - s * mkq;
                    m[k * n + q] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let mpk = m[p * n + k];
                    let mqk = m[q * n + k];
                    m[p * n + k] = c * mpk - s * mqk;
                    m[q * n + k] = s * mpk + c * mqk;
                }
                for k in 0..n {
                    let vkp = vecs[k * n + p];
                    let vkq = vecs[k * n + q];
                    vecs[k * n + p] = c * vkp - s * vkq;
                    vecs[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    for i in 0..n {
        vals[i] = m[i * n + i];
    }
}

/// Inverse of a symmetric positive definite matrix by Cholesky factorisation, when its pivots
/// show it well conditioned (every squared pivot above `1e-10` of the largest diagonal entry);
/// `None` otherwise. There the pseudo-inverse equals the inverse.
pub fn inverse_spd(a: &[f64], n: usize, out: &mut [f64]) -> Option<()> {
    let mut l = [0.0f64; 64];
    let dmax = (0..n).fold(0.0f64, |m, i| m.max(a[i * n + i].abs()));
    if !(dmax > 0.0 && dmax.is_finite()) {
        return None;
    }
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= l[j * n + k] * l[j * n + k];
        }
        // NaN fails this test too.
        if d.partial_cmp(&(1e-10 * dmax)) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let d = d.sqrt();
        l[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = s / d;
        }
    }
    // inv(L) by forward substitution, then inv(A) = inv(L)^T inv(L).
    let mut li = [0.0f64; 64];
    for c in 0..n {
        for i in c..n {
            let mut s = if i == c { 1.0 } else { 0.0 };
            for k in c..i {
                s -= l[i * n + k] * li[k * n + c];
            }
            li[i * n + c] = s / l[i * n + i];
        }
    }
    for i in 0..n {
        for j in 0..=i {
            let mut s = 0.0;
            for k in i..n {
                s += li[k * n + i] * li[k * n + j];
            }
            out[i * n + j] = s;
            out[j * n + i] = s;
        }
    }
    Some(())
}

/// Moore-Penrose pseudo-inverse of a symmetric positive semi-definite matrix with the cut-off of
/// `np.linalg.pinv` (singular values at most `1e-15 * max` are dropped): the Cholesky inverse
/// when the matrix is well conditioned (then both are the inverse), else from its
/// eigen-decomposition (for such a matrix the singular values are the absolute eigenvalues and
/// the singular vectors its eigenvectors).
pub fn pinv_sym(a: &[f64], n: usize, out: &mut [f64]) {
    if inverse_spd(a, n, out).is_some() {
        return;
    }
    pinv_sym_eigen(a, n, out);
}

/// [`pinv_sym`] through the eigen-decomposition alone.
pub fn pinv_sym_eigen(a: &[f64], n: usize, out: &mut [f64]) {
    let mut vals = [0.0f64; 8];
    let mut vecs = [0.0f64; 64];
    sym_eigen(a, n, &mut vals, &mut vecs);
    let smax = vals[..n].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let cutoff = 1e-15 * smax;
    let mut inv = [0.0f64; 8];
    for i in 0..n {
        inv[i] = if vals[i].abs() > cutoff {
            1.0 / vals[i]
        } else {
            0.0
        };
    }
    for i in 0..n {
        for j in 0..n {
            let mut s = 0.0;
            for k in 0..n {
                s += vecs[i * n + k] * inv[k] * vecs[j * n + k];
            }
            out[i * n + j] = s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
    }

    #[test]
    fn inverse_of_a_hand_inverted_matrix() {
        // [[4, 7], [2, 6]]^-1 = 1/10 [[6, -7], [-2, 4]]
        let a = [4.0, 7.0, 2.0, 6.0];
        let mut out = [0.0; 4];
        let mut work = [0.0; 4];
        assert!(inverse(&a, 2, &mut out, &mut work));
        assert!(close(&out, &[0.6, -0.7, -0.2, 0.4], 1e-15));
    }

    #[test]
    fn inverse_needs_pivoting_and_refuses_singular() {
        let a = [0.0, 1.0, 1.0, 0.0];
        let mut out = [0.0; 4];
        let mut work = [0.0; 4];
        assert!(inverse(&a, 2, &mut out, &mut work));
        assert!(close(&out, &a, 0.0));
        assert!(!inverse(&[1.0, 2.0, 2.0, 4.0], 2, &mut out, &mut work));
    }

    #[test]
    fn inverse_times_matrix_is_identity() {
        let n = 7;
        let mut a = [0.0; 49];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = 1.0 / ((i + j + 1) as f64) + if i == j { 1.0 } else { 0.0 };
            }
        }
        let mut inv = [0.0; 49];
        let mut work = [0.0; 49];
        assert!(inverse(&a, n, &mut inv, &mut work));
        let mut prod = [0.0; 49];
        matmul(&a, &inv, n, n, n, &mut prod);
        for i in 0..n {
            for j in 0..n {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((prod[i * n + j] - want).abs() < 1e-13);
            }
        }
    }

    #[test]
    fn pinv_of_diagonal_and_rank_deficient() {
        let a = [2.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 0.0];
        let mut out = [0.0; 9];
        pinv_sym(&a, 3, &mut out);
        assert!(close(
            &out,
            &[0.5, 0.0, 0.0, 0.0, 0.25, 0.0, 0.0, 0.0, 0.0],
            1e-15
        ));
        // rank one: v v^T with v = (1, 1)/sqrt(2) scaled by 2 -> pinv = v v^T / 2
        let b = [1.0, 1.0, 1.0, 1.0];
        let mut pb = [0.0; 4];
        pinv_sym(&b, 2, &mut pb);
        assert!(close(&pb, &[0.25, 0.25, 0.25, 0.25], 1e-15));
    }

    #[test]
    fn cholesky_and_eigen_paths_agree_and_singular_falls_back() {
        let a = [4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0];
        let mut c = [0.0; 9];
        let mut e = [0.0; 9];
        assert!(inverse_spd(&a, 3, &mut c).is_some());
        pinv_sym_eigen(&a, 3, &mut e);
        assert!(close(&c, &e, 1e-15));
        // rank one: Cholesky refuses, the pseudo-inverse is v v^T / 4 (see above)
        let b = [1.0, 1.0, 1.0, 1.0];
        let mut out = [0.0; 4];
        assert!(inverse_spd(&b, 2, &mut out).is_none());
        pinv_sym(&b, 2, &mut out);
        assert!(close(&out, &[0.25, 0.25, 0.25, 0.25], 1e-15));
    }

    #[test]
    fn pinv_of_spd_is_inverse() {
        let a = [4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0];
        let mut p = [0.0; 9];
        pinv_sym(&a, 3, &mut p);
        let mut i1 = [0.0; 9];
        let mut w = [0.0; 9];
        assert!(inverse(&a, 3, &mut i1, &mut w));
        assert!(close(&p, &i1, 1e-15));
    }
}
