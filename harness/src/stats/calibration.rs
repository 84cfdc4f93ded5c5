//! A/A calibration: how often are two samples of *one* recipe marked different?
//!
//! Two tests are measured at the same level α on the same A/A data:
//! - the seed-level marks of Table 1 ([`super::verdict`]: Welch over per-seed rates), and
//! - the old pooled-trial exact paired test ([`super::paired`]: McNemar on the discordant pairs of
//!   the common episodes, pooled over seeds), which is about "these trained policies".
//!
//! Two sources of A/A data:
//! - [`synthetic`]: both methods from one distribution. Per cell and side, each training run k
//!   draws its success probability p_k = clip(p + N(0, between_sd²), 0, 1); each of its trials
//!   succeeds with p_k (independently); trial i of A's run k and trial i of B's run k form a pair.
//! - [`split_seeds`]: a real run folder with many seeds of one method; its seeds are shuffled and
//!   split into two disjoint groups of `group` seeds, relabelled A and B (A's k-th seed and B's
//!   k-th seed play one training seed, so the pairs are the same episodes, as in a real
//!   comparison), and every Table 1 cell (task × split) and split average is tested; repeated.
use super::aggregate::Analysis;
use super::paired::{sign_test, PairCounts};
use super::welch::welch;
use super::wilson::{wilson, Interval};
use crate::results::{Split, TrialRecord};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeSet;

/// Rejections out of tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rate {
    pub hits: u64,
    pub n: u64,
}

impl Rate {
    pub fn rate(&self) -> f64 {
        self.hits as f64 / self.n.max(1) as f64
    }

    /// 95% Wilson interval of the rate; `None` with no test.
    pub fn wilson95(&self) -> Option<Interval> {
        wilson(self.hits, self.n, 0.95)
    }

    pub(crate) fn add(&mut self, hit: bool) {
        self.hits += u64::from(hit);
        self.n += 1;
    }
}

/// The false-positive rates of one A/A experiment.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AaResult {
    /// Seed-level marks (Welch over per-seed rates), over the comparisons it could test.
    pub seed_level: Rate,
    /// Comparisons the seed-level test could not make (n/a: too few seeds, zero variance).
    pub seed_level_na: u64,
    /// The pooled-trial exact paired test, over the comparisons with a discordant pair or more.
    pub pooled: Rate,
    /// Distinct A/B seed splits drawn ([`split_seeds`] only).
    pub distinct_splits: usize,
}

/// The design of a synthetic A/A experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct Synthetic {
    /// Mean success probability of a training run.
    pub p: f64,
    /// SD of a run's success probability around `p` (the between-run spread).
    pub between_sd: f64,
    /// Training seeds per side.
    pub seeds: usize,
    /// Trials per seed and cell.
    pub trials: u64,
    /// Independent cells per repetition (Table 1 has 12 per split pair: 5 tasks + average, ×2).
    pub cells: usize,
    pub reps: usize,
    /// RNG seed (same seed, same rates).
    pub seed: u64,
    pub alpha: f64,
}

/// One standard normal draw (Box–Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Runs a synthetic A/A experiment (see the module doc).
pub fn synthetic(cfg: &Synthetic) -> AaResult {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut out = AaResult::default();
    for _ in 0..cfg.reps {
        for _ in 0..cfg.cells {
            let mut rates = [Vec::new(), Vec::new()];
            let mut pairs = PairCounts::default();
            for _ in 0..cfg.seeds {
                let pa = (cfg.p + cfg.between_sd * normal(&mut rng)).clamp(0.0, 1.0);
                let pb = (cfg.p + cfg.between_sd * normal(&mut rng)).clamp(0.0, 1.0);
                let (mut sa, mut sb) = (0u64, 0u64);
                for _ in 0..cfg.trials {
                    let a = rng.gen::<f64>() < pa;
                    let b = rng.gen::<f64>() < pb;
                    sa += u64::from(a);
                    sb += u64::from(b);
                    pairs.add(a, b);
                }
                rates[0].push(sa as f64 / cfg.trials as f64);
                rates[1].push(sb as f64 / cfg.trials as f64);
            }
            match welch(&rates[0], &rates[1]).p() {
                Some(p) => out.seed_level.add(p < cfg.alpha),
                None => out.seed_level_na += 1,
            }
            if pairs.a_wins + pairs.b_wins > 0 {
                out.pooled
                    .add(sign_test(pairs.a_wins, pairs.b_wins) < cfg.alpha);
            }
        }
    }
    out
}

/// The design of an A/A experiment on a real run folder.
#[derive(Debug, Clone, PartialEq)]
pub struct SplitSeeds {
    /// The method whose seeds are split.
    pub method: String,
    /// Seeds per group (two disjoint groups; the run needs at least 2 × group seeds).
    pub group: usize,
    pub reps: usize,
    pub seed: u64,
    pub alpha: f64,
}

