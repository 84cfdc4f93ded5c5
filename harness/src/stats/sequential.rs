//! An anytime-valid sequential test for comparing two methods, to stop an evaluation early.
//!
//! The engine runs the two methods in pairs of trials (trial i of method A and trial i of method B
//! on the same task and embodiment) and feeds each pair's outcomes to
//! [`PairedSequentialTest::observe`]. Only discordant pairs (one succeeded, the other failed) carry
//! information: under H0 (equal success rates, independent trials) each discordant pair favours
//! A with probability exactly 1/2, whatever the rates are. With θ = P(A wins | discordant), the test
//! keeps two mixture likelihood ratios against θ = 1/2, with a Beta(a, a) prior restricted to
//! θ > 1/2 (evidence that A is better) and to θ < 1/2 (B is better):
//!
//! ```text
//! LR₊(n) = 2ⁿ · 2·B(a + x, a + y)/B(a, a) · (1 − I_{1/2}(a + x, a + y))
//! LR₋(n) = 2ⁿ · 2·B(a + x, a + y)/B(a, a) · I_{1/2}(a + x, a + y)
//! ```
//!
//! x = pairs A won, y = pairs B won, n = x + y. Each is a non-negative (super)martingale under its
//! null, so by Ville's inequality stopping the first time either reaches 2/α keeps the chance of any
//! false claim below α however often one looks (a mixture SPRT; Robbins 1970, Johari et al. 2017).
//! The test stops as `Inconclusive` after `max_pairs` pairs if neither boundary was crossed.
//!
//! Typical use by the engine:
//! ```
//! use pyramidbench::stats::sequential::{Decision, PairedSequentialTest};
//! let mut test = PairedSequentialTest::new(0.05, 1.0, Some(500)).unwrap();
//! for i in 0..500u64 {
//!     let (a_ok, b_ok) = (i % 3 != 0, i % 4 == 0); // run trial i of both methods here
//!     match test.observe(a_ok, b_ok) {
//!         Decision::Continue => continue,
//!         d => { println!("stopped after {} pairs: {d:?}", test.pairs()); break; }
//!     }
//! }
//! ```
use super::special::{beta_inc, ln_beta};
use crate::errors::{BenchError, Result};

/// Where a sequential comparison stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Keep sampling.
    Continue,
    /// A has the higher success rate (evidence reached 2/α).
    ABetter,
    /// B has the higher success rate.
    BBetter,
    /// `max_pairs` pairs without a decision.
    Inconclusive,
}

/// A mixture sequential probability ratio test on paired Bernoulli outcomes.
#[derive(Debug, Clone)]
pub struct PairedSequentialTest {
    alpha: f64,
    prior_a: f64,
    max_pairs: Option<u64>,
    pairs: u64,
    a_wins: u64,
    b_wins: u64,
    decision: Decision,
}

impl PairedSequentialTest {
    /// `alpha` in (0, 1): the chance of any false claim; `prior_a` > 0: the Beta(a, a) prior's
    /// parameter (larger = tuned to smaller effects; 1 is uniform); `max_pairs`: a budget.
    pub fn new(alpha: f64, prior_a: f64, max_pairs: Option<u64>) -> Result<Self> {
        if !(alpha > 0.0 && alpha < 1.0) {
            return Err(BenchError::invalid(
                "alpha",
                format!("{alpha} not in (0, 1)"),
            ));
        }
        if !(prior_a > 0.0 && prior_a.is_finite()) {
            return Err(BenchError::invalid(
                "prior_a",
                format!("{prior_a} must be a positive number"),
            ));
        }
        Ok(PairedSequentialTest {
            alpha,
            prior_a,
            max_pairs,
            pairs: 0,
            a_wins: 0,
            b_wins: 0,
            decision: Decision::Continue,
        })
    }

    /// Records one pair and returns the decision. Once stopped, further pairs are ignored.
    pub fn observe(&mut self, a_success: bool, b_success: bool) -> Decision {
        if self.decision != Decision::Continue {
            return self.decision;
        }
        self.pairs += 1;
        match (a_success, b_success) {
            (true, false) => self.a_wins += 1,
            (false, true) => self.b_wins += 1,
            _ => {}
        }
        let (lp, lm) = self.log_evidence();
        let bound = (2.0 / self.alpha).ln();
        self.decision = if lp >= bound {
            Decision::ABetter
        } else if lm >= bound {
            Decision::BBetter
        } else if self.max_pairs.is_some_and(|m| self.pairs >= m) {
            Decision::Inconclusive
        } else {
            Decision::Continue
        };
        self.decision
    }

    /// (ln LR₊, ln LR₋): the evidence that A is better and that B is better.
    pub fn log_evidence(&self) -> (f64, f64) {
        log_mixture_lr(self.a_wins, self.b_wins, self.prior_a)
    }

    pub fn decision(&self) -> Decision {
        self.decision
    }

    pub fn pairs(&self) -> u64 {
        self.pairs
    }

    /// (pairs A won, pairs B won).
    pub fn discordant(&self) -> (u64, u64) {
        (self.a_wins, self.b_wins)
    }
}

/// (ln LR₊, ln LR₋) for x discordant pairs won by A and y by B, prior Beta(a, a).
pub fn log_mixture_lr(x: u64, y: u64, a: f64) -> (f64, f64) {
    let (xf, yf) = (x as f64, y as f64);
    let base =
        (xf + yf) * std::f64::consts::LN_2 + std::f64::consts::LN_2 + ln_beta(a + xf, a + yf)
            - ln_beta(a, a);
    let below = beta_inc(a + xf, a + yf, 0.5);
    let above = beta_inc(a + yf, a + xf, 0.5);
    (base + above.ln(), base + below.ln())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn no_data_means_no_evidence() {
        let (p, m) = log_mixture_lr(0, 0, 1.0);
        assert!(p.abs() < 1e-12 && m.abs() < 1e-12);
    }

    #[test]
    fn false_claims_stay_below_alpha_under_the_null() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let runs = 400;
        let mut claims = 0;
        for _ in 0..runs {
            let mut t = PairedSequentialTest::new(0.05, 1.0, Some(400)).unwrap();
            loop {
                let d = t.observe(rng.gen_bool(0.5), rng.gen_bool(0.5));
                if d != Decision::Continue {
                    claims += usize::from(d != Decision::Inconclusive);
                    break;
                }
            }
        }
        // Ville's bound is 0.05; allow binomial noise on 400 runs (sd ≈ 0.011).
        assert!(claims as f64 / runs as f64 <= 0.075, "{claims}/{runs}");
    }

    #[test]
    fn a_large_gap_stops_early_in_the_right_direction() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut t = PairedSequentialTest::new(0.05, 1.0, Some(1000)).unwrap();
        let d = loop {
            let d = t.observe(rng.gen_bool(0.2), rng.gen_bool(0.7));
            if d != Decision::Continue {
                break d;
            }
        };
        assert_eq!(d, Decision::BBetter);
        assert!(t.pairs() < 100, "{} pairs", t.pairs());
        assert_eq!(t.observe(true, false), Decision::BBetter, "stays stopped");
        assert!(PairedSequentialTest::new(1.5, 1.0, None).is_err());
    }
}
