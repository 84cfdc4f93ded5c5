//! Rank agreement: Kendall's τ-b between two score vectors (ties handled as in scipy's
//! `kendalltau`, variant b).

/// Kendall's τ-b of paired observations; None when either side is constant or lengths differ.
pub fn kendall_tau_b(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() || x.len() < 2 {
        return None;
    }
    let n = x.len();
    let (mut concordant, mut discordant, mut tie_x, mut tie_y) = (0i64, 0i64, 0i64, 0i64);
    for i in 0..n {
        for j in (i + 1)..n {
            let dx = (x[i] - x[j]).partial_cmp(&0.0)?;
            let dy = (y[i] - y[j]).partial_cmp(&0.0)?;
            use std::cmp::Ordering::Equal;
            match (dx, dy) {
                (Equal, Equal) => {}
                (Equal, _) => tie_x += 1,
                (_, Equal) => tie_y += 1,
                (a, b) if a == b => concordant += 1,
                _ => discordant += 1,
            }
        }
    }
    let n0 = (concordant + discordant + tie_x) as f64;
    let n1 = (concordant + discordant + tie_y) as f64;
    if n0 == 0.0 || n1 == 0.0 {
        return None;
    }
    Some((concordant - discordant) as f64 / (n0 * n1).sqrt())
}

/// Mean pairwise τ-b over several rankings of the same items (e.g. one per seed).
pub fn mean_pairwise_tau(rankings: &[Vec<f64>]) -> Option<f64> {
    let mut taus = Vec::new();
    for i in 0..rankings.len() {
        for j in (i + 1)..rankings.len() {
            taus.push(kendall_tau_b(&rankings[i], &rankings[j])?);
        }
    }
    if taus.is_empty() {
        return None;
    }
    Some(taus.iter().sum::<f64>() / taus.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_values() {
        // identical order: all 10 pairs concordant
        assert_eq!(
            kendall_tau_b(&[1., 2., 3., 4., 5.], &[2., 4., 6., 8., 10.]),
            Some(1.0)
        );
        // reversed
        assert_eq!(kendall_tau_b(&[1., 2., 3.], &[3., 2., 1.]), Some(-1.0));
        // x = 1,2,3,4 ; y = 1,3,2,4: pairs (2,3) discordant, 5 concordant -> (5-1)/6
        let t = kendall_tau_b(&[1., 2., 3., 4.], &[1., 3., 2., 4.]).unwrap();
        assert!((t - 4.0 / 6.0).abs() < 1e-12);
        // ties: x = 1,1,2 ; y = 1,2,3: C=2 (0-2,1-2), D=0, tie_x=1 -> 2/sqrt(2*3)
        let t = kendall_tau_b(&[1., 1., 2.], &[1., 2., 3.]).unwrap();
        assert!((t - 2.0 / 6f64.sqrt()).abs() < 1e-12, "{t}");
        assert_eq!(kendall_tau_b(&[1., 1.], &[1., 2.]), None);
    }
}
