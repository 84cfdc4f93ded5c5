//! From trial records to the paper's table cells: per method × task × split, the success rate of
//! every seed, mean ± std over seeds, a 95% Wilson interval over all trials, averages over tasks,
//! Welch's test of every method against the baseline (`uniform`) over seeds, and the exact
//! paired test (McNemar) on the true pairs of common evaluation episodes, pooled over seeds.
use super::describe::{mean, sample_std};
use super::paired::{self, PairCounts};
use super::verdict::{self, SeedVerdict};
use super::welch::{welch, WelchOutcome};
use super::wilson::{wilson, Interval};
use crate::results::{pool_trials, Split, TrialRecord};
use std::collections::{BTreeMap, BTreeSet};

/// Trials of one seed in a cell, pooled over the split's embodiments.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedCount {
    pub seed: u64,
    pub successes: u64,
    pub trials: u64,
}

impl SeedCount {
    pub fn rate(&self) -> f64 {
        self.successes as f64 / self.trials as f64
    }
}

/// Mean ± std over seeds and the pooled Wilson interval of a set of per-seed rates.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedStats {
    /// (seed, rate) in seed order.
    pub rates: Vec<(u64, f64)>,
    pub mean: f64,
    /// Sample std over seeds; `None` with one seed.
    pub std: Option<f64>,
    pub successes: u64,
    pub trials: u64,
    /// 95% Wilson interval over all trials pooled.
    pub wilson: Interval,
}

impl SeedStats {
    fn from_rates(rates: Vec<(u64, f64)>, successes: u64, trials: u64) -> Option<SeedStats> {
        let xs: Vec<f64> = rates.iter().map(|r| r.1).collect();
        Some(SeedStats {
            mean: mean(&xs)?,
            std: sample_std(&xs),
            wilson: wilson(successes, trials, 0.95)?,
            rates,
            successes,
            trials,
        })
    }

    pub fn values(&self) -> Vec<f64> {
        self.rates.iter().map(|r| r.1).collect()
    }
}

/// One table cell: method × task × split.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    pub method: String,
    pub task: String,
    pub split: Split,
    pub per_seed: Vec<SeedCount>,
    pub stats: SeedStats,
}

/// A method's average over tasks for one split.
#[derive(Debug, Clone, PartialEq)]
pub struct Average {
    pub method: String,
    pub split: Split,
    /// Tasks averaged over.
    pub tasks: Vec<String>,
    /// Per-seed averages over `tasks`, only for seeds that ran every one of them.
    pub stats: SeedStats,
    /// Seeds left out of the per-seed average because they lack a task.
    pub incomplete_seeds: Vec<u64>,
}

/// Every cell and average of a set of trials.
#[derive(Debug, Clone)]
pub struct Analysis {
    pub baseline: String,
    pub methods: Vec<String>,
    pub tasks: Vec<String>,
    pub cells: BTreeMap<(String, String, Split), Cell>,
    pub averages: BTreeMap<(String, Split), Average>,
    /// Number of distinct seeds and trials per seed-cell seen (for the design line).
    pub seeds_per_method: BTreeMap<String, usize>,
    /// True pairs of every method against the baseline per (method, task, split) and, with
    /// the task `None`, pooled over the split's tasks.
    pub paired: BTreeMap<(String, Option<String>, Split), PairCounts>,
    /// Methods whose trials were taken from the baseline cache (Table 1 says "reused").
    pub reused: BTreeSet<String>,
    /// Said in Table 1's header when the strategies used a fallback β̂ (not measured on the
    /// corpus).
    pub beta_fallback: Option<String>,
}

