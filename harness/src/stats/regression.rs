//! CI regression on success rates: is a new run's rate lower than the baseline's?
//!
//! For each method × split of the baseline (the gate) a one-sided Fisher exact test of
//! "new rate < baseline rate"; the p-values of the gate are Holm-adjusted over all its rows, so an
//! honest rerun fails with probability at most `alpha` in total, however many methods ran. Per-task
//! rows are shown for diagnosis (Holm-adjusted among themselves) but do not fail the check. A
//! method × split that the baseline has and the run lacks fails the check.
use super::fisher::fisher_less;
use crate::results::reference::{
    group_counts, Reference as Baseline, ReferenceGroup as BaselineGroup,
};
use crate::results::{Split, TrialRecord};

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
    /// One-sided Fisher p-value (new lower than baseline).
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

/// A gate row's design: (method, split, baseline (successes, trials), new trials, minimum
/// detectable drop).
pub type RowMde = (String, Split, (u64, u64), u64, Option<f64>);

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
    /// [`super::power::mde_drop`] of the baseline's counts and the run's trial count (the
    /// baseline's when the run lacks the row). `None` = no drop is detectable.
    pub fn mde(&self, power: f64) -> Vec<RowMde> {
        let level = self.row_level();
        self.gate
            .iter()
            .map(|r| {
                let n1 = r.new.map_or(r.base.1, |n| n.1);
                let d = super::power::mde_drop(r.base.0, r.base.1, n1, level, power);
                (r.method.clone(), r.split, r.base, n1, d)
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

fn compare(groups: &[&BaselineGroup], new: &[BaselineGroup], alpha: f64) -> Vec<RegressionRow> {
    let mut rows: Vec<RegressionRow> = groups
        .iter()
        .map(|g| {
            let n = new
                .iter()
                .find(|h| h.method == g.method && h.split == g.split && h.task == g.task)
                .map(|h| (h.successes, h.trials));
            let p = n.and_then(|(s, t)| fisher_less(s, t, g.successes, g.trials));
            RegressionRow {
                method: g.method.clone(),
                split: g.split,
                task: g.task.clone(),
                base: (g.successes, g.trials),
                new: n,
                p,
                p_adj: None,
                status: if n.is_some() {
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
pub fn check(baseline: &Baseline, trials: &[TrialRecord], alpha: f64) -> RegressionReport {
    let new = group_counts(trials);
    let gate: Vec<&BaselineGroup> = baseline
        .groups
        .iter()
        .filter(|g| g.task.is_none())
        .collect();
    let tasks: Vec<&BaselineGroup> = baseline
        .groups
        .iter()
        .filter(|g| g.task.is_some())
        .collect();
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
}
