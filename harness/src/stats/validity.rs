//! Does q measure quality? (issue 28): rank agreement of the proxy scores with the corpus's
//! known ground truth. Kendall's τ-b ([`super::rank::kendall_tau_b`]) and Spearman's ρ (Pearson
//! correlation of average ranks, as scipy's `spearmanr`), each with a percentile bootstrap
//! interval over datasets (datasets resampled with replacement, seeded: deterministic), and the
//! measured-vs-intended tier confusion table.
use super::rank::kendall_tau_b;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Resamples of the bootstrap and its fixed seed (same data, same interval).
pub const BOOTSTRAP_RESAMPLES: usize = 2000;
pub const BOOTSTRAP_SEED: u64 = 28;

/// Average ranks (1-based; ties share the mean of their ranks), as `scipy.stats.rankdata`.
fn average_ranks(x: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..x.len()).collect();
    idx.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mut ranks = vec![0.0; x.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && x[idx[j + 1]] == x[idx[i]] {
            j += 1;
        }
        let r = (i + j) as f64 / 2.0 + 1.0;
        for &k in &idx[i..=j] {
            ranks[k] = r;
        }
        i = j + 1;
    }
    ranks
}

/// Spearman's ρ; None when either side is constant, non-finite, or lengths differ.
pub fn spearman_rho(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() || x.len() < 2 || x.iter().chain(y).any(|v| !v.is_finite()) {
        return None;
    }
    let (rx, ry) = (average_ranks(x), average_ranks(y));
    let n = x.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    if sxx == 0.0 || syy == 0.0 {
        return None;
    }
    Some(sxy / (sxx * syy).sqrt())
}

/// A rank correlation with its 95% percentile bootstrap interval over the paired items.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Correlation {
    pub value: f64,
    pub lo: f64,
    pub hi: f64,
    /// Resamples where the statistic was defined (a resample of one repeated value is not).
    pub resamples: usize,
}

/// `stat(x, y)` with its 95% percentile bootstrap interval ([`BOOTSTRAP_RESAMPLES`] resamples of
/// the n pairs with replacement, `ChaCha8Rng` seeded with `seed`); None when `stat` is undefined
/// on the data itself.
pub fn with_interval(
    x: &[f64],
    y: &[f64],
    stat: fn(&[f64], &[f64]) -> Option<f64>,
    seed: u64,
) -> Option<Correlation> {
    let value = stat(x, y)?;
    let n = x.len();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut draws = Vec::with_capacity(BOOTSTRAP_RESAMPLES);
    let (mut bx, mut by) = (vec![0.0; n], vec![0.0; n]);
    for _ in 0..BOOTSTRAP_RESAMPLES {
        for i in 0..n {
            let k = rng.gen_range(0..n);
            bx[i] = x[k];
            by[i] = y[k];
        }
        if let Some(v) = stat(&bx, &by) {
            draws.push(v);
        }
    }
    if draws.is_empty() {
        return None;
    }
    draws.sort_by(f64::total_cmp);
    let pct = crate::theory::fit::percentile_sorted;
    Some(Correlation {
        value,
        lo: pct(&draws, 2.5),
        hi: pct(&draws, 97.5),
        resamples: draws.len(),
    })
}

/// Kendall's τ-b and Spearman's ρ of `q` against `goodness` (higher = better by the ground
/// truth), each with its bootstrap interval.
pub fn agreement(q: &[f64], goodness: &[f64]) -> (Option<Correlation>, Option<Correlation>) {
    (
        with_interval(q, goodness, kendall_tau_b, BOOTSTRAP_SEED),
        with_interval(q, goodness, spearman_rho, BOOTSTRAP_SEED),
    )
}