impl Analysis {
    /// Builds the analysis. `method_order` and `task_order` give the display order; methods or
    /// tasks in the trials but not in the orders are appended sorted.
    pub fn new(
        trials: &[TrialRecord],
        method_order: &[String],
        task_order: &[String],
        baseline: &str,
    ) -> Analysis {
        type Key = (String, String, Split);
        let mut counts: BTreeMap<Key, BTreeMap<u64, (u64, u64)>> = BTreeMap::new();
        let mut present_m = BTreeSet::new();
        let mut present_t = BTreeSet::new();
        let pooled = pool_trials(trials, |t| {
            vec![(t.method.clone(), t.task.clone(), t.split, t.seed)]
        });
        for ((method, task, split, seed), c) in pooled {
            present_m.insert(method.clone());
            present_t.insert(task.clone());
            counts
                .entry((method, task, split))
                .or_default()
                .insert(seed, (c.successes, c.trials));
        }
        let methods = order(method_order, &present_m);
        let tasks = order(task_order, &present_t);
        let mut cells = BTreeMap::new();
        for (key, seeds) in counts {
            let per_seed: Vec<SeedCount> = seeds
                .iter()
                .map(|(&seed, &(s, n))| SeedCount {
                    seed,
                    successes: s,
                    trials: n,
                })
                .collect();
            let rates = per_seed.iter().map(|c| (c.seed, c.rate())).collect();
            let s: u64 = per_seed.iter().map(|c| c.successes).sum();
            let n: u64 = per_seed.iter().map(|c| c.trials).sum();
            if let Some(stats) = SeedStats::from_rates(rates, s, n) {
                cells.insert(
                    key.clone(),
                    Cell {
                        method: key.0,
                        task: key.1,
                        split: key.2,
                        per_seed,
                        stats,
                    },
                );
            }
        }
        let mut averages = BTreeMap::new();
        let mut seeds_per_method = BTreeMap::new();
        for m in &methods {
            let mut all_seeds = BTreeSet::new();
            for split in Split::ALL {
                let mine: Vec<&Cell> = tasks
                    .iter()
                    .filter_map(|t| cells.get(&(m.clone(), t.clone(), split)))
                    .collect();
                if mine.is_empty() {
                    continue;
                }
                let seeds: BTreeSet<u64> = mine
                    .iter()
                    .flat_map(|c| c.per_seed.iter().map(|s| s.seed))
                    .collect();
                all_seeds.extend(seeds.iter().copied());
                let mut rates = Vec::new();
                let mut incomplete = Vec::new();
                for &seed in &seeds {
                    let r: Vec<f64> = mine
                        .iter()
                        .filter_map(|c| c.per_seed.iter().find(|s| s.seed == seed))
                        .map(SeedCount::rate)
                        .collect();
                    if r.len() == mine.len() {
                        rates.push((seed, r.iter().sum::<f64>() / r.len() as f64));
                    } else {
                        incomplete.push(seed);
                    }
                }
                let s = mine.iter().map(|c| c.stats.successes).sum();
                let n = mine.iter().map(|c| c.stats.trials).sum();
                if let Some(stats) = SeedStats::from_rates(rates, s, n) {
                    averages.insert(
                        (m.clone(), split),
                        Average {
                            method: m.clone(),
                            split,
                            tasks: mine.iter().map(|c| c.task.clone()).collect(),
                            stats,
                            incomplete_seeds: incomplete,
                        },
                    );
                }
            }
            seeds_per_method.insert(m.clone(), all_seeds.len());
        }
        let paired = paired_vs(trials, baseline, &tasks);
        Analysis {
            baseline: baseline.to_string(),
            methods,
            tasks,
            cells,
            averages,
            seeds_per_method,
            paired,
            reused: BTreeSet::new(),
            beta_fallback: None,
        }
    }

    /// The exact paired test of `method` against the baseline on one task (`Some(task)`) or
    /// pooled over the split's tasks (`None`); `None` for the baseline itself or with no pair.
    pub fn paired_vs_baseline(
        &self,
        method: &str,
        task: Option<&str>,
        split: Split,
    ) -> Option<PairCounts> {
        if method == self.baseline {
            return None;
        }
        self.paired
            .get(&(method.to_string(), task.map(str::to_string), split))
            .copied()
            .filter(|c| c.pairs() > 0)
    }

    pub fn cell(&self, method: &str, task: &str, split: Split) -> Option<&Cell> {
        self.cells
            .get(&(method.to_string(), task.to_string(), split))
    }

    pub fn average(&self, method: &str, split: Split) -> Option<&Average> {
        self.averages.get(&(method.to_string(), split))
    }

    /// Welch's test of `method` against the baseline on one task's per-seed rates; `None` for the
    /// baseline itself or when either side did not run.
    pub fn vs_baseline_cell(&self, method: &str, task: &str, split: Split) -> Option<WelchOutcome> {
        if method == self.baseline {
            return None;
        }
        let a = self.cell(method, task, split)?;
        let b = self.cell(&self.baseline, task, split)?;
        Some(welch(&a.stats.values(), &b.stats.values()))
    }

