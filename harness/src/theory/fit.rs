//! Scaling-law fit L = A·N^{−β} + L∞ by bounded least squares, with bootstrap intervals.
//!
//! Method: profile least squares. For a fixed β the model is linear in (A, L∞) with x = N^{−β};
//! the bounded 2-parameter problem (A ≥ 0, L∞ ≥ 0) is a convex QP solved exactly (interior
//! solution, else the best of the faces L∞ = 0, A = 0). The profile SSE(β) is scanned on a grid
//! of 2000 points over β ∈ [BETA_MIN, BETA_MAX] and refined by golden-section search in the
//! bracket around the best grid point. Intervals: residual bootstrap (refit on ŷ + resampled
//! residuals), 95% percentile intervals.
use crate::errors::{BenchError, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

pub const BETA_MIN: f64 = 1e-4;
pub const BETA_MAX: f64 = 5.0;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fit {
    #[serde(rename = "A")]
    pub a: f64,
    pub beta: f64,
    #[serde(rename = "L_inf")]
    pub l_inf: f64,
    pub sse: f64,
}

/// Validates points: at least 3, N > 0 and finite, L finite, at least 3 distinct N.
pub fn check_points(points: &[(f64, f64)]) -> Result<()> {
    if points.len() < 3 {
        return Err(BenchError::invalid(
            "points",
            format!(
                "{} points; fitting A, beta, L_inf needs at least 3",
                points.len()
            ),
        ));
    }
    for (i, &(n, l)) in points.iter().enumerate() {
        if !n.is_finite() || n <= 0.0 {
            return Err(BenchError::invalid(
                "points",
                format!("point {}: N = {n} must be finite and > 0", i + 1),
            ));
        }
        if !l.is_finite() {
            return Err(BenchError::invalid(
                "points",
                format!("point {}: L = {l} is not finite", i + 1),
            ));
        }
    }
    let mut ns: Vec<f64> = points.iter().map(|p| p.0).collect();
    ns.sort_by(|a, b| a.total_cmp(b));
    ns.dedup();
    if ns.len() < 3 {
        return Err(BenchError::invalid(
            "points",
            "need at least 3 distinct N values",
        ));
    }
    Ok(())
}

/// Best (A, L∞, SSE) for a fixed β under A ≥ 0, L∞ ≥ 0.
fn linear_part(points: &[(f64, f64)], beta: f64) -> (f64, f64, f64) {
    let xs: Vec<f64> = points.iter().map(|p| p.0.powf(-beta)).collect();
    let ys: Vec<f64> = points.iter().map(|p| p.1).collect();
    let n = xs.len() as f64;
    let sse = |a: f64, c: f64| -> f64 {
        xs.iter()
            .zip(&ys)
            .map(|(x, y)| (y - a * x - c).powi(2))
            .sum()
    };
    let mx = xs.iter().sum::<f64>() / n;
    let my = ys.iter().sum::<f64>() / n;
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let mut cands: Vec<(f64, f64)> = Vec::new();
    if sxx > 0.0 {
        let a = sxy / sxx;
        let c = my - a * mx;
        if a >= 0.0 && c >= 0.0 {
            cands.push((a, c));
        }
    }
    let xx: f64 = xs.iter().map(|x| x * x).sum();
    let xy: f64 = xs.iter().zip(&ys).map(|(x, y)| x * y).sum();
    cands.push((if xx > 0.0 { (xy / xx).max(0.0) } else { 0.0 }, 0.0));
    cands.push((0.0, my.max(0.0)));
    let mut best = (0.0, 0.0, f64::INFINITY);
    for (a, c) in cands {
        let s = sse(a, c);
        if s < best.2 {
            best = (a, c, s);
        }
    }
    best
}

/// Fits L = A·N^{−β} + L∞ (see the module doc for the method).
pub fn fit_power_law(points: &[(f64, f64)]) -> Result<Fit> {
    check_points(points)?;
    let grid = 2000;
    let at = |i: usize| BETA_MIN + (BETA_MAX - BETA_MIN) * i as f64 / grid as f64;
    let mut bi = 0;
    let mut bs = f64::INFINITY;
    for i in 0..=grid {
        let s = linear_part(points, at(i)).2;
        if s < bs {
            bs = s;
            bi = i;
        }
    }
    let (mut lo, mut hi) = (at(bi.saturating_sub(1)), at((bi + 1).min(grid)));
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let f = |b: f64| linear_part(points, b).2;
    let mut x1 = hi - g * (hi - lo);
    let mut x2 = lo + g * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..200 {
        if hi - lo < 1e-13 {
            break;
        }
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = f(x2);
        }
    }
    let mut beta = 0.5 * (lo + hi);
    if at(bi) != beta && f(at(bi)) < f(beta) {
        beta = at(bi);
    }
    let (a, l_inf, sse) = linear_part(points, beta);
    Ok(Fit {
        a,
        beta,
        l_inf,
        sse,
    })
}

