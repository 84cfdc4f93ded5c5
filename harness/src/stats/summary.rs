//! `summary.json`'s verdict: the seed-level test of [`super::verdict`] for every method against
//! Uniform on the cells of [`super::aggregate`], and the best row per column.
use super::aggregate::Analysis;
use super::verdict::{BASELINE, TEST_NAME};
use super::welch::WelchOutcome;
use super::wilson::Interval;
use crate::mixture::registry;
use crate::results::{BestEntry, PairedEntry, Split, Summary, TrialRecord, VerdictEntry};
use std::path::Path;

/// `summary.json` of a run's trials: the cells ([`crate::results::build_summary`]), and the
/// seed-level verdict of every method against Uniform and the best row per column (among the
/// methods that Table 1 shows, as the report).
pub fn summary(trials: &[TrialRecord]) -> Summary {
    let mut s = crate::results::build_summary(trials);
    let a = Analysis::new(trials, &[], &[], BASELINE);
    let table1: Vec<String> = a
        .methods
        .iter()
        .filter(|m| registry::entry(m).is_none_or(|e| e.table1))
        .cloned()
        .collect();
    let pair = |i: Option<Interval>| i.map(|i| [i.lo, i.hi]);
    for split in Split::ALL {
        let columns: Vec<Option<&str>> = a
            .tasks
            .iter()
            .map(|t| Some(t.as_str()))
            .chain(std::iter::once(None))
            .collect();
        for task in columns {
            if task.is_some_and(|t| a.cells.keys().all(|k| k.1 != t || k.2 != split)) {
                continue;
            }
            if task.is_none() && !a.averages.keys().any(|k| k.1 == split) {
                continue;
            }
            for m in &a.methods {
                let v = match task {
                    Some(t) => a.verdict_cell(m, t, split),
                    None => a.verdict_avg(m, split),
                };
                let Some(v) = v else { continue };
                let (t, df) = match v.test {
                    WelchOutcome::Tested { t, df, .. } => (Some(t), Some(df)),
                    WelchOutcome::NotTested { .. } => (None, None),
                };
                s.verdict.push(VerdictEntry {
                    method: m.clone(),
                    baseline: BASELINE.into(),
                    task: task.map(str::to_string),
                    split,
                    seeds: v.seeds.0 as u64,
                    baseline_seeds: v.seeds.1 as u64,
                    mean: v.mean_a,
                    baseline_mean: v.mean_b,
                    diff: v.diff,
                    diff_ci95: pair(v.ci),
                    t,
                    df,
                    p: v.p(),
                    mark: v.mark().into(),
                    not_tested: v.not_tested().map(str::to_string),
                    prob_improvement: v.poi,
                    prob_improvement_ci95: pair(v.poi_ci),
                    these_trained_policies: a.paired_vs_baseline(m, task, split).map(|c| {
                        PairedEntry {
                            method_wins: c.a_wins,
                            baseline_wins: c.b_wins,
                            pairs: c.pairs(),
                            p: c.p(),
                        }
                    }),
                });
            }
            s.best.push(BestEntry {
                task: task.map(str::to_string),
                split,
                method: a.best(&table1, task, split),
            });
        }
    }
    if !s.verdict.is_empty() || !s.best.is_empty() {
        s.verdict_test = Some(TEST_NAME.into());
    }
    s
}

/// Writes `summary.json` ([`summary`]) of these trial records under `run_dir`, atomically.
pub fn write_summary_of(run_dir: &Path, trials: &[TrialRecord]) -> crate::errors::Result<Summary> {
    let s = summary(trials);
    crate::results::write_json(&run_dir.join(crate::results::SUMMARY_FILE), &s)?;
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::verdict::{welch_ci, LEVEL};

    fn recs(method: &str, seed: u64, succ: u64, n: u64) -> Vec<TrialRecord> {
        crate::results::fixtures::stack_trials(method, seed, succ, n)
    }

    #[test]
    fn summary_carries_the_seed_level_verdict_and_best() {
        let mut t = Vec::new();
        for (s, (u, p)) in [(10, 30), (12, 31), (9, 29)].into_iter().enumerate() {
            t.extend(recs("uniform", s as u64, u, 40));
            t.extend(recs("pyramidmix", s as u64, p, 40));
        }
        let s = summary(&t);
        assert_eq!(s.verdict_test.as_deref(), Some(TEST_NAME));
        // stack/seen and the seen average, pyramidmix only (uniform is the baseline).
        assert_eq!(s.verdict.len(), 2);
        let v = &s.verdict[0];
        assert_eq!(
            (v.method.as_str(), v.task.as_deref()),
            ("pyramidmix", Some("stack"))
        );
        assert_eq!(v.mark, "‡");
        let want = welch_ci(&[0.75, 0.775, 0.725], &[0.25, 0.3, 0.225], LEVEL).unwrap();
        assert_eq!(v.diff_ci95, Some([want.lo, want.hi]));
        assert_eq!(v.prob_improvement, Some(1.0));
        let pp = v.these_trained_policies.as_ref().unwrap();
        assert_eq!((pp.method_wins, pp.baseline_wins, pp.pairs), (59, 0, 120));
        assert!(s
            .best
            .iter()
            .all(|b| b.method.as_deref() == Some("pyramidmix")));
        // Round trip through JSON.
        let back: Summary = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(back, s);
    }
}
