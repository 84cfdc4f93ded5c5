//! `bench run --method A,B --stop-early`: evaluate two methods in rounds of paired trials and stop
//! as soon as the anytime-valid sequential test of [`crate::stats::sequential`] says which one has
//! the higher success rate.
//!
//! A pair is trial i of A and trial i of B on the same training seed, task and embodiment: the
//! same episode (common evaluation episodes, `seed::trial_seed`), so a pair is a true pair. Pairs
//! are fed to the test in one fixed order, (trial, seed, task, embodiment), so the decision is a
//! function of the outcomes alone: the same run (or a resumed one) decides at the same pair.
//! Evaluation goes in rounds of `round` trial indices per cell for both methods; after each round
//! the logged trials are replayed through the test and the next round starts only while it says
//! `Continue`. Trials of the last round beyond the deciding pair are kept in the log (they ran);
//! the decision itself uses only the pairs up to the crossing.
use crate::errors::Result;
use crate::results::TrialRecord;
use crate::stats::sequential::{Decision, PairedSequentialTest};
use serde::Serialize;
use std::collections::BTreeMap;

/// The decision, in the run folder.
pub const FILE: &str = "early_stop.json";

/// Prior parameter of the mixture test (Beta(1, 1) on θ = P(A wins | discordant)).
const PRIOR_A: f64 = 1.0;

/// The outcome of replaying logged pairs through the test.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EarlyStopState {
    pub a: String,
    pub b: String,
    pub alpha: f64,
    /// "continue", "a_better", "b_better" or "inconclusive".
    pub decision: String,
    /// Pairs the test consumed (up to and including the deciding one).
    pub pairs_used: u64,
    /// Complete pairs in the log.
    pub pairs_logged: u64,
    /// The budget: every pair the full design would run.
    pub max_pairs: u64,
    /// Discordant pairs among those used: (A succeeded and B failed, B succeeded and A failed).
    pub a_wins: u64,
    pub b_wins: u64,
    /// ln of the evidence for "A better" and for "B better"; the boundary is ln(2/α).
    pub log_evidence_a: f64,
    pub log_evidence_b: f64,
    pub log_boundary: f64,
}

impl EarlyStopState {
    pub fn stopped(&self) -> bool {
        self.decision != "continue"
    }

    /// One line for a person.
    pub fn line(&self) -> String {
        let what = match self.decision.as_str() {
            "a_better" => format!("{} has the higher success rate", self.a),
            "b_better" => format!("{} has the higher success rate", self.b),
            "inconclusive" => "no decision within the trial budget".to_string(),
            _ => "undecided so far".to_string(),
        };
        format!(
            "sequential test {} vs {} (alpha {}): {what} after {} of {} pairs \
             (discordant {}:{}; ln evidence {:.2} / {:.2}, boundary {:.2})",
            self.a,
            self.b,
            self.alpha,
            self.pairs_used,
            self.max_pairs,
            self.a_wins,
            self.b_wins,
            self.log_evidence_a,
            self.log_evidence_b,
            self.log_boundary
        )
    }
}

/// The complete (A, B) pairs of `trials`, in (trial, seed, task, embodiment) order: true pairs
/// only, both sides on the same episode (same trial seed; a folder of the old method-dependent
/// seeding has none).
pub fn paired_outcomes(trials: &[TrialRecord], a: &str, b: &str) -> Vec<(bool, bool)> {
    type Key<'t> = (u64, u64, &'t str, &'t str);
    type Side = Option<(u64, bool)>;
    let mut by_key: BTreeMap<Key, (Side, Side)> = BTreeMap::new();
    // Faulted records are no outcome.
    for t in trials.iter().filter(|t| t.fault.is_none()) {
        let side = if t.method == a {
            0
        } else if t.method == b {
            1
        } else {
            continue;
        };
        let e = by_key
            .entry((t.trial, t.seed, t.task.as_str(), t.embodiment.as_str()))
            .or_default();
        let slot = if side == 0 { &mut e.0 } else { &mut e.1 };
        slot.get_or_insert((t.trial_seed, t.success));
    }
    by_key
        .into_values()
        .filter_map(|(x, y)| {
            let ((sx, x), (sy, y)) = (x?, y?);
            (sx == sy).then_some((x, y))
        })
        .collect()
}

