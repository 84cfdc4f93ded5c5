//! Paired comparisons on common evaluation episodes: trial i of method A and trial i of method B
//! ran the same episode (`seed::trial_seed`), so their outcomes form a pair, and the exact test
//! of "same success rate" uses only the discordant pairs (McNemar's exact test, i.e. the sign
//! test: under H0 each discordant pair is A's win with probability 1/2).
use super::special::ln_choose;
use crate::results::TrialRecord;
use std::collections::BTreeMap;

/// Concordant and discordant pair counts of A vs B.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PairCounts {
    /// Pairs (A success, B failure).
    pub a_wins: u64,
    /// Pairs (A failure, B success).
    pub b_wins: u64,
    /// Pairs with the same outcome.
    pub ties: u64,
}

impl PairCounts {
    pub fn pairs(&self) -> u64 {
        self.a_wins + self.b_wins + self.ties
    }

    pub fn add(&mut self, a: bool, b: bool) {
        match (a, b) {
            (true, false) => self.a_wins += 1,
            (false, true) => self.b_wins += 1,
            _ => self.ties += 1,
        }
    }

    /// Two-sided exact p-value of [`sign_test`] on the discordant pairs.
    pub fn p(&self) -> f64 {
        sign_test(self.a_wins, self.b_wins)
    }
}

/// Two-sided exact sign test (McNemar's exact test) of `b` successes against `c` failures among
/// `b + c` discordant pairs, H0: P(success) = 1/2. As scipy's
/// `binomtest(b, b + c, 0.5, alternative="two-sided").pvalue`: the probability of an outcome at
/// most as likely as the observed one, which for p = 1/2 is min(1, 2·P(X ≤ min(b, c))). 1 with no
/// discordant pair.
pub fn sign_test(b: u64, c: u64) -> f64 {
    let n = b + c;
    if n == 0 || b == c {
        return 1.0;
    }
    let k = b.min(c);
    let ln_half_n = -(n as f64) * std::f64::consts::LN_2;
    let tail: f64 = (0..=k).map(|i| (ln_choose(n, i) + ln_half_n).exp()).sum();
    (2.0 * tail).min(1.0)
}

/// The identity of a trial within a comparison: (training seed, task, embodiment, trial index,
/// trial seed). The trial seed is the episode of (eval seed, task, robot, trial), so it stands
/// for the evaluation seed: a report that pools runs of different eval seeds holds one trial of
/// each per (seed, task, robot, trial), and each pairs only with its own episode. The group it
/// is pooled in is the caller's (task and split, or split alone).
type PairKey = (u64, String, String, u64, u64);

/// The true pairs of two sets of trials: same training seed, task, embodiment and trial index,
/// **and the same trial seed** (the same episode, hence the same eval seed; folders made with
/// the old method-dependent seeding have none). Faulted records are no outcome. Returned in
/// (seed, task, embodiment, trial, trial seed) order.
pub fn pairs<'t>(
    a: impl IntoIterator<Item = &'t TrialRecord>,
    b: impl IntoIterator<Item = &'t TrialRecord>,
) -> Vec<(bool, bool)> {
    let index = |it: &mut dyn Iterator<Item = &'t TrialRecord>| {
        let mut m: BTreeMap<PairKey, bool> = BTreeMap::new();
        for t in it.filter(|t| t.fault.is_none()) {
            m.entry((
                t.seed,
                t.task.clone(),
                t.embodiment.clone(),
                t.trial,
                t.trial_seed,
            ))
            .or_insert(t.success);
        }
        m
    };
    let ia = index(&mut a.into_iter());
    let ib = index(&mut b.into_iter());
    ia.iter()
        .filter_map(|(k, &xa)| ib.get(k).map(|&xb| (xa, xb)))
        .collect()
}

/// [`pairs`] counted.
pub fn count<'t>(
    a: impl IntoIterator<Item = &'t TrialRecord>,
    b: impl IntoIterator<Item = &'t TrialRecord>,
) -> PairCounts {
    let mut c = PairCounts::default();
    for (x, y) in pairs(a, b) {
        c.add(x, y);
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::Split;

    fn rec(seed: u64, trial: u64, trial_seed: u64, success: bool) -> TrialRecord {
        TrialRecord {
            method: "m".into(),
            seed,
            task: "stack".into(),
            embodiment: "Panda".into(),
            split: Split::Seen,
            trial,
            trial_seed,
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
    fn hand_computed_sign_tests() {
        // 5 wins, 0 losses: 2 · (1/2)^5 = 0.0625.
        assert!((sign_test(5, 0) - 0.0625).abs() < 1e-12);
        assert!((sign_test(0, 5) - 0.0625).abs() < 1e-12);
        // 6:1: 2 · (1 + 7)/128 = 0.125.
        assert!((sign_test(6, 1) - 0.125).abs() < 1e-12);
        assert_eq!(sign_test(0, 0), 1.0);
        assert_eq!(sign_test(4, 4), 1.0);
        // 3:4 is two-sided >= 1 before clipping.
        assert_eq!(sign_test(3, 4), 1.0);
    }

    #[test]
    fn only_the_same_episode_pairs_and_faults_are_no_outcome() {
        let a = vec![
            rec(0, 0, 10, true),
            rec(0, 1, 11, true),
            rec(0, 2, 12, false),
            rec(1, 0, 10, false),
            rec(0, 3, 13, true), // no partner
        ];
        let mut faulted = rec(0, 2, 12, true);
        faulted.fault = Some("worker lost".into());
        let b = vec![
            rec(0, 0, 10, false),
            rec(0, 1, 99, false), // another episode (old seeding): not a pair
            faulted,
            rec(1, 0, 10, true),
        ];
        assert_eq!(pairs(&a, &b), vec![(true, false), (false, true)]);
        let c = count(&a, &b);
        assert_eq!((c.a_wins, c.b_wins, c.ties, c.pairs()), (1, 1, 0, 2));
        assert_eq!(c.p(), 1.0);
    }

    #[test]
    fn runs_of_two_eval_seeds_pair_each_episode_with_its_own() {
        // The same (seed, robot, trial) ran under eval seeds 0 and 1: trial seeds 10 and 20.
        // A lists eval seed 0 first, B eval seed 1 first; by hand the pairs are
        // (ep 10: A ok, B fail) and (ep 20: A fail, B fail): one A win, one tie.
        let a = vec![rec(0, 0, 10, true), rec(0, 0, 20, false)];
        let b = vec![rec(0, 0, 20, false), rec(0, 0, 10, false)];
        assert_eq!(pairs(&a, &b), vec![(true, false), (false, false)]);
        let c = count(&a, &b);
        assert_eq!((c.a_wins, c.b_wins, c.ties), (1, 0, 1));
        // Same order on both sides: still both episodes, not just the first one listed.
        let b2 = vec![rec(0, 0, 10, false), rec(0, 0, 20, true)];
        assert_eq!(pairs(&a, &b2), vec![(true, false), (false, true)]);
        // Trials of another task with the same (seed, robot, trial, trial seed) are apart.
        let mut other = rec(0, 0, 10, true);
        other.task = "drawer".into();
        assert_eq!(pairs(&a, &[other]), vec![]);
    }
}
