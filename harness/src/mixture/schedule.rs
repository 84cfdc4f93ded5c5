//! Issue 29's controls: PyramidMix (static)'s Eq. (6) weights until a fixed switch step, then a
//! fixed late mixture; no gradient enters. They separate what Eq. (7)'s late collapse does
//! (docs/theory.md, finding 10): the schedule alone (the collapse's tier, or Quality-filter's
//! Tier 1, from the measured collapse step on) and the task mix alone (a tier's per-task shares
//! spread over the whole corpus without regard to quality).
use super::entry::Override;
use super::pyramidmix::PyramidMix;
use super::{
    interval_from_fraction, Mixture, MixtureInput, Strategy, StrategyConfig, TrainingSignal,
};
use crate::errors::{BenchError, Result};
use std::collections::BTreeSet;

/// The switch step as a fraction of training: the median step at which Eq. (7) first passed
/// 0.95 in the five full runs of README Table 1 (`collapse` rows of their weights.csv, commit
/// f23d08b, seeds 10–14: 3,700 / 4,000 / 3,950 / 3,900 / 3,900 of 5,000; median 3,900).
pub const SWITCH_FRACTION: f64 = 0.78;

/// The tier Eq. (7) collapsed onto in those runs (all five): Tier 3.
pub const COLLAPSE_TIER: usize = 3;

/// What the mixture switches to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Late {
    /// All mass on tier k (1-based), split over its datasets by the static within-tier shares
    /// (k = 1 with the default equal split is Quality-filter's mixture).
    Tier(usize),
    /// The quality-blind mixture of the whole corpus with tier k's per-task shares
    /// ([`task_matched`]).
    Tasks(usize),
}

/// Static until `fraction` of training, then `late`.
pub(crate) struct Schedule {
    name: &'static str,
    base: PyramidMix,
    late: Late,
    fraction: f64,
}

impl Schedule {
    pub(crate) fn boxed(name: &'static str, cfg: &StrategyConfig, late: Late) -> Box<Self> {
        Box::new(Schedule {
            name,
            base: PyramidMix::variant(name, cfg, &[Override::NoCoverage, Override::Static]),
            late,
            fraction: SWITCH_FRACTION,
        })
    }
}

/// Each task's share of the frames a mixture draws, counting a dataset's episodes as spread
/// evenly over its T tasks (the collector's rule, envs/collect/manifest.py `cells`): share_t =
/// Σ_i w_i [t ∈ tasks_i] / T_i, over the sorted task names.
pub fn task_shares(tasks: &[Vec<String>], w: &[f64]) -> (Vec<String>, Vec<f64>) {
    let names: Vec<String> = tasks
        .iter()
        .flatten()
        .cloned()
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let mut s = vec![0.0; names.len()];
    for (ts, &wi) in tasks.iter().zip(w) {
        for t in ts {
            if let Ok(j) = names.binary_search(t) {
                s[j] += wi / ts.len() as f64;
            }
        }
    }
    (names, s)
}

