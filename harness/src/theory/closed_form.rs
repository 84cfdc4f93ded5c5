//! The paper's closed forms: Eq. (3) α*, Eq. (6) w ∝ q^α, Eq. (2) w ∝ (q + μD)^α with the
//! coverage multiplier μ found numerically, and the Eq. (7) exponentiated-gradient step.
use crate::errors::{BenchError, Result};

/// Checks a quality vector: non-empty, every entry finite and > 0.
pub fn check_quality(name: &str, q: &[f64]) -> Result<()> {
    if q.is_empty() {
        return Err(BenchError::invalid(
            name,
            "empty (need at least one quality)",
        ));
    }
    for (i, &v) in q.iter().enumerate() {
        if !v.is_finite() || v <= 0.0 {
            return Err(BenchError::invalid(
                name,
                format!("entry {} is {v}; qualities must be finite and > 0", i + 1),
            ));
        }
    }
    Ok(())
}

/// Checks β ∈ (0, 1), the range Assumption 1 states.
pub fn check_beta(beta: f64) -> Result<()> {
    if !beta.is_finite() || beta <= 0.0 || beta >= 1.0 {
        return Err(BenchError::invalid(
            "beta",
            format!("{beta} is outside (0, 1) (Assumption 1)"),
        ));
    }
    Ok(())
}

/// Eq. (3): α* = log ρ / (β log ρ + (K−1)^{-1}), ρ = q_1/q_K ≥ 1.
/// For K = 1 the term (K−1)^{-1} is infinite and α* = 0 (one tier, nothing to weight).
pub fn alpha_star(rho: f64, beta: f64, k: usize) -> Result<f64> {
    check_beta(beta)?;
    if !rho.is_finite() || rho < 1.0 {
        return Err(BenchError::invalid(
            "rho",
            format!("{rho}; the quality ratio q_1/q_K must be finite and >= 1"),
        ));
    }
    if k == 0 {
        return Err(BenchError::invalid("k", "0 tiers"));
    }
    if k == 1 {
        return Ok(0.0);
    }
    let l = rho.ln();
    Ok(l / (beta * l + 1.0 / (k as f64 - 1.0)))
}

/// ρ = max q / min q (equals q_1/q_K when tiers are ordered best first).
pub fn rho(q: &[f64]) -> Result<f64> {
    check_quality("quality", q)?;
    let max = q.iter().cloned().fold(f64::MIN, f64::max);
    let min = q.iter().cloned().fold(f64::MAX, f64::min);
    Ok(max / min)
}

/// Normalises non-negative log-weights safely: w_k = exp(l_k − max l) / Σ.
fn softmax_logs(logs: &[f64]) -> Vec<f64> {
    let m = logs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let e: Vec<f64> = logs.iter().map(|&l| (l - m).exp()).collect();
    let s: f64 = e.iter().sum();
    e.into_iter().map(|v| v / s).collect()
}

/// Eq. (6): w_k = q_k^α / Σ_j q_j^α (computed in log space).
pub fn power_weights(q: &[f64], alpha: f64) -> Result<Vec<f64>> {
    check_quality("quality", q)?;
    if !alpha.is_finite() || alpha < 0.0 {
        return Err(BenchError::invalid(
            "alpha",
            format!("{alpha}; must be finite and >= 0"),
        ));
    }
    let logs: Vec<f64> = q.iter().map(|&v| alpha * v.ln()).collect();
    Ok(softmax_logs(&logs))
}

/// Expected embodiment coverage Σ_k w_k D_k.
pub fn coverage(w: &[f64], d: &[f64]) -> f64 {
    w.iter().zip(d).map(|(a, b)| a * b).sum()
}

/// Eq. (2) weights for a given μ: w_k ∝ (q_k + μ D_k)^α.
pub fn coverage_weights_at(q: &[f64], d: &[f64], alpha: f64, mu: f64) -> Vec<f64> {
    let logs: Vec<f64> = q
        .iter()
        .zip(d)
        .map(|(&qk, &dk)| alpha * (qk + mu * dk).ln())
        .collect();
    softmax_logs(&logs)
}

/// Result of the Eq. (2) solve.
#[derive(Debug, Clone, PartialEq)]
pub struct CoverageSolution {
    pub weights: Vec<f64>,
    pub mu: f64,
    pub coverage: f64,
}

