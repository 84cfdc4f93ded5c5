//! The seed-level verdict: is a mixture *recipe* better than Uniform, judged across training runs?
//!
//! # The unit of replication is the training run
//!
//! A cell of Table 1 holds, per method, one success rate per training seed (trials pooled over the
//! split's robots). Trials of one trained policy are not independent replications of the method:
//! they share the network, so a test whose unit is the trial (the exact paired test of
//! [`super::paired`], pooled over seeds) answers "do *these trained policies* differ on these
//! episodes?" and flags far more than α of A/A comparisons once runs differ (`bench stats aa`
//! measures it: about 23% at α = 0.05 for a between-run SD of 0.1 in success probability, 2–5
//! seeds, 50 trials). The verdict's unit is therefore the per-seed success rate.
//!
//! # The test: Welch's t over per-seed rates (the paper's own test)
//!
//! For method A against Uniform (B) with per-seed rates a₁..a_m and b₁..b_n:
//! d = ā − b̄, se² = s_a²/m + s_b²/n, t = d / se, Welch–Satterthwaite
//! ν = se⁴ / ((s_a²/m)²/(m−1) + (s_b²/n)²/(n−1)), two-sided p from Student's t with ν degrees of
//! freedom, and the 95% interval d ± t_{0.975, ν}·se — exactly scipy's
//! `ttest_ind(a, b, equal_var=False)` and its `confidence_interval(0.95)`
//! (harness/tests/stats_reference.rs checks both against numbers scipy printed). Marks: † p < 0.05,
//! ‡ p < 0.01. For the split's average, tasks are averaged within a seed first and the test runs
//! on those per-seed averages (a seed missing a task is left out of the average, as
//! [`super::aggregate::Average`] says).
//!
//! Why Welch and not a two-level (cluster) bootstrap: a per-seed rate is a mean of many Bernoulli
//! trials around the run's own success probability, so it is close to normal with a variance that
//! already contains both the between-run spread and the trial noise; Welch accounts for both
//! levels at once, needs no resampling with 2–5 clusters (where a cluster bootstrap has only
//! C(2m−1, m) distinct resamples per side and its percentile interval is badly too narrow), and
//! matches the paper. Measured with `bench stats aa` (synthetic A/A run data: p = 0.5, between-run
//! SD 0.1, 50 trials per seed, 12 cells × 500 repetitions, RNG seed 2026, α = 0.05) its
//! false-positive rate is 2.1% at 2 seeds, 3.7% at 3 and 4.4% at 5 (Wilson intervals about ±0.5
//! point): never above α, conservative at few seeds (the known behaviour of Welch's df with
//! equal true variances), while the pooled-trial paired test flags 22.6–23.2% on the same data.
//! A cluster bootstrap was not needed to hold α; the test in `calibration.rs` holds the 5-seed
//! rate to 5% ± 1.5 points. Its weakness is power, not size: with 2 seeds ν is 1–2 and only huge
//! gaps are resolved, which the report's design section states with
//! [`super::power::mde_seeds`] at the ν the test actually uses.
//!
//! Degenerate cases get no mark and say why ("n/a"): fewer than two seeds on a side (no variance),
//! or zero variance on both sides (t is 0/0 or infinite: e.g. every seed 0% on both sides).
//!
//! # Probability of improvement (rliable)
//!
//! P(X > Y) for a training run X of A and one Y of Uniform: the Mann–Whitney U over the per-seed
//! rates divided by m·n, ties counted ½ (as scipy's `mannwhitneyu(a, b).statistic / (m n)`). For the
//! average over tasks it is, as in rliable (Agarwal et al. 2021), the mean over tasks of the
//! per-task probabilities. Its 95% interval is a percentile bootstrap over training runs,
//! resampling each side's seeds independently within each task (rliable's stratified independent
//! bootstrap), [`BOOTSTRAP_RESAMPLES`] resamples from a fixed seed, so the same data give the same
//! interval.
//!
//! # "Best" (bold)
//!
//! A column's best row is the highest mean *only if* the seed-level Welch test separates it from
//! every other compared row at p < 0.05; otherwise no row is bold (the column has no winner
//! that the next set of training runs would be expected to keep).
use super::describe::{mean, sample_var};
use super::special::t_ppf;
use super::welch::{mark, welch, NotTested, WelchOutcome};
use super::wilson::Interval;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Confidence level of the difference's and the probability of improvement's intervals.
pub const LEVEL: f64 = 0.95;
/// Bootstrap resamples of the probability of improvement's interval.
pub const BOOTSTRAP_RESAMPLES: usize = 2000;
/// The bootstrap's fixed seed (determinism: same data, same interval).
pub const BOOTSTRAP_SEED: u64 = 0x5eed_1e7e1;
/// The level a column's best row must be separated from every other at.
pub const BEST_ALPHA: f64 = 0.05;

