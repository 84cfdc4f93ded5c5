//! CI regression on success rates: is a new run's rate lower than the baseline's?
//!
//! For each method × split of the baseline (the gate) a one-sided test of "new rate < baseline
//! rate"; the p-values of the gate are Holm-adjusted over all its rows, so an honest rerun fails
//! with probability at most `alpha` in total, however many methods ran. Per-task rows are shown
//! for diagnosis (Holm-adjusted among themselves) but do not fail the check. A method × split that
//! the baseline has and the run lacks fails the check.
//!
//! # The test: against the spread between training runs
//!
//! An honest rerun retrains the policy, and a new training run's success rate differs from the
//! baseline's by the between-run spread (several points here), not only by trial noise; a
//! trial-level test (Fisher's exact on pooled trials) then raises false alarms far above α
//! (`bench regress --false-alarm` measures it). So when the baseline holds per-seed rates of
//! n ≥ 2 training seeds ([`GateTest::Seeds`]), the gate row's k ≥ 1 seeds are tested against them
//! with a one-sided two-sample t-test with pooled variance:
//! t = (b̄ − ȳ) / (s_p·sqrt(1/n + 1/k)), s_p² = ((n − 1)s_b² + (k − 1)s_y²)/(n + k − 2),
//! ν = n + k − 2, p = P(T_ν > t). With one gate seed this is the prediction-interval test of a
//! new run's rate, (b̄ − y)/(s_b·sqrt(1 + 1/n)) with n − 1 df. Pooling the variances (rather than
//! Welch) is exact under the null that is tested — an unchanged design, whose runs all have one
//! spread — and uses the baseline's df when the gate has a single seed (Welch would have none).
//! It assumes the gate run uses the baseline's trials per seed (the spread includes trial noise).
//! A baseline without per-seed rates (format 1), with one seed, or whose seeds all have the same
//! rate falls back to the one-sided Fisher exact test on pooled trials ([`GateTest::Fisher`]),
//! and says so.
use super::calibration::Rate;
use super::describe::{mean, sample_var};
use super::fisher::fisher_less;
use super::special::t_sf;
use crate::results::reference::{group_counts, Reference, ReferenceGroup};
use crate::results::{Split, TrialRecord};
use std::collections::BTreeSet;

/// Which test a row got.
#[derive(Debug, Clone, PartialEq)]
pub enum GateTest {
    /// The seed-level t-test against the baseline's between-run spread.
    Seeds {
        /// Reference seeds, gate seeds.
        n: usize,
        k: usize,
        t: f64,
        df: f64,
    },
    /// The trial-level one-sided Fisher exact test, and why the seed-level one was not possible.
    Fisher { why: &'static str },
}

/// What happened to one group.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowStatus {
    Pass,
    /// Significant drop (Holm-adjusted p < alpha).
    Drop,
    /// In the baseline, not in the run.
    Missing,
}

/// One compared group.
#[derive(Debug, Clone, PartialEq)]
pub struct RegressionRow {
    pub method: String,
    pub split: Split,
    pub task: Option<String>,
    pub base: (u64, u64),
    pub new: Option<(u64, u64)>,
    /// Per-seed rates of the baseline and the run (empty where not recorded).
    pub base_rates: Vec<f64>,
    pub new_rates: Vec<f64>,
    /// The test made; `None` when the run lacks the row.
    pub test: Option<GateTest>,
    /// One-sided p-value (new lower than baseline).
    pub p: Option<f64>,
    /// Holm-adjusted p within its family (gate rows or task rows).
    pub p_adj: Option<f64>,
    pub status: RowStatus,
}

/// The outcome of `bench regress`.
#[derive(Debug, Clone, PartialEq)]
pub struct RegressionReport {
    pub alpha: f64,
    /// Method × split rows: these decide.
    pub gate: Vec<RegressionRow>,
    /// Method × split × task rows: for diagnosis.
    pub tasks: Vec<RegressionRow>,
    /// Method × split groups in the run but not in the baseline.
    pub unbaselined: Vec<(String, Split)>,
}

/// What a gate row could detect.
#[derive(Debug, Clone, PartialEq)]
pub enum RowDesign {
    /// The trial-level Fisher gate: baseline (successes, trials), new trials, the minimum
    /// detectable drop ([`super::power::mde_drop`]; `None`: none detectable).
    Fisher {
        base: (u64, u64),
        n1: u64,
        mde: Option<f64>,
    },
    /// The seed-level gate: baseline seeds, gate seeds, the baseline's between-seed SD, the
    /// minimum detectable drop ([`super::power::mde_drop_seeds`]).
    Seeds {
        n: u64,
        k: u64,
        sd: f64,
        mde: Option<f64>,
    },
}

