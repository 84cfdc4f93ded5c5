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

/// The Welch–Satterthwaite degrees of freedom of a difference of two means with per-seed
/// standard deviations `sd_a`, `sd_b` over `n_a`, `n_b` seeds:
/// ν = (v_a + v_b)² / (v_a²/(n_a − 1) + v_b²/(n_b − 1)), v = sd²/n. `None` below two seeds on a
/// side or when both standard deviations are 0 (no test).
pub fn welch_df(sd_a: f64, n_a: u64, sd_b: f64, n_b: u64) -> Option<f64> {
    if n_a < 2 || n_b < 2 || !(sd_a >= 0.0 && sd_b >= 0.0) {
        return None;
    }
    let (va, vb) = (sd_a * sd_a / n_a as f64, sd_b * sd_b / n_b as f64);
    let den = va * va / (n_a as f64 - 1.0) + vb * vb / (n_b as f64 - 1.0);
    (den > 0.0).then(|| (va + vb) * (va + vb) / den)
}

/// A seed-level minimum detectable difference and the degrees of freedom it was computed at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeedMde {
    pub mde: f64,
    /// The Welch–Satterthwaite ν of the test that is applied ([`welch_df`]).
    pub df: f64,
}

/// The smallest difference in mean per-seed success rate that the two-sided Welch test at level
/// `alpha` detects with probability `power`, for per-seed standard deviations `sd_a`, `sd_b` over
/// `n_a`, `n_b` seeds per arm.
///
/// Derivation: with se = sqrt(sd_a²/n_a + sd_b²/n_b), Welch's statistic at a true gap δ is
/// approximately Student-t with ν degrees of freedom shifted by δ/se, so (neglecting the far
/// tail) power = P(T_ν > t_{1−α/2,ν} − δ/se); setting it to `power` gives
/// δ = (t_{1−α/2,ν} + t_{power,ν})·se. The ν is the one the applied test uses: Welch–Satterthwaite
/// from the same standard deviations ([`welch_df`]). Only with equal standard deviations and equal
/// seeds is it 2(s − 1), the pooled test's df; with unequal ones it falls towards
/// min(n_a, n_b) − 1 (at 2 seeds per arm: between 1 and 2), and the detectable gap grows
/// accordingly. `None` where [`welch_df`] is.
pub fn mde_seeds(
    sd_a: f64,
    n_a: u64,
    sd_b: f64,
    n_b: u64,
    alpha: f64,
    power: f64,
) -> Option<SeedMde> {
    if !valid_level(alpha) || !valid_level(power) {
        return None;
    }
    let df = welch_df(sd_a, n_a, sd_b, n_b)?;
    let se = (sd_a * sd_a / n_a as f64 + sd_b * sd_b / n_b as f64).sqrt();
    let k = t_ppf(1.0 - alpha / 2.0, df) + t_ppf(power, df);
    Some(SeedMde { mde: k * se, df })
}

/// The minimum detectable drop of the seed-level regression gate: against a baseline of `n`
/// training seeds with between-seed SD `sd`, a gate of `k` seeds, the one-sided pooled t-test
/// at level `alpha` ([`super::regression::seed_test`], ν = n + k − 2) detects a drop δ with
/// probability `power` when δ = (t_{1−α,ν} + t_{power,ν})·sd·sqrt(1/n + 1/k) (the same shifted-t
/// approximation as [`mde_seeds`]). `None` below 2 baseline seeds, with no gate seed, or sd ≤ 0.
pub fn mde_drop_seeds(sd: f64, n: u64, k: u64, alpha: f64, power: f64) -> Option<f64> {
    if n < 2 || k == 0 || sd.is_nan() || sd <= 0.0 || !valid_level(alpha) || !valid_level(power) {
        return None;
    }
    let df = (n + k - 2) as f64;
    let q = t_ppf(1.0 - alpha, df) + t_ppf(power, df);
    Some(q * sd * (1.0 / n as f64 + 1.0 / k as f64).sqrt())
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
        assert_eq!(mde_seeds(0.05, 1, 0.05, 1, 0.05, 0.8), None);
        let m = mde_seeds(0.05, 5, 0.05, 5, 0.05, 0.8).unwrap();
        assert!(m.mde > (1.96 + 0.84) * 0.05 * (0.4f64).sqrt());
    }

    #[test]
    fn welch_df_by_hand_and_the_mde_at_it() {
        // Equal SDs and seeds: ν = (2v)² / (2v²/(s − 1)) = 2(s − 1).
        assert!((welch_df(0.06, 5, 0.06, 5).unwrap() - 8.0).abs() < 1e-12);
        // sd 0.1 and 0.05 over 2 seeds each: v = 0.005, 0.00125; ν = 0.00625² / (0.005² +
        // 0.00125²) = 3.90625e-5 / 2.65625e-5 = 25/17.
        let df = welch_df(0.1, 2, 0.05, 2).unwrap();
        assert!((df - 25.0 / 17.0).abs() < 1e-12, "{df}");
        // One side constant: ν = the other side's n − 1; both constant: no test.
        assert!((welch_df(0.1, 4, 0.0, 9).unwrap() - 3.0).abs() < 1e-12);
        assert_eq!(welch_df(0.0, 4, 0.0, 4), None);
        // δ = (t.ppf(0.975, ν) + t.ppf(0.8, ν))·sqrt(0.00625); scipy 1.x, ν = 25/17:
        // (stats.t.ppf(0.975, nu) + stats.t.ppf(0.8, nu)) * math.sqrt(0.00625) = 0.5810203631292435
        let m = mde_seeds(0.1, 2, 0.05, 2, 0.05, 0.8).unwrap();
        assert!((m.mde - 0.581_020_363_129_243_5).abs() < 1e-9, "{m:?}");
        // The old ν = 2(s − 1) = 2 gave (t.ppf(.975, 2) + t.ppf(.8, 2))·se = 5.3633·0.0791 = 0.424:
        // too optimistic by the factor the issue describes.
        assert!(m.mde > 1.3 * 0.424);
    }

    #[test]
    fn gate_seed_mde_by_hand() {
        // n = 3, k = 1: ν = 2; t_{0.95,2} = 2.919985580355516, t_{0.8,2} = 1.0606601717798223
        // (scipy stats.t.ppf), sd 0.1: δ = 3.9806457521353372 · 0.1 · sqrt(4/3).
        let d = mde_drop_seeds(0.1, 3, 1, 0.05, 0.8).unwrap();
        let want = (2.919_985_580_355_516 + 1.060_660_171_779_822_3) * 0.1 * (4.0f64 / 3.0).sqrt();
        assert!((d - want).abs() < 1e-9, "{d} {want}");
        assert_eq!(mde_drop_seeds(0.1, 1, 1, 0.05, 0.8), None);
        assert_eq!(mde_drop_seeds(0.0, 3, 1, 0.05, 0.8), None);
    }
}
