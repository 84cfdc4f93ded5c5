//! The mixture loss as Proposition 1's proof writes it, its Eq. (1) approximation, and the exact
//! constrained optimum.
//!
//! With A = 1 and L∞ = 0, the proof's loss is S(w) = Σ_k w_k^{1−β} / q_k (times N^{−β}). For
//! β ∈ (0, 1) each term w^{1−β} is concave, so S is concave on the simplex and its minimum over
//! any polytope (simplex ∩ coverage ∩ per-tier caps) lies at a vertex. [`exact_optimum`]
//! therefore enumerates the polytope's vertices and returns the best one: a global optimum, not a
//! local one (a projected-gradient method can stall in a non-optimal vertex of a concave problem).
use crate::errors::{BenchError, Result};
use crate::theory::closed_form::{check_beta, check_quality};

/// S(w) = Σ_k w_k^{1−β}/q_k (0^{1−β} = 0).
pub fn exact_loss(w: &[f64], q: &[f64], beta: f64) -> f64 {
    w.iter()
        .zip(q)
        .map(|(&wk, &qk)| {
            if wk > 0.0 {
                wk.powf(1.0 - beta) / qk
            } else {
                0.0
            }
        })
        .sum()
}

/// Eq. (1)'s leading factor (Σ_k w_k q_k)^{−β}.
pub fn eq1_loss(w: &[f64], q: &[f64], beta: f64) -> f64 {
    mean_quality(w, q).powf(-beta)
}

/// q̄(w) = Σ_k w_k q_k.
pub fn mean_quality(w: &[f64], q: &[f64]) -> f64 {
    w.iter().zip(q).map(|(a, b)| a * b).sum()
}

/// Constraints of the exact problem besides the simplex.
#[derive(Debug, Clone, Default)]
pub struct Constraints {
    /// Per-tier diversity D_k and the floor D_min for Σ w_k D_k ≥ D_min.
    pub coverage: Option<(Vec<f64>, f64)>,
    /// Per-tier upper bounds c_k on w_k (from the epoch caps; see mixture::exact_optimum).
    pub caps: Option<Vec<f64>>,
}

/// Largest K the vertex enumeration accepts (C(2K+1, K−1) subsets).
pub const MAX_EXACT_K: usize = 8;

/// Global minimiser of S(w) over {w ∈ simplex, constraints}, by vertex enumeration.
pub fn exact_optimum(q: &[f64], beta: f64, cons: &Constraints) -> Result<Vec<f64>> {
    check_quality("quality", q)?;
    check_beta(beta)?;
    let k = q.len();
    if k > MAX_EXACT_K {
        return Err(BenchError::invalid(
            "k",
            format!("{k} tiers; the exact optimum enumerates vertices for K <= {MAX_EXACT_K}"),
        ));
    }
    // Inequalities a·w <= b.
    let mut rows: Vec<(Vec<f64>, f64)> = Vec::new();
    for i in 0..k {
        let mut a = vec![0.0; k];
        a[i] = -1.0;
        rows.push((a, 0.0));
    }
    if let Some(caps) = &cons.caps {
        if caps.len() != k {
            return Err(BenchError::invalid(
                "caps",
                format!("{} caps for {k} tiers", caps.len()),
            ));
        }
        if caps.iter().any(|c| !c.is_finite() || *c < 0.0) {
            return Err(BenchError::invalid("caps", "caps must be finite and >= 0"));
        }
        let total: f64 = caps.iter().sum();
        if total < 1.0 - 1e-12 {
            return Err(BenchError::invalid(
                "max-epochs",
                format!("infeasible: the per-tier caps sum to {total:.6} < 1 (too few epochs allowed for the draws)"),
            ));
        }
        for (i, &c) in caps.iter().enumerate() {
            let mut a = vec![0.0; k];
            a[i] = 1.0;
            rows.push((a, c));
        }
    }
    if let Some((d, dmin)) = &cons.coverage {
        if d.len() != k {
            return Err(BenchError::invalid(
                "diversity",
                format!("{} entries for {k} tiers (K mismatch)", d.len()),
            ));
        }
        rows.push((d.iter().map(|v| -v).collect(), -dmin));
    }
    let m = rows.len();
    let tol = 1e-9;
    let mut best: Option<(f64, Vec<f64>)> = None;
    let mut subset: Vec<usize> = (0..k.saturating_sub(1)).collect();
    loop {
        // System: Σ w = 1 and the chosen rows at equality.
        let mut mat = vec![vec![1.0; k]];
        let mut rhs = vec![1.0];
        for &r in &subset {
            mat.push(rows[r].0.clone());
            rhs.push(rows[r].1);
        }
        if let Some(w) = solve(mat, rhs) {
            let feasible = rows
                .iter()
                .all(|(a, b)| a.iter().zip(&w).map(|(x, y)| x * y).sum::<f64>() <= b + tol);
            if feasible {
                let w: Vec<f64> = w.iter().map(|&v| if v > 0.0 { v } else { 0.0 }).collect();
                let s: f64 = w.iter().sum();
                let w: Vec<f64> = w.iter().map(|v| v / s).collect();
                let f = exact_loss(&w, q, beta);
                if best.as_ref().is_none_or(|(bf, _)| f < bf - 1e-15) {
                    best = Some((f, w));
                }
            }
        }
        if !next_subset(&mut subset, m) {
            break;
        }
    }
    match best {
        Some((_, w)) => Ok(w),
        None => Err(BenchError::invalid(
            "min-coverage",
            "infeasible: no mixture meets the coverage floor within the per-tier caps",
        )),
    }
}