/// The dataset weights that give the per-task shares of `source` (dataset weights) without
/// regard to quality: from equal weights over the datasets holding no task of zero share,
/// w_i ← w_i Σ_t a_it s_t / (A w)_t with a_it = 1/T_i for each task of dataset i (EM for
/// mixture proportions). Its fixed point maximises Σ_t s_t log (A w)_t, reached at A w = s,
/// which `source` itself attains; equal weights that already have the shares stay equal.
/// Iterates until every share is within 1e-12 (geometric where every task of the source has a
/// single-task dataset, as on the default corpus; an exact match forced onto a face of the
/// simplex is reached too slowly and refused).
pub fn task_matched(tasks: &[Vec<String>], source: &[f64]) -> Result<Vec<f64>> {
    if tasks.len() != source.len() {
        return Err(BenchError::invalid(
            "tasks",
            format!(
                "{} datasets with tasks for {} weights; the task-matched mixture needs every dataset's tasks (bench weights: --tasks)",
                tasks.len(),
                source.len()
            ),
        ));
    }
    if let Some(i) = tasks.iter().position(|t| t.is_empty()) {
        return Err(BenchError::invalid(
            "tasks",
            format!("dataset {i} names no task; the task-matched mixture needs every dataset's tasks (bench weights: --tasks)"),
        ));
    }
    let (names, target) = task_shares(tasks, source);
    // A dataset holding a task the source has no share of gets 0 (weights are >= 0); the
    // source itself lies among the rest, so EM from equal weights over them reaches it.
    let mut w: Vec<f64> = tasks
        .iter()
        .map(|ts| {
            let zero = ts
                .iter()
                .any(|t| names.binary_search(t).is_ok_and(|j| target[j] <= 0.0));
            if zero {
                0.0
            } else {
                1.0
            }
        })
        .collect();
    let s: f64 = w.iter().sum();
    w.iter_mut().for_each(|x| *x /= s);
    for _ in 0..1_000_000 {
        let (names, m) = task_shares(tasks, &w);
        if m.iter().zip(&target).all(|(a, b)| (a - b).abs() < 1e-12) {
            return Ok(w);
        }
        for (wi, ts) in w.iter_mut().zip(tasks) {
            let f: f64 = ts
                .iter()
                .map(|t| {
                    let j = names.binary_search(t).unwrap_or(0);
                    if m[j] > 0.0 {
                        target[j] / m[j] / ts.len() as f64
                    } else {
                        0.0
                    }
                })
                .sum();
            *wi *= f;
        }
        let s: f64 = w.iter().sum();
        w.iter_mut().for_each(|x| *x /= s);
    }
    Err(BenchError::invalid(
        "tasks",
        "the task-matched mixture did not reach the source's task shares in 1000000 steps (it converges where every task of the source has a single-task dataset)",
    ))
}

/// The late dataset weights of `late` on the static mixture `m`.
fn late_weights(late: Late, m: &Mixture, input: &MixtureInput) -> Result<Vec<f64>> {
    let k = match late {
        Late::Tier(k) | Late::Tasks(k) => k,
    };
    if k == 0 || k > m.tiering.k || m.tiering.members[k - 1].is_empty() {
        return Err(BenchError::invalid(
            "tier",
            format!(
                "{}: Tier {k} is empty or not one of the {} tiers",
                m.strategy, m.tiering.k
            ),
        ));
    }
    let tier: Vec<f64> = m
        .tiering
        .tier_of
        .iter()
        .zip(&m.within_tier)
        .map(|(&t, &s)| if t == k { s } else { 0.0 })
        .collect();
    match late {
        Late::Tier(_) => Ok(tier),
        Late::Tasks(_) => task_matched(&input.tasks, &tier),
    }
}

impl Strategy for Schedule {
    fn name(&self) -> &str {
        self.name
    }

    fn initial_weights(&self, input: &MixtureInput) -> Result<Mixture> {
        let mut m = self.base.initial_weights(input)?;
        m.switch_to = Some(late_weights(self.late, &m, input)?);
        Ok(m)
    }

    /// One update, at the switch step (a fraction above 1/2, so it is the only one).
    fn update_interval(&self, total_steps: u64) -> Option<u64> {
        interval_from_fraction(total_steps, self.fraction)
    }

