//! The validity table (issue 28): does q rank the datasets as their known ground truth does?
//! Kendall's τ-b and Spearman's ρ of q against each ground-truth measure, with bootstrap
//! intervals over datasets ([`crate::stats::validity`]), the measured-vs-intended tier confusion
//! table, and τ of the rankings across proxy seeds. Shown by `bench quality` and in every report
//! next to the quality table.
use super::sections::Section;
use super::table::{Cell, Table};
use crate::results::QualityRow;
use crate::stats::rank::mean_pairwise_tau;
use crate::stats::validity::{
    agreement, confusion, Correlation, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED,
};

/// The downstream row's name (shown only where some dataset has a downstream value).
const DOWNSTREAM: &str = "downstream success, trained on the dataset alone";

/// One ground-truth measure of a row, as goodness (None where unknown).
type Measure = fn(&QualityRow) -> Option<f64>;

fn ci(c: Option<Correlation>) -> String {
    c.map_or_else(
        || "n/a".into(),
        |c| format!("{:+.2} [{:+.2}, {:+.2}]", c.value, c.lo, c.hi),
    )
}

/// Each ground-truth measure's goodness (higher = better by the ground truth): lower tier,
/// label error and failed share are better, higher downstream success is.
const MEASURES: [(&str, Measure); 4] = [
    ("intended tier (1 = best)", |r| {
        r.intended_tier.map(|t| -(t as f64))
    }),
    ("label error vs clean expert", |r| r.label_error.map(|e| -e)),
    ("failed or truncated share of attempts", |r| {
        r.failed_share.map(|f| -f)
    }),
    (DOWNSTREAM, |r| r.downstream),
];

/// τ-b and ρ of `score` (one per row, NaN = none) against every ground-truth measure.
fn agreement_table(caption: String, rows: &[QualityRow], score: &[f64]) -> Table {
    let mut t = Table::new(
        caption,
        &["Ground truth", "Datasets", "Kendall τ-b", "Spearman ρ"],
    );
    for (name, get) in MEASURES {
        if name == DOWNSTREAM && rows.iter().all(|r| r.downstream.is_none()) {
            continue;
        }
        let (q, good): (Vec<f64>, Vec<f64>) = rows
            .iter()
            .zip(score)
            .filter_map(|(r, &q)| Some((q, get(r)?)))
            .filter(|(q, g)| q.is_finite() && g.is_finite())
            .unzip();
        let (tau, rho) = agreement(&q, &good);
        t.push(vec![
            Cell::new(name.to_string()),
            Cell::new(q.len().to_string()),
            Cell::new(ci(tau)),
            Cell::new(ci(rho)),
        ]);
    }
    t
}