/// Advances a sorted combination of size r over 0..m; false when exhausted.
fn next_subset(s: &mut [usize], m: usize) -> bool {
    let r = s.len();
    if r == 0 {
        return false;
    }
    let mut i = r;
    while i > 0 {
        i -= 1;
        if s[i] < m - r + i {
            s[i] += 1;
            for j in i + 1..r {
                s[j] = s[j - 1] + 1;
            }
            return true;
        }
    }
    false
}

/// Gaussian elimination with partial pivoting; None when (near) singular.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        let prow = a[col].clone();
        for r in col + 1..n {
            let f = a[r][col] / prow[col];
            if f != 0.0 {
                for (x, p) in a[r][col..].iter_mut().zip(&prow[col..]) {
                    *x -= f * p;
                }
                b[r] -= f * b[col];
            }
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|c| a[r][c] * x[c]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    Some(x)
}

/// Brute force over the simplex grid with step 1/steps (K = 3 only); for tests and `check`.
pub fn brute_force_k3(
    q: &[f64],
    beta: f64,
    cons: &Constraints,
    steps: usize,
) -> Option<(f64, Vec<f64>)> {
    let mut best: Option<(f64, Vec<f64>)> = None;
    for i in 0..=steps {
        for j in 0..=steps - i {
            let w = vec![
                i as f64 / steps as f64,
                j as f64 / steps as f64,
                (steps - i - j) as f64 / steps as f64,
            ];
            if let Some(caps) = &cons.caps {
                if w.iter().zip(caps).any(|(a, c)| *a > c + 1e-12) {
                    continue;
                }
            }
            if let Some((d, dmin)) = &cons.coverage {
                if w.iter().zip(d).map(|(a, b)| a * b).sum::<f64>() < dmin - 1e-12 {
                    continue;
                }
            }
            let f = exact_loss(&w, q, beta);
            if best.as_ref().is_none_or(|(bf, _)| f < *bf) {
                best = Some((f, w));
            }
        }
    }
    best
}

/// The α in the Eq. (6) family w ∝ q^α that minimises S(w), by a grid on [0, alpha_max] with
/// step 0.001; returns (α, S).
pub fn best_alpha_in_family(q: &[f64], beta: f64, alpha_max: f64) -> Result<(f64, f64)> {
    check_quality("quality", q)?;
    check_beta(beta)?;
    let n = (alpha_max / 1e-3).round() as usize;
    let mut best = (0.0, f64::INFINITY);
    for i in 0..=n {
        let a = i as f64 * 1e-3;
        let w = crate::theory::closed_form::power_weights(q, a)?;
        let s = exact_loss(&w, q, beta);
        if s < best.1 {
            best = (a, s);
        }
    }
    Ok(best)
}
