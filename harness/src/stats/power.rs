//! Minimum detectable effects: which gaps a run of this design could have resolved.
use super::fisher::fisher_less;
use super::special::{beta_inc, normal_ppf, t_ppf};

/// The smallest increase δ over a baseline rate `p0` that a two-sided two-proportion z-test at
/// level `alpha` detects with probability `power`, with `n` trials per arm (Fleiss' formula:
/// δ = z_{1−α/2}·sqrt(2·p̄(1−p̄)/n) + z_{power}·sqrt((p0(1−p0) + p1(1−p1))/n), p1 = p0 + δ,
/// p̄ = (p0 + p1)/2, solved for δ). `None` when no p1 ≤ 1 is detectable or an input is invalid.
pub fn mde_proportions(p0: f64, n: u64, alpha: f64, power: f64) -> Option<f64> {
    if !(0.0..=1.0).contains(&p0) || n == 0 || !valid_level(alpha) || !valid_level(power) {
        return None;
    }
    let za = normal_ppf(1.0 - alpha / 2.0);
    let zb = normal_ppf(power);
    let n = n as f64;
    let gap = |d: f64| {
        let p1 = p0 + d;
        let pb = (p0 + p1) / 2.0;
        d - za * (2.0 * pb * (1.0 - pb) / n).sqrt()
            - zb * ((p0 * (1.0 - p0) + p1 * (1.0 - p1)) / n).sqrt()
    };
    let room = 1.0 - p0;
    const GRID: usize = 2000;
    let mut prev = 0.0;
    for i in 1..=GRID {
        let d = room * i as f64 / GRID as f64;
        if gap(d) >= 0.0 {
            let (mut lo, mut hi) = (prev, d);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if gap(mid) >= 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            return Some(hi);
        }
        prev = d;
    }
    None
}

/// The smallest difference in mean per-seed success rate that Welch's test across `seeds` seeds
/// per arm detects at level `alpha` (two-sided) with probability `power`, when the per-seed rates
/// have standard deviation `sd`: (t_{1−α/2, ν} + t_{power, ν})·sd·sqrt(2/seeds), ν = 2(seeds − 1).
/// `None` below two seeds.
pub fn mde_seeds(sd: f64, seeds: u64, alpha: f64, power: f64) -> Option<f64> {
    if seeds < 2 || sd.is_nan() || sd < 0.0 || !valid_level(alpha) || !valid_level(power) {
        return None;
    }
    let df = 2.0 * (seeds as f64 - 1.0);
    let k = t_ppf(1.0 - alpha / 2.0, df) + t_ppf(power, df);
    Some(k * sd * (2.0 / seeds as f64).sqrt())
}

/// The largest count `x1` of `n1` new trials that `bench regress`'s one-sided Fisher test at
/// level `alpha` calls a drop against a baseline of `x0` successes in `n0` trials (p < alpha);
/// `None` when not even 0 successes would be.
pub fn drop_critical_count(x0: u64, n0: u64, n1: u64, alpha: f64) -> Option<u64> {
    let mut c = None;
    for x1 in 0..=n1 {
        match fisher_less(x1, n1, x0, n0) {
            Some(p) if p < alpha => c = Some(x1),
            _ => break,
        }
    }
    c
}

/// P(X ≤ c) for X ~ Binomial(n, p).
pub fn binom_cdf(c: u64, n: u64, p: f64) -> f64 {
    if c >= n {
        return 1.0;
    }
    if p <= 0.0 {
        return 1.0;
    }
    if p >= 1.0 {
        return 0.0;
    }
    // P(X <= c) = I_{1-p}(n - c, c + 1).
    beta_inc((n - c) as f64, c as f64 + 1.0, 1.0 - p)
}