/// Eq. (2) with the smallest μ ≥ 0 meeting Σ w_k D_k ≥ D_min.
///
/// μ = 0 (Eq. 6) when that already meets coverage. Otherwise μ is located by a geometric scan
/// over μ ∈ [1e-9, 1e9]·median(q/D) (coverage need not be monotone in μ, so the scan finds the
/// first crossing) and refined by bisection to relative precision 1e-12. Errors: D_min > max D_k
/// (no mixture can meet it), or D_min not reached by any μ (Eq. 2's family tends to w ∝ D^α as
/// μ → ∞ and may stay below D_min), or α = 0 (μ then has no effect).
pub fn coverage_weights(q: &[f64], d: &[f64], alpha: f64, d_min: f64) -> Result<CoverageSolution> {
    check_quality("quality", q)?;
    if d.len() != q.len() {
        return Err(BenchError::invalid(
            "diversity",
            format!("{} entries for {} tiers (K mismatch)", d.len(), q.len()),
        ));
    }
    if d.iter().any(|v| !v.is_finite() || *v < 0.0) {
        return Err(BenchError::invalid(
            "diversity",
            "entries must be finite and >= 0",
        ));
    }
    if !d_min.is_finite() || d_min < 0.0 {
        return Err(BenchError::invalid(
            "min-coverage",
            format!("{d_min}; must be finite and >= 0"),
        ));
    }
    let w0 = power_weights(q, alpha)?;
    let c0 = coverage(&w0, d);
    if c0 >= d_min {
        return Ok(CoverageSolution {
            weights: w0,
            mu: 0.0,
            coverage: c0,
        });
    }
    let dmax = d.iter().cloned().fold(0.0, f64::max);
    if d_min > dmax {
        return Err(BenchError::invalid(
            "min-coverage",
            format!("D_min = {d_min} is infeasible: the largest tier diversity is {dmax}"),
        ));
    }
    if alpha == 0.0 {
        return Err(BenchError::invalid(
            "min-coverage",
            format!("D_min = {d_min} unreachable with alpha = 0 (uniform weights give {c0:.6})"),
        ));
    }
    let mut ratios: Vec<f64> = q
        .iter()
        .zip(d)
        .filter(|(_, &dk)| dk > 0.0)
        .map(|(qk, dk)| qk / dk)
        .collect();
    ratios.sort_by(|a, b| a.total_cmp(b));
    let scale = ratios[ratios.len() / 2];
    let cov = |mu: f64| coverage(&coverage_weights_at(q, d, alpha, mu), d);
    let steps = 1800;
    let (lo_e, hi_e) = (-9.0f64, 9.0f64);
    let mut prev = 0.0;
    let mut best_seen = c0;
    for i in 0..=steps {
        let mu = scale * 10f64.powf(lo_e + (hi_e - lo_e) * i as f64 / steps as f64);
        let c = cov(mu);
        best_seen = best_seen.max(c);
        if c >= d_min {
            let (mut a, mut b) = (prev, mu);
            for _ in 0..200 {
                let m = 0.5 * (a + b);
                if cov(m) >= d_min {
                    b = m;
                } else {
                    a = m;
                }
                if b - a <= 1e-12 * b {
                    break;
                }
            }
            let w = coverage_weights_at(q, d, alpha, b);
            let c = coverage(&w, d);
            return Ok(CoverageSolution {
                weights: w,
                mu: b,
                coverage: c,
            });
        }
        prev = mu;
    }
    Err(BenchError::invalid(
        "min-coverage",
        format!(
            "D_min = {d_min} unreachable by Eq. (2) at alpha = {alpha:.4}: the highest coverage over mu is {best_seen:.6}"
        ),
    ))
}

/// Eq. (7): w_k ← w_k exp(η G_k) / Σ_j w_j exp(η G_j). G_k are cosines, so |G_k| ≤ 1.
pub fn eq7_step(w: &[f64], g: &[f64], eta: f64) -> Result<Vec<f64>> {
    if g.len() != w.len() {
        return Err(BenchError::invalid(
            "alignment",
            format!("{} alignments for {} tiers (K mismatch)", g.len(), w.len()),
        ));
    }
    if !eta.is_finite() || eta < 0.0 {
        return Err(BenchError::invalid(
            "eta",
            format!("{eta}; must be finite and >= 0"),
        ));
    }
    for (i, &v) in g.iter().enumerate() {
        if !v.is_finite() || v.abs() > 1.0 + 1e-9 {
            return Err(BenchError::invalid(
                "alignment",
                format!("G_{} = {v}; a cosine alignment must lie in [-1, 1]", i + 1),
            ));
        }
    }
    let un: Vec<f64> = w
        .iter()
        .zip(g)
        .map(|(&wk, &gk)| wk * (eta * gk).exp())
        .collect();
    let s: f64 = un.iter().sum();
    if s.is_nan() || s <= 0.0 {
        return Err(BenchError::invalid(
            "weights",
            "all current weights are zero",
        ));
    }
    Ok(un.into_iter().map(|v| v / s).collect())
}