/// Runs an A/A experiment on a run's trials (see the module doc). Errors (one line) when the
/// method did not run or has fewer than 2 × group seeds.
pub fn split_seeds(trials: &[TrialRecord], cfg: &SplitSeeds) -> Result<AaResult, String> {
    let mine: Vec<&TrialRecord> = trials
        .iter()
        .filter(|t| t.method == cfg.method && t.fault.is_none())
        .collect();
    let seeds: Vec<u64> = mine
        .iter()
        .map(|t| t.seed)
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    if seeds.is_empty() {
        return Err(format!("method {} has no trials in this run", cfg.method));
    }
    if cfg.group == 0 || seeds.len() < 2 * cfg.group {
        return Err(format!(
            "method {} has {} seeds ({:?}); two groups of {} need {}",
            cfg.method,
            seeds.len(),
            seeds,
            cfg.group,
            2 * cfg.group
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut out = AaResult::default();
    let mut splits = BTreeSet::new();
    for _ in 0..cfg.reps {
        let mut s = seeds.clone();
        s.shuffle(&mut rng);
        let (ga, gb) = (&s[..cfg.group], &s[cfg.group..2 * cfg.group]);
        let (mut ka, mut kb) = (ga.to_vec(), gb.to_vec());
        ka.sort_unstable();
        kb.sort_unstable();
        splits.insert(if ka < kb { (ka, kb) } else { (kb, ka) });
        let relabel: Vec<TrialRecord> = mine
            .iter()
            .filter_map(|t| {
                let (name, k) = if let Some(k) = ga.iter().position(|&x| x == t.seed) {
                    ("A", k)
                } else {
                    ("B", gb.iter().position(|&x| x == t.seed)?)
                };
                let mut r = (*t).clone();
                r.method = name.into();
                r.seed = k as u64;
                Some(r)
            })
            .collect();
        let a = Analysis::new(&relabel, &[], &[], "B");
        for split in Split::ALL {
            let mut tasks: Vec<Option<&str>> = a.tasks.iter().map(|t| Some(t.as_str())).collect();
            tasks.push(None);
            for task in tasks {
                let v = match task {
                    Some(t) => a.verdict_cell("A", t, split),
                    None => a.verdict_avg("A", split),
                };
                let Some(v) = v else { continue };
                match v.p() {
                    Some(p) => out.seed_level.add(p < cfg.alpha),
                    None => out.seed_level_na += 1,
                }
                if let Some(c) = a.paired_vs_baseline("A", task, split) {
                    if c.a_wins + c.b_wins > 0 {
                        out.pooled.add(c.p() < cfg.alpha);
                    }
                }
            }
        }
    }
    out.distinct_splits = splits.len();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(seeds: usize, sd: f64) -> Synthetic {
        Synthetic {
            p: 0.5,
            between_sd: sd,
            seeds,
            trials: 50,
            cells: 12,
            reps: 400,
            seed: 2026,
            alpha: 0.05,
        }
    }

    #[test]
    fn seed_level_marks_hold_alpha_and_the_pooled_test_does_not() {
        // 4,800 A/A comparisons at 5 seeds and a between-run SD of 0.1: the Welch marks flag
        // within 1.5 points of 5% (binomial SE at 4,800 tests: 0.3 points), the pooled paired
        // test several times more (the issue measured 17% with today's marks at 2 seeds).
        let r = synthetic(&cfg(5, 0.1));
        assert_eq!(r.seed_level.n + r.seed_level_na, 4800);
        assert!(
            (r.seed_level.rate() - 0.05).abs() < 0.015,
            "seed-level FPR {}",
            r.seed_level.rate()
        );
        assert!(r.pooled.rate() > 0.15, "pooled FPR {}", r.pooled.rate());
        // Without a between-run spread both tests are valid: the pooled test is then near α
        // (exact, so at most α up to sampling error).
        let r0 = synthetic(&cfg(5, 0.0));
        assert!(
            r0.pooled.rate() < 0.065,
            "pooled FPR at sd 0: {}",
            r0.pooled.rate()
        );
        // Deterministic.
        assert_eq!(synthetic(&cfg(3, 0.1)), synthetic(&cfg(3, 0.1)));
    }

    fn rec(method: &str, seed: u64, trial: u64, success: bool) -> TrialRecord {
        TrialRecord {
            method: method.into(),
            seed,
            task: "stack".into(),
            embodiment: "Panda".into(),
            split: Split::Seen,
            trial,
            trial_seed: trial,
            success,
            steps: 1,
            ret: 0.0,
            wall_s: 0.0,
            progress: 0.0,
            error: None,
            fault: None,
        }
    }

    #[test]
    fn split_seeds_tests_every_cell_and_names_too_few_seeds() {
        // 4 seeds of uniform, 10 trials each; seed s succeeds on trials < 2 + 2s.
        let mut t = Vec::new();
        for s in 0..4u64 {
            for i in 0..10 {
                t.push(rec("uniform", s, i, i < 2 + 2 * s));
            }
        }
        let c = SplitSeeds {
            method: "uniform".into(),
            group: 2,
            reps: 30,
            seed: 1,
            alpha: 0.05,
        };
        let r = split_seeds(&t, &c).unwrap();
        // One task + the average per rep, seen split only: 2 comparisons per rep.
        assert_eq!(r.seed_level.n + r.seed_level_na, 60);
        // {0,1} vs {2,3}, {0,2} vs {1,3}, {0,3} vs {1,2}.
        assert_eq!(r.distinct_splits, 3);
        let e = split_seeds(
            &t,
            &SplitSeeds {
                group: 3,
                ..c.clone()
            },
        )
        .unwrap_err();
        assert!(e.contains("4 seeds") && e.contains("need 6"), "{e}");
        let e = split_seeds(
            &t,
            &SplitSeeds {
                method: "x".into(),
                ..c
            },
        )
        .unwrap_err();
        assert!(e.contains("no trials"), "{e}");
    }
}