/// Replays the logged pairs of `a` and `b` through the test at level `alpha`, with the design's
/// `max_pairs` as its budget.
pub fn replay(
    trials: &[TrialRecord],
    a: &str,
    b: &str,
    alpha: f64,
    max_pairs: u64,
) -> Result<EarlyStopState> {
    let pairs = paired_outcomes(trials, a, b);
    let mut test = PairedSequentialTest::new(alpha, PRIOR_A, Some(max_pairs.max(1)))?;
    for &(x, y) in &pairs {
        if test.observe(x, y) != Decision::Continue {
            break;
        }
    }
    let (la, lb) = test.log_evidence();
    let (aw, bw) = test.discordant();
    Ok(EarlyStopState {
        a: a.into(),
        b: b.into(),
        alpha,
        decision: match test.decision() {
            Decision::Continue => "continue",
            Decision::ABetter => "a_better",
            Decision::BBetter => "b_better",
            Decision::Inconclusive => "inconclusive",
        }
        .into(),
        pairs_used: test.pairs(),
        pairs_logged: pairs.len() as u64,
        max_pairs,
        a_wins: aw,
        b_wins: bw,
        log_evidence_a: la,
        log_evidence_b: lb,
        log_boundary: (2.0 / alpha).ln(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::Split;

    fn rec(method: &str, task: &str, trial: u64, success: bool) -> TrialRecord {
        TrialRecord {
            method: method.into(),
            seed: 0,
            task: task.into(),
            embodiment: "Panda".into(),
            split: Split::Seen,
            trial,
            trial_seed: trial,
            success,
            steps: 1,
            ret: 0.0,
            wall_s: 0.0,
            progress: if success { 1.0 } else { 0.0 },
            error: None,
            fault: None,
        }
    }

    #[test]
    fn pairs_are_matched_by_cell_and_trial_in_trial_order() {
        let t = vec![
            rec("b", "stack", 1, true),
            rec("a", "stack", 1, false),
            rec("a", "drawer", 0, true),
            rec("b", "drawer", 0, false),
            rec("a", "stack", 0, true),
            rec("b", "stack", 0, true),
            rec("a", "drawer", 2, true), // no partner: not a pair
            rec("c", "drawer", 2, true), // another method: ignored
            rec("a", "pour", 0, true),
            TrialRecord {
                trial_seed: 99, // another episode (old seeding): not a pair
                ..rec("b", "pour", 0, false)
            },
        ];
        assert_eq!(
            paired_outcomes(&t, "a", "b"),
            vec![(true, false), (true, true), (false, true)]
        );
    }

    #[test]
    fn a_clear_difference_stops_at_the_first_crossing() {
        // A wins every pair: ln LR+ after n discordant pairs = ln(2^n · 2/(n+1) · (1 - 2^-(n+1)))
        // (Beta(1, 1) prior), which first reaches ln(2/0.05) = 3.689 at n = 8:
        // n = 7: 2^7·2/8·(1 - 1/256) = 31.88 < 40; n = 8: 2^8·2/9·(1 - 1/512) = 56.78 >= 40.
        let mut t = Vec::new();
        for i in 0..20 {
            t.push(rec("a", "drawer", i, true));
            t.push(rec("b", "drawer", i, false));
        }
        let s = replay(&t, "a", "b", 0.05, 100).unwrap();
        assert_eq!(s.decision, "a_better");
        assert_eq!(
            (s.pairs_used, s.pairs_logged, s.a_wins, s.b_wins),
            (8, 20, 8, 0)
        );
        assert!(s.stopped() && s.line().contains("a has the higher success rate"));
        assert!(s.log_evidence_a >= s.log_boundary);
    }

    #[test]
    fn equal_outcomes_never_decide_and_the_budget_ends_inconclusive() {
        let mut t = Vec::new();
        for i in 0..10 {
            t.push(rec("a", "drawer", i, i % 2 == 0));
            t.push(rec("b", "drawer", i, i % 2 == 0));
        }
        let open = replay(&t, "a", "b", 0.05, 100).unwrap();
        assert_eq!((open.decision.as_str(), open.pairs_used), ("continue", 10));
        assert!(!open.stopped());
        let spent = replay(&t, "a", "b", 0.05, 10).unwrap();
        assert_eq!(spent.decision, "inconclusive");
    }
}