/// A gate row's design: method, split and what it could detect.
pub type RowMde = (String, Split, RowDesign);

impl RegressionReport {
    /// True when any gate row dropped or is missing.
    pub fn failed(&self) -> bool {
        self.gate.iter().any(|r| r.status != RowStatus::Pass)
    }

    /// The level one gate row is tested at in the worst case of Holm's procedure (it alone
    /// dropped): alpha / m, m the number of gate rows.
    pub fn row_level(&self) -> f64 {
        self.alpha / self.gate.len().max(1) as f64
    }

    /// The design's minimum detectable drop per gate row, at [`Self::row_level`] and `power`:
    /// the seed-level one where the baseline has a spread to test against, else Fisher's from
    /// the baseline's counts and the run's trial count (the baseline's when the run lacks it).
    pub fn mde(&self, power: f64) -> Vec<RowMde> {
        let level = self.row_level();
        self.gate
            .iter()
            .map(|r| {
                let sd = sample_var(&r.base_rates)
                    .map(f64::sqrt)
                    .filter(|s| *s > 0.0);
                let d = match sd {
                    Some(sd) => {
                        let n = r.base_rates.len() as u64;
                        let k = if r.new_rates.is_empty() {
                            1
                        } else {
                            r.new_rates.len() as u64
                        };
                        RowDesign::Seeds {
                            n,
                            k,
                            sd,
                            mde: super::power::mde_drop_seeds(sd, n, k, level, power),
                        }
                    }
                    None => {
                        let n1 = r.new.map_or(r.base.1, |n| n.1);
                        RowDesign::Fisher {
                            base: r.base,
                            n1,
                            mde: super::power::mde_drop(r.base.0, r.base.1, n1, level, power),
                        }
                    }
                };
                (r.method.clone(), r.split, d)
            })
            .collect()
    }
}

/// Holm step-down adjusted p-values, in input order.
pub fn holm(ps: &[f64]) -> Vec<f64> {
    let m = ps.len();
    let mut idx: Vec<usize> = (0..m).collect();
    idx.sort_by(|&a, &b| ps[a].total_cmp(&ps[b]));
    let mut out = vec![0.0; m];
    let mut running: f64 = 0.0;
    for (rank, &i) in idx.iter().enumerate() {
        let adj = ((m - rank) as f64 * ps[i]).min(1.0);
        running = running.max(adj);
        out[i] = running;
    }
    out
}

/// The one-sided seed-level test of gate rates `new` against baseline rates `base` (see the
/// module doc); `None` with fewer than 2 baseline seeds, no gate seed, or no spread at all.
pub fn seed_test(base: &[f64], new: &[f64]) -> Option<(f64, f64, f64)> {
    let (n, k) = (base.len(), new.len());
    if n < 2 || k == 0 {
        return None;
    }
    let vb = sample_var(base)?;
    let vy = sample_var(new).unwrap_or(0.0);
    let df = (n + k - 2) as f64;
    let sp2 = ((n - 1) as f64 * vb + k.saturating_sub(1) as f64 * vy) / df;
    if sp2 <= 0.0 {
        return None;
    }
    let t = (mean(base)? - mean(new)?) / (sp2.sqrt() * (1.0 / n as f64 + 1.0 / k as f64).sqrt());
    Some((t, df, t_sf(t, df)))
}

fn row_test(g: &ReferenceGroup, h: &ReferenceGroup) -> (GateTest, Option<f64>) {
    let base = g.seed_rates();
    let new = h.seed_rates();
    let why = if g.per_seed.is_empty() {
        "the baseline file has no per-seed rates (format 1)"
    } else if base.len() < 2 {
        "the baseline has one training seed, so no between-run spread"
    } else {
        "the baseline's seeds all have the same rate (no spread to test against)"
    };
    match seed_test(&base, &new) {
        Some((t, df, p)) => (
            GateTest::Seeds {
                n: base.len(),
                k: new.len(),
                t,
                df,
            },
            Some(p),
        ),
        None => (
            GateTest::Fisher { why },
            fisher_less(h.successes, h.trials, g.successes, g.trials),
        ),
    }
}

