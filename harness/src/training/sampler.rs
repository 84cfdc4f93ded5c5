//! Which samples make up each batch: per-dataset counts |B_k| = w_k B by systematic stochastic
//! rounding (every count's expectation is exactly w_k B and the counts always sum to B), and the
//! sample indices inside each dataset, all derived from (seed, step) so that any step can be
//! replayed without replaying the ones before it (what makes resuming exact).
use crate::errors::{BenchError, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha20Rng;

/// A reproducible random stream for one purpose at one step.
pub fn step_rng(seed: u64, purpose: &str, step: u64) -> ChaCha20Rng {
    ChaCha20Rng::seed_from_u64(crate::seed::derive(&[
        "train".into(),
        seed.into(),
        purpose.into(),
        step.into(),
    ]))
}

/// Splits `batch` samples over datasets with weights `w` (on the simplex).
///
/// floor(w_k B) each, then the remaining R = B - sum floor(.) samples go to datasets by
/// systematic sampling over the fractional parts with one uniform offset u: dataset k gets one
/// more iff an integer lies in [c_{k-1} - u, c_k - u), where c_k are the cumulative fractional
/// parts. P(extra_k) = frac_k, so E|B_k| = w_k B exactly, and the sum is exactly B.
pub fn batch_counts(w: &[f64], batch: usize, rng: &mut impl Rng) -> Result<Vec<usize>> {
    if w.is_empty() {
        return Err(BenchError::invalid("weights", "no datasets"));
    }
    if w.iter().any(|x| !x.is_finite() || *x < 0.0) {
        return Err(BenchError::invalid(
            "weights",
            "negative or non-finite weight",
        ));
    }
    let total: f64 = w.iter().sum();
    if (total - 1.0).abs() > 1e-6 {
        return Err(BenchError::invalid(
            "weights",
            format!("sum to {total}, not 1"),
        ));
    }
    let exact: Vec<f64> = w.iter().map(|x| x / total * batch as f64).collect();
    let mut counts: Vec<usize> = exact.iter().map(|x| x.floor() as usize).collect();
    let assigned: usize = counts.iter().sum();
    let remainder = batch.saturating_sub(assigned);
    if remainder > 0 {
        let u: f64 = rng.gen::<f64>();
        let mut cum = 0.0f64;
        for (k, x) in exact.iter().enumerate() {
            let frac = x - x.floor();
            let lo = cum;
            cum += frac;
            // number of points u + m (m integer) in [lo, cum)
            let hits = ((cum - u).ceil() - (lo - u).ceil()).max(0.0) as usize;
            counts[k] += hits;
        }
        // Floating-point slack: make the total exact without biasing any dataset.
        let mut sum: usize = counts.iter().sum();
        while sum > batch {
            let k = (0..counts.len())
                .filter(|&k| counts[k] > exact[k].floor() as usize)
                .max_by(|&a, &b| {
                    (exact[a] - exact[a].floor()).total_cmp(&(exact[b] - exact[b].floor()))
                })
                .unwrap_or(0);
            counts[k] -= 1;
            sum -= 1;
        }
        while sum < batch {
            let k = (0..counts.len())
                .max_by(|&a, &b| {
                    (exact[a] - counts[a] as f64).total_cmp(&(exact[b] - counts[b] as f64))
                })
                .unwrap_or(0);
            counts[k] += 1;
            sum += 1;
        }
    }
    Ok(counts)
}

/// `count` indices drawn uniformly with replacement from `0..size`.
pub fn draw_indices(size: usize, count: usize, rng: &mut impl Rng) -> Vec<i64> {
    if size == 0 {
        return Vec::new();
    }
    (0..count).map(|_| rng.gen_range(0..size) as i64).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_sum_to_batch_and_expectation_is_exact() {
        let w = [0.5, 0.3, 0.15, 0.05];
        let b = 7; // w*B = 3.5, 2.1, 1.05, 0.35: every dataset has a fractional part
        let trials = 200_000;
        let mut sums = [0f64; 4];
        let mut rng = step_rng(1, "test", 0);
        for _ in 0..trials {
            let c = batch_counts(&w, b, &mut rng).unwrap();
            assert_eq!(c.iter().sum::<usize>(), b);
            for k in 0..4 {
                // never more than one above the floor, never below it
                let fl = (w[k] * b as f64).floor() as usize;
                assert!(c[k] == fl || c[k] == fl + 1, "{c:?}");
                sums[k] += c[k] as f64;
            }
        }
        for k in 0..4 {
            let mean = sums[k] / trials as f64;
            let want = w[k] * b as f64;
            // std of a Bernoulli mean over 2e5 trials <= 0.0012; allow 5 sigma
            assert!((mean - want).abs() < 0.006, "k={k} mean={mean} want={want}");
        }
    }

    #[test]
    fn integral_weights_are_deterministic() {
        let mut rng = step_rng(0, "t", 0);
        let c = batch_counts(&[0.25, 0.25, 0.5], 256, &mut rng).unwrap();
        assert_eq!(c, vec![64, 64, 128]);
    }

    #[test]
    fn same_seed_and_step_give_the_same_batch() {
        let w = [0.2, 0.7, 0.1];
        let a = batch_counts(&w, 256, &mut step_rng(5, "counts", 42)).unwrap();
        let b = batch_counts(&w, 256, &mut step_rng(5, "counts", 42)).unwrap();
        assert_eq!(a, b);
        let ia = draw_indices(1000, 50, &mut step_rng(5, "idx", 42));
        let ib = draw_indices(1000, 50, &mut step_rng(5, "idx", 42));
        assert_eq!(ia, ib);
        let ic = draw_indices(1000, 50, &mut step_rng(5, "idx", 43));
        assert_ne!(ia, ic);
        assert!(ia.iter().all(|&i| (0..1000).contains(&i)));
    }

    #[test]
    fn bad_weights_are_rejected() {
        let mut rng = step_rng(0, "t", 0);
        assert!(batch_counts(&[0.5, f64::NAN], 8, &mut rng).is_err());
        assert!(batch_counts(&[0.5, 0.6], 8, &mut rng).is_err());
        assert!(batch_counts(&[-0.5, 1.5], 8, &mut rng).is_err());
        assert!(batch_counts(&[], 8, &mut rng).is_err());
    }
}
