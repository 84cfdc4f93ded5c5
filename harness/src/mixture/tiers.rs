//! Quality tiers (§4.1) and per-tier summaries.
//!
//! K = 3 is the paper's rule: Tier 1 q ≥ q75, Tier 2 q25 ≤ q < q75, Tier 3 q < q25. Any other K
//! uses equal quantile bands: cut points q_{100·j/K}, j = 1..K−1 (K = 2: the median; K = 5:
//! q20, q40, q60, q80); a dataset's tier is K − #{cuts c : q ≥ c}, so Tier 1 is the best band.
//! Percentiles interpolate linearly between order statistics (numpy's default). A band can be
//! empty (few datasets, ties); an empty tier has weight 0 and strategies work on the non-empty
//! tiers only (Eq. 3 then uses K = the number of non-empty tiers).
use super::{Dataset, MixtureInput};
use crate::errors::{BenchError, Result};
use crate::theory::fit::percentile_sorted;
use serde::Serialize;
use std::collections::BTreeSet;

/// The percentile cut points (in percent) for K tiers.
pub fn cut_percentiles(k: usize) -> Vec<f64> {
    if k == 3 {
        return vec![25.0, 75.0];
    }
    (1..k).map(|j| 100.0 * j as f64 / k as f64).collect()
}

/// Tier (1 = best) of each quality, by percentile bands. Panics never; k = 0 is treated as 1.
pub fn assign(qualities: &[f64], k: usize) -> Vec<usize> {
    let k = k.max(1);
    if qualities.is_empty() {
        return Vec::new();
    }
    let mut sorted = qualities.to_vec();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let cuts: Vec<f64> = cut_percentiles(k)
        .iter()
        .map(|&p| percentile_sorted(&sorted, p))
        .collect();
    qualities
        .iter()
        .map(|&q| k - cuts.iter().filter(|&&c| q >= c).count())
        .collect()
}

/// Datasets grouped into K tiers, with q_k = mean member quality and D_k = distinct embodiments.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tiering {
    pub k: usize,
    /// Tier (1-based) of each dataset, in input order.
    pub tier_of: Vec<usize>,
    /// Dataset indices per tier (index 0 = Tier 1).
    pub members: Vec<Vec<usize>>,
    /// Mean member quality per tier (0 for an empty tier).
    pub quality: Vec<f64>,
    /// Distinct embodiments per tier.
    pub diversity: Vec<usize>,
}

impl Tiering {
    /// Indices (0-based) of the non-empty tiers.
    pub fn nonempty(&self) -> Vec<usize> {
        (0..self.k)
            .filter(|&t| !self.members[t].is_empty())
            .collect()
    }

    /// Builds the summary from given tiers (1..=k).
    pub fn from_tiers(datasets: &[Dataset], tier_of: Vec<usize>, k: usize) -> Result<Tiering> {
        let mut members = vec![Vec::new(); k];
        for (i, &t) in tier_of.iter().enumerate() {
            if t == 0 || t > k {
                return Err(BenchError::invalid(
                    "tier",
                    format!(
                        "dataset '{}' has tier {t}, outside 1..={k} (K mismatch)",
                        datasets[i].name
                    ),
                ));
            }
            members[t - 1].push(i);
        }
        let quality = members
            .iter()
            .map(|m| {
                if m.is_empty() {
                    0.0
                } else {
                    m.iter().map(|&i| datasets[i].quality).sum::<f64>() / m.len() as f64
                }
            })
            .collect();
        let diversity = members
            .iter()
            .map(|m| {
                m.iter()
                    .flat_map(|&i| datasets[i].embodiments.iter())
                    .collect::<BTreeSet<_>>()
                    .len()
            })
            .collect();
        Ok(Tiering {
            k,
            tier_of,
            members,
            quality,
            diversity,
        })
    }
}

/// Tiers for a strategy with K tiers. All `tier: None` → percentile assignment ([`assign`]).
/// All `Some` → kept when every tier is in 1..=K and the largest is K (else a K-mismatch error).
/// A mix of both is an error.
pub fn tiering(input: &MixtureInput, k: usize) -> Result<Tiering> {
    input.validate()?;
    if k == 0 {
        return Err(BenchError::invalid("k", "0 tiers; K must be >= 1"));
    }
    let ds = &input.datasets;
    let given = ds.iter().filter(|d| d.tier.is_some()).count();
    if given == 0 {
        let q: Vec<f64> = ds.iter().map(|d| d.quality).collect();
        return Tiering::from_tiers(ds, assign(&q, k), k);
    }
    if given != ds.len() {
        return Err(BenchError::invalid(
            "tier",
            "some datasets have a tier and some do not; give all or none",
        ));
    }
    let tiers: Vec<usize> = ds.iter().map(|d| d.tier.unwrap_or(0)).collect();
    let max = tiers.iter().cloned().max().unwrap_or(0);
    if max != k {
        return Err(BenchError::invalid(
            "k",
            format!(
                "the input has {max} pre-assigned tiers but the strategy uses K = {k} (K mismatch)"
            ),
        ));
    }
    Tiering::from_tiers(ds, tiers, k)
}