/// The one-line name of the test, as `summary.json` and the report caption state it.
pub const TEST_NAME: &str = "Welch t-test over per-seed success rates (unit: the training run), two-sided, Welch–Satterthwaite df; 95% interval of the difference from the same t";

/// Method A against the baseline B, across training runs.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedVerdict {
    /// Seeds on each side (A, B).
    pub seeds: (usize, usize),
    pub mean_a: f64,
    pub mean_b: f64,
    /// ā − b̄.
    pub diff: f64,
    /// Welch's test of the per-seed rates.
    pub test: WelchOutcome,
    /// 95% interval of the difference (Welch); `None` when not tested.
    pub ci: Option<Interval>,
    /// P(a run of A beats a run of B), ties ½; `None` when a side has no seed.
    pub poi: Option<f64>,
    /// Its 95% bootstrap interval over training runs.
    pub poi_ci: Option<Interval>,
}

impl SeedVerdict {
    pub fn p(&self) -> Option<f64> {
        self.test.p()
    }

    /// † / ‡ from the seed-level test, "" when not significant or not tested.
    pub fn mark(&self) -> &'static str {
        mark(self.p())
    }

    /// Why there is no test ("n/a: ..."), `None` when there is one.
    pub fn not_tested(&self) -> Option<&'static str> {
        match &self.test {
            WelchOutcome::NotTested { reason } => Some(match reason {
                NotTested::TooFewSeeds => "n/a: fewer than 2 seeds on a side",
                NotTested::ZeroVariance => "n/a: zero variance on both sides",
            }),
            WelchOutcome::Tested { .. } => None,
        }
    }
}

/// The Welch interval of ā − b̄ at `level`: d ± t_{(1+level)/2, ν}·se (scipy's
/// `ttest_ind(a, b, equal_var=False).confidence_interval(level)`); `None` when Welch cannot test.
pub fn welch_ci(a: &[f64], b: &[f64], level: f64) -> Option<Interval> {
    let WelchOutcome::Tested { df, .. } = welch(a, b) else {
        return None;
    };
    let (va, vb) = (sample_var(a)?, sample_var(b)?);
    let se = (va / a.len() as f64 + vb / b.len() as f64).sqrt();
    let d = mean(a)? - mean(b)?;
    let h = t_ppf(0.5 + level / 2.0, df) * se;
    Some(Interval {
        lo: d - h,
        hi: d + h,
    })
}

/// Mann–Whitney U of `a` against `b`: the number of pairs (aᵢ, bⱼ) with aᵢ > bⱼ, ties ½ (scipy's
/// `mannwhitneyu(a, b).statistic`).
pub fn mann_whitney_u(a: &[f64], b: &[f64]) -> f64 {
    let mut u = 0.0;
    for &x in a {
        for &y in b {
            if x > y {
                u += 1.0;
            } else if x == y {
                u += 0.5;
            }
        }
    }
    u
}

/// P(X > Y) = U / (m n); `None` when a side is empty.
pub fn prob_improvement(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.is_empty() || b.is_empty() {
        return None;
    }
    Some(mann_whitney_u(a, b) / (a.len() * b.len()) as f64)
}