/// The minimum detectable drop of the regression gate: against a committed baseline of `x0`
/// successes in `n0` trials, the smallest δ such that a new run of `n1` trials at the true rate
/// p1 = x0/n0 − δ fails the one-sided Fisher test at level `alpha` with probability at least
/// `power`. Exact (not a normal approximation): with c the critical count
/// ([`drop_critical_count`]), power(p1) = P(Binomial(n1, p1) ≤ c), solved for p1 by bisection.
/// `None` when no drop is detectable (the baseline rate is too low for any count to be
/// significant, or even p1 = 0 falls short of `power`).
pub fn mde_drop(x0: u64, n0: u64, n1: u64, alpha: f64, power: f64) -> Option<f64> {
    if n0 == 0 || n1 == 0 || x0 > n0 || !valid_level(alpha) || !valid_level(power) {
        return None;
    }
    let c = drop_critical_count(x0, n0, n1, alpha)?;
    let p0 = x0 as f64 / n0 as f64;
    // power(p1) falls as p1 rises; at p1 = 0 it is 1 (c >= 0).
    if binom_cdf(c, n1, p0) >= power {
        return Some(0.0);
    }
    let (mut lo, mut hi) = (0.0, p0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if binom_cdf(c, n1, mid) >= power {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(p0 - lo)
}

fn valid_level(x: f64) -> bool {
    x > 0.0 && x < 1.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mde_drop_by_hand() {
        // Baseline 10/10, new run of 10, alpha 0.05: with k = 10 + x1 successes the new arm
        // holds at least x1 of them, so P(X <= x1) = P(X = x1) = C(10, x1) / C(20, k):
        // x1 = 6: 210/4845 = 0.0433 < 0.05; x1 = 7: 120/1140 = 0.105; so c = 6.
        assert_eq!(drop_critical_count(10, 10, 10, 0.05), Some(6));
        let pk = 210.0 / 4845.0;
        assert!((fisher_less(6, 10, 10, 10).unwrap() - pk).abs() < 1e-12);
        // power(p1) = P(Bin(10, p1) <= 6) = 0.8 at p1 = 0.5504 (hand: P(Bin(10, .5504) <= 6)).
        let d = mde_drop(10, 10, 10, 0.05, 0.8).unwrap();
        assert!((binom_cdf(6, 10, 1.0 - d) - 0.8).abs() < 1e-9);
        // A zero baseline can never show a drop; 1/10 cannot either.
        assert_eq!(mde_drop(0, 10, 10, 0.05, 0.8), None);
        assert_eq!(mde_drop(1, 10, 10, 0.05, 0.8), None);
        // More trials, smaller detectable drops.
        let a = mde_drop(50, 100, 100, 0.025, 0.8).unwrap();
        let b = mde_drop(250, 500, 500, 0.025, 0.8).unwrap();
        assert!(b < a && a < 0.25, "{a} {b}");
        // Binomial cdf by hand: P(Bin(4, 0.5) <= 1) = 5/16.
        assert!((binom_cdf(1, 4, 0.5) - 5.0 / 16.0).abs() < 1e-12);
    }

    #[test]
    fn solution_satisfies_the_equation_and_shrinks_with_n() {
        let d100 = mde_proportions(0.4, 100, 0.05, 0.8).unwrap();
        let d500 = mde_proportions(0.4, 500, 0.05, 0.8).unwrap();
        assert!(d500 < d100);
        // Rule of thumb: about 2.8·sqrt(2·0.24/n) for small effects.
        let approx = 2.8 * (2.0 * 0.24 / 500.0f64).sqrt();
        assert!((d500 - approx).abs() < 0.01, "{d500} vs {approx}");
        assert_eq!(mde_proportions(0.99, 2, 0.05, 0.8), None);
        assert_eq!(mde_seeds(0.05, 1, 0.05, 0.8), None);
        let m = mde_seeds(0.05, 5, 0.05, 0.8).unwrap();
        assert!(m > (1.96 + 0.84) * 0.05 * (0.4f64).sqrt());
    }
}
