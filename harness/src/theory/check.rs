//! `bench theory check`: the paper's closed forms against the exact mixture loss.
use crate::errors::{BenchError, Result};
use crate::theory::closed_form::{
    alpha_star, check_beta, check_quality, coverage, coverage_weights, power_weights, rho,
};
use crate::theory::exact::{
    best_alpha_in_family, eq1_loss, exact_loss, exact_optimum, mean_quality, Constraints,
};
use serde::Serialize;

/// The paper's operating point (§4.2): ρ̂ = 4.1, β̂ = 0.38, K = 3, stated α* = 1.28.
pub const PAPER_RHO: f64 = 4.1;
pub const PAPER_BETA: f64 = 0.38;
pub const PAPER_K: usize = 3;
pub const PAPER_ALPHA: f64 = 1.28;
/// Corollary 4's stated q̄*/q̄_unif and §3.5's q̄ = 2 example.
pub const PAPER_QBAR_RATIO: f64 = 1.34;
pub const PAPER_QBAR_EXAMPLE: f64 = 2.0;

#[derive(Debug, Clone, Serialize)]
pub struct PaperPoint {
    pub rho: f64,
    pub beta: f64,
    pub k: usize,
    pub stated_alpha: f64,
    /// What Eq. (3) gives at (ρ, β, K).
    pub eq3_alpha: f64,
    /// The ρ at which Eq. (3) would give the stated α (β, K fixed).
    pub rho_for_stated_alpha: f64,
    /// The β at which Eq. (3) would give the stated α (ρ, K fixed).
    pub beta_for_stated_alpha: f64,
    /// Eq. (3)'s limit as ρ → ∞: 1/β.
    pub alpha_limit: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct MixtureRow {
    pub name: String,
    pub weights: Vec<f64>,
    pub qbar: f64,
    /// S(w) = Σ w^{1−β}/q (Prop. 1's proof).
    pub exact_loss: f64,
    /// (Σ w q)^{−β} (Eq. 1).
    pub eq1_loss: f64,
    pub coverage: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct EffectiveData {
    pub qbar_ratio: f64,
    /// Corollary 4 (from Eq. 1): N/N* = q̄*/q̄_unif.
    pub corollary4: f64,
    /// §3.5: effective data N·q̄^{1/β}, i.e. N/N* = (q̄*/q̄_unif)^{1/β}.
    pub section35: f64,
    /// N/N* solved numerically from Eq. (1)'s loss equality by bisection.
    pub eq1_numeric: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct CheckReport {
    pub paper: PaperPoint,
    pub quality: Vec<f64>,
    pub beta: f64,
    pub k: usize,
    pub rho: f64,
    pub alpha_star: f64,
    pub rows: Vec<MixtureRow>,
    /// The α in the Eq. (6) family minimising the exact loss on α ∈ [0, 20] (step 0.001).
    pub best_family_alpha: f64,
    pub best_family_loss: f64,
    pub paper_effective_data: Vec<EffectiveData>,
    /// Eq. (6) vs uniform for the given q, under Eq. (1) and under the exact loss
    /// (N/N* = (S_unif/S*)^{1/β}).
    pub given_effective_data: EffectiveData,
    pub given_exact_ratio: f64,
}

/// Solves (q_r N*)^{−β} = N^{−β} for N*/N with N = 1 by bisection (Eq. 1 equality, q̄_unif = 1).
fn eq1_numeric(ratio: f64, beta: f64) -> f64 {
    let target = 1.0f64;
    let loss = |n: f64| (ratio * n).powf(-beta);
    let (mut lo, mut hi) = (1e-9f64, 1e9f64);
    for _ in 0..300 {
        let m = (lo * hi).sqrt();
        if loss(m) > target {
            lo = m;
        } else {
            hi = m;
        }
    }
    1.0 / (lo * hi).sqrt()
}

fn effective(ratio: f64, beta: f64) -> EffectiveData {
    EffectiveData {
        qbar_ratio: ratio,
        corollary4: ratio,
        section35: ratio.powf(1.0 / beta),
        eq1_numeric: eq1_numeric(ratio, beta),
    }
}

/// Runs the comparison for tier qualities `q` (any order), β, K = q.len(); optional coverage.
pub fn check(q: &[f64], beta: f64, k: usize, cov: Option<(Vec<f64>, f64)>) -> Result<CheckReport> {
    check_quality("quality", q)?;
    check_beta(beta)?;
    if k != q.len() {
        return Err(BenchError::invalid(
            "k",
            format!("K = {k} but --quality has {} tiers (K mismatch)", q.len()),
        ));
    }
    let l = PAPER_RHO.ln();
    let kk = PAPER_K as f64 - 1.0;
    let paper = PaperPoint {
        rho: PAPER_RHO,
        beta: PAPER_BETA,
        k: PAPER_K,
        stated_alpha: PAPER_ALPHA,
        eq3_alpha: alpha_star(PAPER_RHO, PAPER_BETA, PAPER_K)?,
        // α = lnρ/(β lnρ + 1/(K−1)) ⇔ lnρ (1 − αβ) = α/(K−1).
        rho_for_stated_alpha: (PAPER_ALPHA / kk / (1.0 - PAPER_ALPHA * PAPER_BETA)).exp(),
        // ⇔ β = (lnρ/α − 1/(K−1)) / lnρ.
        beta_for_stated_alpha: (l / PAPER_ALPHA - 1.0 / kk) / l,
        alpha_limit: 1.0 / PAPER_BETA,
    };
    let r = rho(q)?;
    let a = alpha_star(r, beta, k)?;
    let d = cov.as_ref().map(|c| c.0.clone());
    let row = |name: &str, w: Vec<f64>| MixtureRow {
        name: name.to_string(),
        qbar: mean_quality(&w, q),
        exact_loss: exact_loss(&w, q, beta),
        eq1_loss: eq1_loss(&w, q, beta),
        coverage: d.as_ref().map(|d| coverage(&w, d)),
        weights: w,
    };
    let unif = vec![1.0 / k as f64; k];
    let w6 = power_weights(q, a)?;
    let mut rows = vec![
        row("uniform", unif.clone()),
        row("eq6 (alpha*)", w6.clone()),
        row("alpha=1", power_weights(q, 1.0)?),
    ];
    rows.push(row(
        "exact optimum (simplex)",
        exact_optimum(q, beta, &Constraints::default())?,
    ));
    if let Some((d, dmin)) = &cov {
        let c = coverage_weights(q, d, a, *dmin)?;
        rows.push(row(&format!("eq2 (alpha*, mu={:.6})", c.mu), c.weights));
        let cons = Constraints {
            coverage: Some((d.clone(), *dmin)),
            caps: None,
        };
        rows.push(row(
            "exact optimum (coverage)",
            exact_optimum(q, beta, &cons)?,
        ));
    }
    let (ba, bl) = best_alpha_in_family(q, beta, 20.0)?;
    let ratio = mean_quality(&w6, q) / mean_quality(&unif, q);
    let given_exact_ratio =
        (exact_loss(&unif, q, beta) / exact_loss(&w6, q, beta)).powf(1.0 / beta);
    Ok(CheckReport {
        paper,
        quality: q.to_vec(),
        beta,
        k,
        rho: r,
        alpha_star: a,
        rows,
        best_family_alpha: ba,
        best_family_loss: bl,
        paper_effective_data: vec![
            effective(PAPER_QBAR_RATIO, PAPER_BETA),
            effective(PAPER_QBAR_EXAMPLE, PAPER_BETA),
        ],
        given_effective_data: effective(ratio, beta),
        given_exact_ratio,
    })
}