fn compare(groups: &[&ReferenceGroup], new: &[ReferenceGroup], alpha: f64) -> Vec<RegressionRow> {
    let mut rows: Vec<RegressionRow> = groups
        .iter()
        .map(|g| {
            let h = new
                .iter()
                .find(|h| h.method == g.method && h.split == g.split && h.task == g.task);
            let (test, p) = match h {
                Some(h) => {
                    let (t, p) = row_test(g, h);
                    (Some(t), p)
                }
                None => (None, None),
            };
            RegressionRow {
                method: g.method.clone(),
                split: g.split,
                task: g.task.clone(),
                base: (g.successes, g.trials),
                new: h.map(|h| (h.successes, h.trials)),
                base_rates: g.seed_rates(),
                new_rates: h.map_or_else(Vec::new, ReferenceGroup::seed_rates),
                test,
                p,
                p_adj: None,
                status: if h.is_some() {
                    RowStatus::Pass
                } else {
                    RowStatus::Missing
                },
            }
        })
        .collect();
    let tested: Vec<usize> = (0..rows.len()).filter(|&i| rows[i].p.is_some()).collect();
    let ps: Vec<f64> = tested.iter().filter_map(|&i| rows[i].p).collect();
    for (&i, adj) in tested.iter().zip(holm(&ps)) {
        rows[i].p_adj = Some(adj);
        if adj < alpha {
            rows[i].status = RowStatus::Drop;
        }
    }
    rows
}

/// Compares a run's trials with the baseline at level `alpha`.
pub fn check(baseline: &Reference, trials: &[TrialRecord], alpha: f64) -> RegressionReport {
    check_groups(&baseline.groups, trials, alpha)
}

/// [`check`] against baseline groups.
pub fn check_groups(
    groups: &[ReferenceGroup],
    trials: &[TrialRecord],
    alpha: f64,
) -> RegressionReport {
    let new = group_counts(trials);
    let gate: Vec<&ReferenceGroup> = groups.iter().filter(|g| g.task.is_none()).collect();
    let tasks: Vec<&ReferenceGroup> = groups.iter().filter(|g| g.task.is_some()).collect();
    let mut task_rows = compare(&tasks, &new, alpha);
    // A task missing from the run is shown but is not itself a failure (the gate row decides).
    task_rows.retain(|r| r.status != RowStatus::Missing);
    let unbaselined = new
        .iter()
        .filter(|h| h.task.is_none())
        .filter(|h| {
            !gate
                .iter()
                .any(|g| g.method == h.method && g.split == h.split)
        })
        .map(|h| (h.method.clone(), h.split))
        .collect();
    RegressionReport {
        alpha,
        gate: compare(&gate, &new, alpha),
        tasks: task_rows,
        unbaselined,
    }
}

/// The gate's false-alarm rate under honest retraining, measured on a run folder with many
/// training seeds of an unchanged design: every choice of `base_seeds` seeds as the baseline and,
/// from the rest, `gate_seeds` seeds as the gate run; the gate fails or not.
#[derive(Debug, Clone, PartialEq)]
pub struct FalseAlarm {
    /// The seed-level gate (this module's test).
    pub seed_level: Rate,
    /// The old trial-level gate (Fisher on pooled trials, the baseline's per-seed rates dropped).
    pub fisher: Rate,
    /// The seeds of the run.
    pub seeds: Vec<u64>,
}

/// All `k`-subsets of `xs`, in lexicographic order.
fn subsets(xs: &[u64], k: usize) -> Vec<Vec<u64>> {
    if k == 0 {
        return vec![vec![]];
    }
    if xs.len() < k {
        return vec![];
    }
    let mut out = Vec::new();
    for (i, &x) in xs.iter().enumerate() {
        for mut rest in subsets(&xs[i + 1..], k - 1) {
            rest.insert(0, x);
            out.push(rest);
        }
    }
    out
}