/// The mean over tasks of the per-task P(X > Y): `tasks` holds, per task, (A's per-seed rates,
/// B's per-seed rates); `None` when any task has an empty side or there is no task.
pub fn prob_improvement_avg(tasks: &[(Vec<f64>, Vec<f64>)]) -> Option<f64> {
    if tasks.is_empty() {
        return None;
    }
    let ps: Option<Vec<f64>> = tasks.iter().map(|(a, b)| prob_improvement(a, b)).collect();
    mean(&ps?)
}

/// Percentile bootstrap interval of [`prob_improvement_avg`]: each side's seeds resampled with
/// replacement independently within each task; `None` as the point estimate is.
pub fn prob_improvement_ci(tasks: &[(Vec<f64>, Vec<f64>)], level: f64) -> Option<Interval> {
    prob_improvement_avg(tasks)?;
    let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
    let mut stats = Vec::with_capacity(BOOTSTRAP_RESAMPLES);
    let mut ra = Vec::new();
    let mut rb = Vec::new();
    for _ in 0..BOOTSTRAP_RESAMPLES {
        let mut sum = 0.0;
        for (a, b) in tasks {
            ra.clear();
            rb.clear();
            ra.extend((0..a.len()).map(|_| a[rng.gen_range(0..a.len())]));
            rb.extend((0..b.len()).map(|_| b[rng.gen_range(0..b.len())]));
            sum += mann_whitney_u(&ra, &rb) / (ra.len() * rb.len()) as f64;
        }
        stats.push(sum / tasks.len() as f64);
    }
    stats.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let i = (p * (stats.len() - 1) as f64).round() as usize;
        stats[i.min(stats.len() - 1)]
    };
    let tail = (1.0 - level) / 2.0;
    Some(Interval {
        lo: q(tail),
        hi: q(1.0 - tail),
    })
}

/// The verdict of one cell: A's and B's per-seed rates.
pub fn cell(a: &[f64], b: &[f64]) -> SeedVerdict {
    average(a, b, &[(a.to_vec(), b.to_vec())])
}

/// The verdict of an average over tasks: `a` and `b` the per-seed averages (the test and the
/// difference), `tasks` the per-task per-seed rates (the probability of improvement).
pub fn average(a: &[f64], b: &[f64], tasks: &[(Vec<f64>, Vec<f64>)]) -> SeedVerdict {
    let (ma, mb) = (mean(a).unwrap_or(f64::NAN), mean(b).unwrap_or(f64::NAN));
    SeedVerdict {
        seeds: (a.len(), b.len()),
        mean_a: ma,
        mean_b: mb,
        diff: ma - mb,
        test: welch(a, b),
        ci: welch_ci(a, b, LEVEL),
        poi: prob_improvement_avg(tasks),
        poi_ci: prob_improvement_ci(tasks, LEVEL),
    }
}

/// The index of a column's best row among `rows` (each row's per-seed rates): the highest mean,
/// only when Welch separates it from every other row with rates at p < [`BEST_ALPHA`]; `None`
/// otherwise (including a tie for the highest mean, or a single row).
pub fn separated_best(rows: &[&[f64]]) -> Option<usize> {
    let means: Vec<Option<f64>> = rows.iter().map(|r| mean(r)).collect();
    let (best, top) = means
        .iter()
        .enumerate()
        .filter_map(|(i, m)| m.map(|m| (i, m)))
        .max_by(|x, y| x.1.total_cmp(&y.1))?;
    let others: Vec<usize> = (0..rows.len())
        .filter(|&j| j != best && means[j].is_some())
        .collect();
    if others.is_empty() {
        return None;
    }
    for j in others {
        if means[j].is_some_and(|m| m >= top) {
            return None;
        }
        match welch(rows[best], rows[j]).p() {
            Some(p) if p < BEST_ALPHA => {}
            _ => return None,
        }
    }
    Some(best)
}

