//! Fisher's exact test, one-sided, for "the new success rate is lower than the baseline's".
use super::special::ln_choose;

/// P-value of Fisher's exact test that the first group's success probability is lower than the
/// second's: P(X ≤ x1) for X hypergeometric with the table's margins (as scipy's
/// `fisher_exact([[x1, n1 − x1], [x2, n2 − x2]], alternative="less")`).
/// `None` if a count exceeds its total or a group is empty.
pub fn fisher_less(x1: u64, n1: u64, x2: u64, n2: u64) -> Option<f64> {
    if x1 > n1 || x2 > n2 || n1 == 0 || n2 == 0 {
        return None;
    }
    let n = n1 + n2;
    let k = x1 + x2;
    let lo = k.saturating_sub(n2);
    let denom = ln_choose(n, k);
    let pmf = |i: u64| (ln_choose(n1, i) + ln_choose(n2, k - i) - denom).exp();
    let mut p = 0.0;
    for i in lo..=x1 {
        p += pmf(i);
    }
    Some(p.min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_table() {
        // [[0, 3], [3, 0]]: P(X ≤ 0) = 1 / C(6, 3) = 0.05.
        assert!((fisher_less(0, 3, 3, 3).unwrap() - 0.05).abs() < 1e-14);
        // Equal tables are never significant.
        assert!(fisher_less(5, 10, 5, 10).unwrap() > 0.5);
        assert!((fisher_less(10, 10, 0, 10).unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(fisher_less(3, 2, 1, 1), None);
    }
}