/// Measures [`FalseAlarm`] at level `alpha` (leave-k-out over all combinations). Errors (one
/// line) when the run has fewer than `base_seeds + gate_seeds` seeds or a count is 0.
pub fn false_alarm(
    trials: &[TrialRecord],
    base_seeds: usize,
    gate_seeds: usize,
    alpha: f64,
) -> Result<FalseAlarm, String> {
    let seeds: Vec<u64> = trials
        .iter()
        .map(|t| t.seed)
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    if base_seeds == 0 || gate_seeds == 0 || seeds.len() < base_seeds + gate_seeds {
        return Err(format!(
            "the run has {} training seeds ({seeds:?}); a baseline of {base_seeds} and a gate of {gate_seeds} need {} (both at least 1)",
            seeds.len(),
            base_seeds + gate_seeds
        ));
    }
    let mut out = FalseAlarm {
        seed_level: Rate::default(),
        fisher: Rate::default(),
        seeds: seeds.clone(),
    };
    for base in subsets(&seeds, base_seeds) {
        let rest: Vec<u64> = seeds
            .iter()
            .copied()
            .filter(|s| !base.contains(s))
            .collect();
        let of = |set: &[u64]| -> Vec<TrialRecord> {
            trials
                .iter()
                .filter(|t| set.contains(&t.seed))
                .cloned()
                .collect()
        };
        let groups = group_counts(&of(&base));
        let pooled: Vec<ReferenceGroup> = groups
            .iter()
            .cloned()
            .map(|mut g| {
                g.per_seed.clear();
                g
            })
            .collect();
        for gate in subsets(&rest, gate_seeds) {
            let run = of(&gate);
            out.seed_level
                .add(check_groups(&groups, &run, alpha).failed());
            out.fisher.add(check_groups(&pooled, &run, alpha).failed());
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holm_hand_computed() {
        // p = (0.01, 0.04, 0.03): sorted 0.01·3 = 0.03, 0.03·2 = 0.06, 0.04·1 → max(0.06, 0.04).
        let a = holm(&[0.01, 0.04, 0.03]);
        let want = [0.03, 0.06, 0.06];
        for (x, y) in a.iter().zip(want) {
            assert!((x - y).abs() < 1e-15, "{a:?}");
        }
    }

    #[test]
    fn seed_test_by_hand() {
        // Reference rates 0.5, 0.6, 0.7 (mean 0.6, s² = 0.01), one gate seed at 0.4:
        // t = 0.2 / (0.1·sqrt(1 + 1/3)) = sqrt(3) = 1.7320508, ν = 2, and for 2 df
        // P(T > t) = (1 − t/sqrt(t² + 2))/2 = (1 − sqrt(3/5))/2 (closed form).
        let (t, df, p) = seed_test(&[0.5, 0.6, 0.7], &[0.4]).unwrap();
        assert!((t - 3f64.sqrt()).abs() < 1e-12 && df == 2.0, "{t} {df}");
        assert!((p - (1.0 - (0.6f64).sqrt()) / 2.0).abs() < 1e-12, "{p}");
        // No spread or one baseline seed: no seed-level test.
        assert_eq!(seed_test(&[0.5, 0.5], &[0.4]), None);
        assert_eq!(seed_test(&[0.5], &[0.4]), None);
    }

    fn trials(seed: u64, succ: u64, n: u64) -> Vec<TrialRecord> {
        crate::results::fixtures::stack_trials("uniform", seed, succ, n)
    }

    #[test]
    fn retraining_spread_fails_the_old_gate_not_the_new_one() {
        // Seeds at 60, 40, 50, 70, 30 of 100: a new seed at 30% is inside the spread, so the
        // seed-level gate passes it, while Fisher on 300 pooled trials (150/300 vs 30/100)
        // calls it a drop.
        let mut t = Vec::new();
        for (s, k) in [60, 40, 50, 70, 30].into_iter().enumerate() {
            t.extend(trials(s as u64, k, 100));
        }
        let base: Vec<TrialRecord> = t.iter().filter(|x| x.seed < 3).cloned().collect();
        let gate: Vec<TrialRecord> = t.iter().filter(|x| x.seed == 4).cloned().collect();
        let groups = group_counts(&base);
        let r = check_groups(&groups, &gate, 0.05);
        assert!(!r.failed(), "{r:?}");
        assert!(matches!(
            r.gate[0].test,
            Some(GateTest::Seeds { n: 3, k: 1, .. })
        ));
        let mut old = groups.clone();
        old.iter_mut().for_each(|g| g.per_seed.clear());
        let r = check_groups(&old, &gate, 0.05);
        assert!(r.failed());
        assert!(
            matches!(r.gate[0].test, Some(GateTest::Fisher { why }) if why.contains("format 1"))
        );
        // All combinations: C(5,3)·C(2,1) = 20.
        let fa = false_alarm(&t, 3, 1, 0.05).unwrap();
        assert_eq!((fa.seed_level.n, fa.fisher.n), (20, 20));
        assert!(fa.fisher.hits > fa.seed_level.hits, "{fa:?}");
        let e = false_alarm(&t, 5, 1, 0.05).unwrap_err();
        assert!(
            e.contains("5 training seeds") && e.contains("need 6"),
            "{e}"
        );
        assert_eq!(
            subsets(&[1, 2, 3], 2),
            vec![vec![1, 2], vec![1, 3], vec![2, 3]]
        );
    }
}