/// The validity section of `rows` (one per dataset, as in `quality.json`).
pub fn section(rows: &[QualityRow]) -> Section {
    let variant = rows
        .iter()
        .find_map(|r| r.variant.clone())
        .unwrap_or_else(|| "paper (not recorded)".into());
    let mut s = Section::default();
    let bootstrap = format!(
        "95% bootstrap intervals over datasets, {BOOTSTRAP_RESAMPLES} resamples, seed {BOOTSTRAP_SEED}"
    );
    let q: Vec<f64> = rows.iter().map(|r| r.q).collect();
    if variant == crate::quality::DOWNSTREAM {
        s.push_table(&agreement_table(
            format!(
                "Validity of q (variant 'downstream': q = (s + 1) / (n + 2) of each dataset's \
                 downstream successes s of n trials, so q is the downstream value itself and its \
                 downstream row agrees by construction, not evidence; the other rows say how the \
                 downstream tiers agree with the collection's ground truth): rank agreement \
                 (+1 = q orders the datasets exactly as the measure does, best first; {bootstrap})"
            ),
            rows,
            &q,
        ));
        // The proxies still trained: their own q (the paper's), mean over seeds.
        let proxy: Vec<f64> = rows
            .iter()
            .map(|r| {
                if r.q_per_seed.is_empty() {
                    f64::NAN
                } else {
                    r.q_per_seed.iter().sum::<f64>() / r.q_per_seed.len() as f64
                }
            })
            .collect();
        s.push_table(&agreement_table(
            format!(
                "Validity of the proxies' own q in this run (the paper's q = 1 / held-out loss, \
                 mean over proxy seeds; not what tiered the datasets): rank agreement with the \
                 ground truth ({bootstrap})"
            ),
            rows,
            &proxy,
        ));
    } else {
        s.push_table(&agreement_table(
            format!(
                "Validity of q (proxy variant '{variant}'): rank agreement with the ground truth \
                 (+1 = q orders the datasets exactly as the measure does, best first; {bootstrap})"
            ),
            rows,
            &q,
        ));
    }
    if rows.iter().all(|r| r.downstream.is_none()) {
        s.push_text(
            "Downstream value (success of a policy trained on each dataset alone): not measured \
             (`bench quality --validate`).",
        );
    }
    let seeds = rows.iter().map(|r| r.q_per_seed.len()).min().unwrap_or(0);
    let per_seed: Vec<Vec<f64>> = (0..seeds)
        .map(|i| rows.iter().map(|r| r.q_per_seed[i]).collect())
        .collect();
    s.push_text(&match mean_pairwise_tau(&per_seed) {
        Some(tau) => format!(
            "Kendall τ-b of the rankings across {seeds} proxy seeds (mean pairwise): {tau:.3} \
             (the paper reports 0.91)."
        ),
        None => format!("τ across proxy seeds: needs at least 2 proxy seeds ({seeds} here)."),
    });
    let pairs: Vec<(u64, u64)> = rows
        .iter()
        .filter_map(|r| Some((r.intended_tier?, r.tier)))
        .collect();
    let k = pairs.iter().map(|&(a, b)| a.max(b)).max().unwrap_or(0) as usize;
    if k > 0 {
        let (intended, measured): (Vec<u64>, Vec<u64>) = pairs.into_iter().unzip();
        let c = confusion(&intended, &measured, k);
        let head: Vec<String> = std::iter::once("Intended \\ measured".to_string())
            .chain((1..=k).map(|m| format!("Tier {m}")))
            .collect();
        let head_ref: Vec<&str> = head.iter().map(String::as_str).collect();
        let mut ct = Table::new(
            "Measured tier (from q) against intended tier (the collection profile's): datasets",
            &head_ref,
        );
        for (i, row) in c.iter().enumerate() {
            ct.push(
                std::iter::once(Cell::new(format!("Tier {}", i + 1)))
                    .chain(row.iter().map(|n| Cell::new(n.to_string())))
                    .collect(),
            );
        }
        s.push_table(&ct);
    } else {
        s.push_text("No intended tiers recorded: no confusion table.");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(q: f64, tier: u64, intended: u64, err: f64) -> QualityRow {
        QualityRow {
            dataset: format!("d{q}"),
            profile: "p".into(),
            embodiments: vec!["Panda".into()],
            size: 10,
            q,
            tier,
            q_per_seed: vec![q, q * 1.01],
            intended_tier: Some(intended),
            label_error: Some(err),
            failed_share: None,
            variant: Some("cell-norm".into()),
            downstream: None,
        }
    }

    #[test]
    fn the_downstream_row_is_hand_derived_and_absent_until_measured() {
        let mut rows: Vec<QualityRow> = [4.0, 3.0, 2.0, 1.0]
            .iter()
            .map(|&q| row(q, 1, 1, 0.1))
            .collect();
        let s = section(&rows);
        assert!(!s.md.contains("| downstream success"), "{}", s.md);
        assert!(s.md.contains(
            "Downstream value (success of a policy trained on each dataset alone): not measured"
        ));
        // q 4 > 3 > 2 > 1 against success 0.5, 0.7, 0.2, 0.1: of the 6 pairs only (0.5, 0.7) is
        // discordant, τ-b = (5 − 1) / 6 = +0.67; ranks 3, 4, 2, 1 against 4, 3, 2, 1 give
        // Σd² = 2, ρ = 1 − 6·2 / (4·15) = +0.80.
        for (r, d) in rows.iter_mut().zip([0.5, 0.7, 0.2, 0.1]) {
            r.downstream = Some(d);
        }
        let s = section(&rows);
        assert!(
            s.md.contains("| downstream success, trained on the dataset alone | 4 | +0.67 ["),
            "{}",
            s.md
        );
        assert!(s.md.contains("| +0.80 ["), "{}", s.md);
        assert!(!s.md.contains("not measured"), "{}", s.md);
        // one dataset unmeasured: the row counts the three that are
        rows[3].downstream = None;
        assert!(section(&rows)
            .md
            .contains("| downstream success, trained on the dataset alone | 3 |"));
    }

    #[test]
    fn a_perfect_proxy_agrees_fully_and_fills_the_diagonal() {
        let rows = vec![
            row(3.0, 1, 1, 0.01),
            row(2.0, 2, 2, 0.05),
            row(1.0, 3, 3, 0.2),
        ];
        let s = section(&rows);
        assert!(s.md.contains("variant 'cell-norm'"), "{}", s.md);
        // label error: q strictly decreasing in error, τ = ρ = +1 on the data
        assert!(
            s.md.contains("| label error vs clean expert | 3 | +1.00"),
            "{}",
            s.md
        );
        assert!(s
            .md
            .contains("failed or truncated share of attempts | 0 | n/a"));
        assert!(s.md.contains("across 2 proxy seeds (mean pairwise): 1.000"));
        assert!(s.md.contains("| Tier 2 | 0 | 1 | 0 |"), "{}", s.md);
    }

    #[test]
    fn a_downstream_run_says_q_is_the_downstream_value_and_scores_the_proxy_apart() {
        // q = downstream q of 3 datasets, the proxies' own q (per seed) in the opposite order.
        let mut rows: Vec<QualityRow> = [(20.0 / 22.0, 0.95, 1.0), (3.0 / 22.0, 0.1, 2.0)]
            .iter()
            .chain(&[(1.0 / 42.0, 0.0, 3.0)])
            .enumerate()
            .map(|(i, &(q, d, proxy))| {
                let mut r = row(q, i as u64 + 1, i as u64 + 1, 0.1 * (i + 1) as f64);
                r.variant = Some("downstream".into());
                r.downstream = Some(d);
                r.q_per_seed = vec![proxy, proxy + 0.5];
                r
            })
            .collect();
        let s = section(&rows);
        assert!(s.md.contains("variant 'downstream'"), "{}", s.md);
        assert!(
            s.md.contains("agrees by construction, not evidence"),
            "{}",
            s.md
        );
        // Table 1 (q = downstream): +1 on every measure; table 2 (the proxy, mean per seed
        // 1.25 < 2.25 < 3.25 where the truth says the opposite): −1.
        let downstream_rows: Vec<&str> =
            s.md.lines()
                .filter(|l| l.starts_with("| downstream success"))
                .collect();
        assert_eq!(downstream_rows.len(), 2, "{}", s.md);
        assert!(downstream_rows[0].contains("| 3 | +1.00"), "{}", s.md);
        assert!(downstream_rows[1].contains("| 3 | -1.00"), "{}", s.md);
        assert!(s.md.contains("the proxies' own q"), "{}", s.md);
        assert!(
            s.md.contains("| label error vs clean expert | 3 | -1.00"),
            "{}",
            s.md
        );
        assert!(s.md.contains("| Tier 1 | 1 | 0 | 0 |"), "{}", s.md);
        // A proxy without per-seed q (a run written before them) is left out of its table.
        rows[0].q_per_seed.clear();
        let s = section(&rows);
        assert!(
            s.md.contains("| label error vs clean expert | 2 | -1.00"),
            "{}",
            s.md
        );
    }
}