/// `counts[intended - 1][measured - 1]`: datasets of each intended tier in each measured tier
/// (tiers 1..=k; a tier outside that range is left out).
pub fn confusion(intended: &[u64], measured: &[u64], k: usize) -> Vec<Vec<u64>> {
    let mut c = vec![vec![0u64; k]; k];
    for (&i, &m) in intended.iter().zip(measured) {
        if (1..=k as u64).contains(&i) && (1..=k as u64).contains(&m) {
            c[i as usize - 1][m as usize - 1] += 1;
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    // Fixed data; the truths are scipy 1.x's, printed by
    // python -c "import scipy.stats as s; print(s.kendalltau(X, Y).statistic, s.spearmanr(X, Y).statistic)"
    const X: [f64; 10] = [0.91, 0.85, 0.88, 0.70, 0.75, 0.60, 0.62, 0.55, 0.40, 0.45];
    const TIER: [f64; 10] = [1., 1., 2., 1., 2., 2., 3., 2., 3., 3.];
    const ERR: [f64; 10] = [0.02, 0.05, 0.03, 0.10, 0.08, 0.2, 0.15, 0.12, 0.3, 0.25];

    #[test]
    fn point_values_match_scipy() {
        let close = |a: Option<f64>, b: f64| (a.unwrap() - b).abs() < 1e-12;
        assert!(close(kendall_tau_b(&X, &TIER), -0.5968491905238342));
        assert!(close(spearman_rho(&X, &TIER), -0.7191465199607916));
        assert!(close(kendall_tau_b(&X, &ERR), -0.911111111111111));
        assert!(close(spearman_rho(&X, &ERR), -0.9636363636363635));
        assert_eq!(spearman_rho(&[1., 1., 1.], &[1., 2., 3.]), None);
    }

    // Downstream success rates (issue 28's `--validate`): many ties, three datasets at 0.
    // python -c "import scipy.stats as s; print(s.kendalltau(X, DOWN).statistic, s.spearmanr(X, DOWN).statistic)"
    const DOWN: [f64; 10] = [0.50, 0.65, 0.40, 0.50, 0.20, 0.0, 0.25, 0.0, 0.05, 0.0];

    #[test]
    fn tied_downstream_rates_match_scipy() {
        let close = |a: Option<f64>, b: f64| (a.unwrap() - b).abs() < 1e-12;
        assert!(close(kendall_tau_b(&X, &DOWN), 0.5820252464746485));
        assert!(close(spearman_rho(&X, &DOWN), 0.7816309677187628));
        let (tau, rho) = agreement(&X, &DOWN);
        let (tau, rho) = (tau.unwrap(), rho.unwrap());
        assert!(tau.lo <= tau.value && tau.value <= tau.hi, "{tau:?}");
        assert!(rho.lo <= rho.value && rho.value <= rho.hi, "{rho:?}");
        // every success rate 0 (a smoke-sized run): undefined, not 0
        assert_eq!(agreement(&X, &[0.0; 10]), (None, None));
    }

    #[test]
    fn ranks_average_ties_like_rankdata() {
        // scipy.stats.rankdata([3, 1, 3, 2]) = [3.5, 1, 3.5, 2]
        assert_eq!(average_ranks(&[3., 1., 3., 2.]), vec![3.5, 1.0, 3.5, 2.0]);
    }

    #[test]
    fn intervals_are_deterministic_and_bracket_the_resamples() {
        let neg: Vec<f64> = ERR.iter().map(|e| -e).collect();
        let a = with_interval(&X, &neg, kendall_tau_b, BOOTSTRAP_SEED).unwrap();
        let b = with_interval(&X, &neg, kendall_tau_b, BOOTSTRAP_SEED).unwrap();
        assert_eq!(a, b);
        let r = with_interval(&X, &neg, spearman_rho, BOOTSTRAP_SEED).unwrap();
        assert_eq!(
            r,
            with_interval(&X, &neg, spearman_rho, BOOTSTRAP_SEED).unwrap()
        );
        assert!(r.lo < r.hi && r.lo <= r.value && r.value <= r.hi);
        assert!(a.lo <= a.value && a.value <= a.hi && a.hi <= 1.0 && a.lo >= -1.0);
        assert!(a.resamples > BOOTSTRAP_RESAMPLES * 9 / 10);
        // a perfect monotone relation: every defined resample gives exactly 1
        let y: Vec<f64> = X.iter().map(|v| 2.0 * v + 1.0).collect();
        let p = with_interval(&X, &y, spearman_rho, 1).unwrap();
        assert_eq!((p.value, p.lo, p.hi), (1.0, 1.0, 1.0));
    }

    #[test]
    fn confusion_counts_each_pair_once() {
        let c = confusion(&[1, 1, 2, 3, 3], &[1, 2, 2, 1, 9], 3);
        assert_eq!(c, vec![vec![1, 1, 0], vec![0, 1, 0], vec![1, 0, 0]]);
    }
}
