//! The Wilson score interval for a binomial proportion.
use super::special::normal_ppf;

/// A two-sided confidence interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }
}

/// The Wilson score interval for `successes` out of `trials` at confidence `level` (e.g. 0.95);
/// `None` when there are no trials or the level is not in (0, 1).
pub fn wilson(successes: u64, trials: u64, level: f64) -> Option<Interval> {
    if trials == 0 || successes > trials || !(level > 0.0 && level < 1.0) {
        return None;
    }
    let z = normal_ppf(0.5 + level / 2.0);
    Some(wilson_z(successes, trials, z))
}

/// The Wilson interval for a given normal quantile z.
pub fn wilson_z(successes: u64, trials: u64, z: f64) -> Interval {
    let n = trials as f64;
    let p = successes as f64 / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    Interval {
        lo: (centre - half).max(0.0),
        hi: (centre + half).min(1.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_or_nothing_has_closed_forms() {
        // k = 0: lo = 0, hi = z²/(n + z²); k = n: mirror image.
        let z = 1.959_963_984_540_054;
        let i = wilson_z(0, 10, z);
        assert!(i.lo.abs() < 1e-15);
        assert!((i.hi - z * z / (10.0 + z * z)).abs() < 1e-14);
        let j = wilson_z(10, 10, z);
        assert!((j.lo - 10.0 / (10.0 + z * z)).abs() < 1e-14);
        assert!((j.hi - 1.0).abs() < 1e-15);
        assert!(wilson(1, 0, 0.95).is_none());
        assert!(wilson(5, 3, 0.95).is_none());
    }
}