    fn update(&mut self, current: &Mixture, _signal: &TrainingSignal) -> Result<Mixture> {
        let w = current.switch_to.clone().ok_or_else(|| {
            BenchError::invalid(
                "mixture",
                format!("{}: the mixture carries no weights to switch to", self.name),
            )
        })?;
        let mut m = Mixture::from_datasets(
            self.name,
            current.tiering.clone(),
            w,
            current.alpha,
            current.mu,
        )?;
        m.switch_to.clone_from(&current.switch_to);
        Ok(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mixture::{registry, Dataset};

    fn tasks(v: &[&[&str]]) -> Vec<Vec<String>> {
        v.iter()
            .map(|t| t.iter().map(|s| s.to_string()).collect())
            .collect()
    }

    #[test]
    fn task_matched_by_hand() {
        // Single-task datasets: Tier {a, c} at 1/2 each has shares pick 1/2, drawer 1/2, stack 0;
        // from equal weights one EM step gives a, b 1/4 (pick's 1/2 over its two datasets),
        // c 1/2, d 0, and that already has the shares.
        let t = tasks(&[&["pick"], &["pick"], &["drawer"], &["stack"]]);
        let w = task_matched(&t, &[0.5, 0.0, 0.5, 0.0]).unwrap();
        for (got, want) in w.iter().zip([0.25, 0.25, 0.5, 0.0]) {
            assert!((got - want).abs() < 1e-12, "{w:?}");
        }
        // x = {pick, stack} alone has shares 1/2, 1/2; equal weights over x, y = {pick},
        // z = {stack} have them too (1/6 + 1/3 each), so they stay equal: not the source.
        let t = tasks(&[&["pick", "stack"], &["pick"], &["stack"]]);
        let w = task_matched(&t, &[1.0, 0.0, 0.0]).unwrap();
        for got in &w {
            assert!((got - 1.0 / 3.0).abs() < 1e-12, "{w:?}");
        }
        // A source that needs many EM steps still gets its shares exactly.
        let t = tasks(&[
            &["pick", "drawer"],
            &["pick"],
            &["drawer", "stack"],
            &["stack"],
        ]);
        let src = [0.7, 0.1, 0.0, 0.2];
        let w = task_matched(&t, &src).unwrap();
        let (_, want) = task_shares(&t, &src);
        let (_, got) = task_shares(&t, &w);
        for (g, s) in got.iter().zip(&want) {
            assert!((g - s).abs() < 1e-12, "{got:?} vs {want:?}");
        }
        assert!(w.iter().all(|&x| x >= 0.0) && (w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let e = task_matched(&tasks(&[&["pick"], &[]]), &[1.0, 0.0]).unwrap_err();
        assert!(e.to_string().contains("dataset 1 names no task"), "{e}");
    }

    fn corpus() -> MixtureInput {
        // Four quality levels, one dataset per K = 3 band and one more in the middle band.
        let ds = |name: &str, q: f64| Dataset {
            name: name.into(),
            quality: q,
            size: 10,
            embodiments: vec![name.into()],
            tier: None,
        };
        let mut input = MixtureInput::new(vec![
            ds("hi", 4.0),
            ds("mid1", 2.0),
            ds("mid2", 2.0),
            ds("lo", 1.0),
        ]);
        input.tasks = tasks(&[&["pick"], &["pick"], &["stack"], &["stack"]]);
        input
    }

    #[test]
    fn schedules_are_static_then_switch_once_at_78_percent() {
        let cfg = StrategyConfig::default();
        let input = corpus();
        let stat = registry::build("pyramidmix-static", &cfg)
            .unwrap()
            .initial_weights(&input)
            .unwrap();
        let qf = registry::build("quality-filter", &cfg)
            .unwrap()
            .initial_weights(&input)
            .unwrap();
        assert_eq!(stat.tiering.tier_of, [1, 2, 2, 3]);
        let late = |name: &str| {
            let mut s = registry::build(name, &cfg).unwrap();
            let m = s.initial_weights(&input).unwrap();
            // static until the switch: PyramidMix (static)'s weights
            assert_eq!(m.dataset_weights, stat.dataset_weights, "{name}");
            // one update, at round(0.78 × 5000) = 3900 (the next would be 7800)
            assert_eq!(s.update_interval(5000), Some(3900));
            s.update(&m, &TrainingSignal::default())
                .unwrap()
                .dataset_weights
        };
        assert_eq!(late("schedule-tier3"), [0.0, 0.0, 0.0, 1.0]);
        assert_eq!(late("schedule-quality-filter"), qf.dataset_weights);
        // Tier 1 = {hi}: all pick; the quality-blind mix with pick 1 spreads it over hi, mid1.
        assert_eq!(late("schedule-tasks-tier1"), [0.5, 0.5, 0.0, 0.0]);
        // Tier 3 = {lo}: all stack, over mid2 and lo.
        assert_eq!(late("schedule-tasks-tier3"), [0.0, 0.0, 0.5, 0.5]);
        let mut no_tasks = input.clone();
        no_tasks.tasks.clear();
        let e = registry::build("schedule-tasks-tier1", &cfg)
            .unwrap()
            .initial_weights(&no_tasks)
            .unwrap_err();
        assert!(e.to_string().contains("needs every dataset's tasks"), "{e}");
    }
}
