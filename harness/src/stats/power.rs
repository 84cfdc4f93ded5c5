//! Minimum detectable effects: which gaps a run of this design could have resolved.
use super::special::{normal_ppf, t_ppf};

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

fn valid_level(x: f64) -> bool {
    x > 0.0 && x < 1.0
}

#[cfg(test)]
mod tests {
    use super::*;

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