/// The baseline every method is judged against.
pub const BASELINE: &str = "uniform";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probability_of_improvement_by_hand() {
        // a = (0.5, 0.7), b = (0.5, 0.6, 0.4): pairs won 0.5>0.4, 0.7>all three = 4, one tie
        // (0.5 = 0.5) = ½: U = 4.5, P = 4.5 / 6.
        assert_eq!(mann_whitney_u(&[0.5, 0.7], &[0.5, 0.6, 0.4]), 4.5);
        assert_eq!(prob_improvement(&[0.5, 0.7], &[0.5, 0.6, 0.4]), Some(0.75));
        assert_eq!(prob_improvement(&[], &[0.5]), None);
        // Average over tasks: (1 + 0) / 2.
        let t = vec![(vec![0.9], vec![0.1]), (vec![0.1], vec![0.9])];
        assert_eq!(prob_improvement_avg(&t), Some(0.5));
        // Complete separation: every resample also separates, so the interval is [1, 1].
        let ci = prob_improvement_ci(&[(vec![0.8, 0.9], vec![0.1, 0.2])], 0.95).unwrap();
        assert_eq!((ci.lo, ci.hi), (1.0, 1.0));
        // The interval holds the estimate and is deterministic.
        let t = vec![(vec![0.5, 0.6, 0.4, 0.7], vec![0.45, 0.5, 0.3, 0.55])];
        let (x, y) = (
            prob_improvement_ci(&t, 0.95).unwrap(),
            prob_improvement_ci(&t, 0.95).unwrap(),
        );
        assert_eq!(x, y);
        let p = prob_improvement_avg(&t).unwrap();
        assert!(x.lo <= p && p <= x.hi && x.lo < x.hi, "{x:?} {p}");
    }

    #[test]
    fn degenerate_cases_say_na_and_carry_no_mark() {
        let v = cell(&[0.5], &[0.1, 0.2]);
        assert_eq!(v.mark(), "");
        assert!(v.not_tested().unwrap().starts_with("n/a"));
        assert!(v.ci.is_none());
        let v = cell(&[0.0, 0.0], &[1.0, 1.0]);
        assert_eq!(v.not_tested(), Some("n/a: zero variance on both sides"));
        assert_eq!(v.poi, Some(0.0));
        assert!((v.diff + 1.0).abs() < 1e-15);
    }

    #[test]
    fn the_interval_is_the_difference_plus_minus_t_times_se() {
        // a = (1, 3): mean 2, var 2; b = (0, 0, 0): var 0. se² = 2/2 = 1, ν = 1 (all on a's
        // side), t_{0.975, 1} = 12.7062047361747 (Student's t table), so 2 ± 12.706.
        let ci = welch_ci(&[1.0, 3.0], &[0.0, 0.0, 0.0], 0.95).unwrap();
        assert!(
            (ci.lo - (2.0 - 12.706_204_736_174_7)).abs() < 1e-9,
            "{ci:?}"
        );
        assert!(
            (ci.hi - (2.0 + 12.706_204_736_174_7)).abs() < 1e-9,
            "{ci:?}"
        );
    }

    #[test]
    fn best_only_when_separated_from_every_row() {
        let a = [0.80, 0.82, 0.79, 0.81];
        let b = [0.50, 0.52, 0.49, 0.51];
        let c = [0.40, 0.45, 0.42, 0.41];
        assert_eq!(separated_best(&[&b, &a, &c]), Some(1));
        // A close runner-up: the highest mean is not separated, so no best.
        let a2 = [0.80, 0.60, 0.70, 0.75];
        let b2 = [0.78, 0.58, 0.72, 0.70];
        assert_eq!(separated_best(&[&a2, &b2, &c]), None);
        // One row (nothing to separate from) or a tie: no best.
        assert_eq!(separated_best(&[&a]), None);
        assert_eq!(separated_best(&[&a, &a]), None);
        // A row with no rates does not count.
        assert_eq!(separated_best(&[&a, &[], &c]), Some(0));
    }
}