    /// Welch's test of `method` against the baseline on the per-seed averages over tasks.
    pub fn vs_baseline_avg(&self, method: &str, split: Split) -> Option<WelchOutcome> {
        if method == self.baseline {
            return None;
        }
        let a = self.average(method, split)?;
        let b = self.average(&self.baseline, split)?;
        Some(welch(&a.stats.values(), &b.stats.values()))
    }
}

impl Analysis {
    /// The seed-level verdict ([`super::verdict`]) of `method` against the baseline on one task;
    /// `None` for the baseline itself or when either side did not run.
    pub fn verdict_cell(&self, method: &str, task: &str, split: Split) -> Option<SeedVerdict> {
        if method == self.baseline {
            return None;
        }
        let a = self.cell(method, task, split)?;
        let b = self.cell(&self.baseline, task, split)?;
        Some(verdict::cell(&a.stats.values(), &b.stats.values()))
    }

    /// The seed-level verdict of `method` against the baseline on the split's average: the test
    /// on the per-seed averages over tasks, the probability of improvement averaged over the
    /// tasks both sides ran.
    pub fn verdict_avg(&self, method: &str, split: Split) -> Option<SeedVerdict> {
        if method == self.baseline {
            return None;
        }
        let a = self.average(method, split)?;
        let b = self.average(&self.baseline, split)?;
        let tasks: Vec<(Vec<f64>, Vec<f64>)> = a
            .tasks
            .iter()
            .filter_map(|t| {
                let x = self.cell(method, t, split)?;
                let y = self.cell(&self.baseline, t, split)?;
                Some((x.stats.values(), y.stats.values()))
            })
            .collect();
        Some(verdict::average(
            &a.stats.values(),
            &b.stats.values(),
            &tasks,
        ))
    }

    /// The best of `methods` on one task (`Some(task)`) or the average (`None`) by the
    /// seed-level test ([`verdict::separated_best`]); `None` when no row is separated.
    pub fn best(&self, methods: &[String], task: Option<&str>, split: Split) -> Option<String> {
        let rows: Vec<(String, Vec<f64>)> = methods
            .iter()
            .filter_map(|m| {
                let v = match task {
                    Some(t) => self.cell(m, t, split)?.stats.values(),
                    None => self.average(m, split)?.stats.values(),
                };
                Some((m.clone(), v))
            })
            .collect();
        let refs: Vec<&[f64]> = rows.iter().map(|r| r.1.as_slice()).collect();
        verdict::separated_best(&refs).map(|i| rows[i].0.clone())
    }
}

/// Pair counts of every method against `baseline`, per task and pooled over `tasks` per split.
fn paired_vs(
    trials: &[TrialRecord],
    baseline: &str,
    tasks: &[String],
) -> BTreeMap<(String, Option<String>, Split), PairCounts> {
    type Group<'t> = BTreeMap<(&'t str, &'t str, Split), Vec<&'t TrialRecord>>;
    let mut by: Group = BTreeMap::new();
    for t in trials {
        by.entry((t.method.as_str(), t.task.as_str(), t.split))
            .or_default()
            .push(t);
    }
    let mut out: BTreeMap<(String, Option<String>, Split), PairCounts> = BTreeMap::new();
    for (&(m, task, split), mine) in &by {
        if m == baseline {
            continue;
        }
        let Some(base) = by.get(&(baseline, task, split)) else {
            continue;
        };
        let c = paired::count(mine.iter().copied(), base.iter().copied());
        out.insert((m.to_string(), Some(task.to_string()), split), c);
        if tasks.iter().any(|t| t == task) {
            let avg = out.entry((m.to_string(), None, split)).or_default();
            avg.a_wins += c.a_wins;
            avg.b_wins += c.b_wins;
            avg.ties += c.ties;
        }
    }
    out
}

