//! Welch's unequal-variance t-test, two-sided, with the degenerate cases named.
use super::describe::{mean, sample_var};
use super::special::t_sf;

/// The outcome of a Welch test.
#[derive(Debug, Clone, PartialEq)]
pub enum WelchOutcome {
    Tested {
        /// t = (mean_a − mean_b) / sqrt(var_a/n_a + var_b/n_b).
        t: f64,
        /// Welch–Satterthwaite degrees of freedom.
        df: f64,
        /// Two-sided p-value.
        p: f64,
    },
    NotTested {
        reason: NotTested,
    },
}

/// Why no test was made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NotTested {
    /// One side has fewer than two seeds: no variance can be estimated.
    TooFewSeeds,
    /// Both sides have zero variance: t is undefined (0/0) or infinite.
    ZeroVariance,
}

impl NotTested {
    pub fn describe(self) -> &'static str {
        match self {
            NotTested::TooFewSeeds => "no test: fewer than 2 seeds",
            NotTested::ZeroVariance => "no test: zero variance on both sides",
        }
    }
}

impl WelchOutcome {
    pub fn p(&self) -> Option<f64> {
        match self {
            WelchOutcome::Tested { p, .. } => Some(*p),
            WelchOutcome::NotTested { .. } => None,
        }
    }
}

/// Welch's two-sided t-test of `a` against `b` (as scipy's `ttest_ind(a, b, equal_var=False)`).
pub fn welch(a: &[f64], b: &[f64]) -> WelchOutcome {
    let (Some(va), Some(vb)) = (sample_var(a), sample_var(b)) else {
        return WelchOutcome::NotTested {
            reason: NotTested::TooFewSeeds,
        };
    };
    let (ma, mb) = (mean(a).unwrap_or(0.0), mean(b).unwrap_or(0.0));
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (sa, sb) = (va / na, vb / nb);
    let se2 = sa + sb;
    if se2 <= 0.0 {
        return WelchOutcome::NotTested {
            reason: NotTested::ZeroVariance,
        };
    }
    let t = (ma - mb) / se2.sqrt();
    let df = se2 * se2 / (sa * sa / (na - 1.0) + sb * sb / (nb - 1.0));
    let p = (2.0 * t_sf(t.abs(), df)).min(1.0);
    WelchOutcome::Tested { t, df, p }
}

/// The paper's significance marks: ‡ for p < 0.01, † for p < 0.05, nothing otherwise.
pub fn mark(p: Option<f64>) -> &'static str {
    match p {
        Some(p) if p < 0.01 => "‡",
        Some(p) if p < 0.05 => "†",
        _ => "",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degenerate_cases_are_named() {
        assert_eq!(
            welch(&[0.5], &[0.1, 0.2]),
            WelchOutcome::NotTested {
                reason: NotTested::TooFewSeeds
            }
        );
        assert_eq!(
            welch(&[0.5, 0.5], &[0.2, 0.2]),
            WelchOutcome::NotTested {
                reason: NotTested::ZeroVariance
            }
        );
        // One side constant is fine: df falls back to the other side's n − 1.
        match welch(&[0.5, 0.5, 0.5], &[0.1, 0.3]) {
            WelchOutcome::Tested { df, .. } => assert!((df - 1.0).abs() < 1e-12),
            o => panic!("{o:?}"),
        }
    }

    #[test]
    fn marks() {
        assert_eq!(mark(Some(0.009)), "‡");
        assert_eq!(mark(Some(0.01)), "†");
        assert_eq!(mark(Some(0.049)), "†");
        assert_eq!(mark(Some(0.05)), "");
        assert_eq!(mark(None), "");
    }
}