/// The ways `f` sits at a bound of the fit that leave it without meaning, in words (empty =
/// none): beta at an end of [BETA_MIN, BETA_MAX] (the points do not determine it) or A = 0 (the
/// loss does not fall with N: rising or flat losses). `bench theory fit` refuses such a fit
/// (non-zero exit) and `bench theory scaling` lists them among its reservations.
pub fn bounds_hit(f: &Fit) -> Vec<String> {
    let mut w = Vec::new();
    if f.beta <= BETA_MIN * 10.0 || f.beta >= BETA_MAX * 0.999 {
        w.push(format!(
            "beta = {:.4} sits at the fit's bound [{BETA_MIN}, {BETA_MAX}]: the points do not \
             determine beta",
            f.beta
        ));
    }
    if f.a <= 0.0 {
        w.push(
            "A = 0: the held-out loss does not fall with N (no power law in these points)".into(),
        );
    }
    w
}

#[derive(Debug, Clone, Serialize)]
pub struct BootstrapFit {
    #[serde(flatten)]
    pub fit: Fit,
    #[serde(rename = "A_ci")]
    pub a_ci: [f64; 2],
    pub beta_ci: [f64; 2],
    #[serde(rename = "L_inf_ci")]
    pub l_inf_ci: [f64; 2],
    pub ci_level: f64,
    pub bootstrap: usize,
    pub seed: u64,
    pub n_points: usize,
}

/// Percentile of sorted data with linear interpolation (numpy's default).
pub fn percentile_sorted(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p / 100.0;
    let f = h.floor() as usize;
    let c = (f + 1).min(sorted.len() - 1);
    sorted[f] + (h - f as f64) * (sorted[c] - sorted[f])
}

/// Fit plus residual-bootstrap 95% intervals from `n_boot` seeded resamples.
pub fn fit_with_bootstrap(points: &[(f64, f64)], n_boot: usize, seed: u64) -> Result<BootstrapFit> {
    let fit = fit_power_law(points)?;
    if n_boot == 0 {
        return Err(BenchError::invalid(
            "bootstrap",
            "0 resamples; need at least 1",
        ));
    }
    let fitted: Vec<f64> = points
        .iter()
        .map(|p| fit.a * p.0.powf(-fit.beta) + fit.l_inf)
        .collect();
    let resid: Vec<f64> = points.iter().zip(&fitted).map(|(p, f)| p.1 - f).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut av, mut bv, mut lv) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n_boot {
        let pts: Vec<(f64, f64)> = points
            .iter()
            .zip(&fitted)
            .map(|(p, f)| (p.0, f + resid[rng.gen_range(0..resid.len())]))
            .collect();
        let b = fit_power_law(&pts)?;
        av.push(b.a);
        bv.push(b.beta);
        lv.push(b.l_inf);
    }
    let ci = |v: &mut Vec<f64>| -> [f64; 2] {
        v.sort_by(|a, b| a.total_cmp(b));
        [percentile_sorted(v, 2.5), percentile_sorted(v, 97.5)]
    };
    Ok(BootstrapFit {
        fit,
        a_ci: ci(&mut av),
        beta_ci: ci(&mut bv),
        l_inf_ci: ci(&mut lv),
        ci_level: 0.95,
        bootstrap: n_boot,
        seed,
        n_points: points.len(),
    })
}