fn order(preferred: &[String], present: &BTreeSet<String>) -> Vec<String> {
    let mut out: Vec<String> = preferred
        .iter()
        .filter(|m| present.contains(*m))
        .cloned()
        .collect();
    for m in present {
        if !out.contains(m) {
            out.push(m.clone());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trials(
        method: &str,
        seed: u64,
        task: &str,
        split: Split,
        succ: u64,
        n: u64,
    ) -> Vec<TrialRecord> {
        (0..n)
            .map(|i| TrialRecord {
                method: method.into(),
                seed,
                task: task.into(),
                embodiment: if split == Split::Seen {
                    "Panda"
                } else {
                    "UR5e"
                }
                .into(),
                split,
                trial: i,
                trial_seed: i,
                success: i < succ,
                steps: 1,
                ret: 0.0,
                wall_s: 0.0,
                progress: if i < succ { 1.0 } else { 0.25 },
                error: None,
                fault: None,
            })
            .collect()
    }

    #[test]
    fn cells_and_averages_match_hand_values() {
        let mut t = Vec::new();
        // uniform: stack 2/10, 4/10 ; drawer 6/10, 6/10 (seen)
        t.extend(trials("uniform", 0, "stack", Split::Seen, 2, 10));
        t.extend(trials("uniform", 1, "stack", Split::Seen, 4, 10));
        t.extend(trials("uniform", 0, "drawer", Split::Seen, 6, 10));
        t.extend(trials("uniform", 1, "drawer", Split::Seen, 6, 10));
        t.extend(trials("pyramidmix", 0, "stack", Split::Seen, 8, 10));
        let a = Analysis::new(&t, &[], &["drawer".into(), "stack".into()], "uniform");
        assert_eq!(a.tasks, ["drawer", "stack"]);
        let c = a.cell("uniform", "stack", Split::Seen).unwrap();
        assert!((c.stats.mean - 0.3).abs() < 1e-15);
        assert!((c.stats.std.unwrap() - (0.02f64).sqrt()).abs() < 1e-15);
        assert_eq!((c.stats.successes, c.stats.trials), (6, 20));
        let avg = a.average("uniform", Split::Seen).unwrap();
        // per-seed averages: (0.2+0.6)/2 = 0.4, (0.4+0.6)/2 = 0.5
        assert_eq!(avg.stats.rates, vec![(0, 0.4), (1, 0.5)]);
        // pyramidmix ran one seed: no test, and the reason is given.
        let w = a
            .vs_baseline_cell("pyramidmix", "stack", Split::Seen)
            .unwrap();
        assert!(matches!(w, WelchOutcome::NotTested { .. }));
        assert!(a
            .vs_baseline_cell("uniform", "stack", Split::Seen)
            .is_none());
        assert!(a.average("uniform", Split::Unseen).is_none());
    }

    #[test]
    fn paired_counts_per_cell_and_pooled_over_tasks() {
        let mut t = Vec::new();
        // Trial i succeeds iff i < succ, on episode i: uniform stack 2/10 vs pyramidmix 8/10
        // gives 6 discordant pairs won by pyramidmix (trials 2..8) and none by uniform.
        t.extend(trials("uniform", 0, "stack", Split::Seen, 2, 10));
        t.extend(trials("pyramidmix", 0, "stack", Split::Seen, 8, 10));
        // drawer: 7/10 vs 4/10: 3 discordant pairs won by uniform.
        t.extend(trials("uniform", 0, "drawer", Split::Seen, 7, 10));
        t.extend(trials("pyramidmix", 0, "drawer", Split::Seen, 4, 10));
        // seed 1 of pyramidmix has no uniform partner: no pair.
        t.extend(trials("pyramidmix", 1, "drawer", Split::Seen, 10, 10));
        let a = Analysis::new(&t, &[], &["drawer".into(), "stack".into()], "uniform");
        let s = a
            .paired_vs_baseline("pyramidmix", Some("stack"), Split::Seen)
            .unwrap();
        assert_eq!((s.a_wins, s.b_wins, s.ties), (6, 0, 4));
        assert!((s.p() - 2.0 / 64.0).abs() < 1e-12, "2 * 2^-6");
        let d = a
            .paired_vs_baseline("pyramidmix", Some("drawer"), Split::Seen)
            .unwrap();
        assert_eq!((d.a_wins, d.b_wins, d.pairs()), (0, 3, 10));
        let avg = a
            .paired_vs_baseline("pyramidmix", None, Split::Seen)
            .unwrap();
        assert_eq!((avg.a_wins, avg.b_wins, avg.pairs()), (6, 3, 20));
        assert!(a.paired_vs_baseline("uniform", None, Split::Seen).is_none());
        assert!(a
            .paired_vs_baseline("pyramidmix", None, Split::Unseen)
            .is_none());
    }
}
