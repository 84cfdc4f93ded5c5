//! Proxy quality scores (paper §4.1): per dataset, a small policy trained on it alone, scored by
//! BC loss on one shared held-out split; q = 1 / loss. One unit per (dataset, seed), fanned out
//! to workers; results cached by `policies.quality` under (content hash, proxy config, seed).
use crate::corpus::{Dataset, GroundTruth, Scores};
use crate::errors::{BenchError, Result};
use crate::executor::{self, Executor};
use crate::jobs::PyCallJob;
use crate::mixture::tiers;
use crate::presets::QualityPreset;
use crate::results::QualityRow;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QualityTable {
    pub k: usize,
    /// The corpus's datasets, each with its [`Scores`].
    pub datasets: Vec<Dataset>,
    /// Mean pairwise Kendall τ-b of the per-seed rankings (None with one seed).
    pub kendall_tau: Option<f64>,
    /// Distinct embodiments per tier (index 0 = Tier 1).
    pub tier_diversity: Vec<usize>,
    pub proxy_seconds: f64,
    pub cached_units: u64,
    /// The proxy variant that made q (`crate::presets::QUALITY_VARIANTS`).
    #[serde(default = "paper")]
    pub variant: String,
    /// Each dataset's ground truth, in `datasets` order (issue 28).
    #[serde(default)]
    pub truth: Vec<GroundTruth>,
    /// Each dataset's downstream success, in `datasets` order, where the validate stage measured
    /// it (`crate::engine::validate`; empty without it).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub downstream: Vec<Option<f64>>,
}

fn paper() -> String {
    "paper".into()
}

#[derive(Debug, Clone, Deserialize)]
struct CellLoss {
    loss: f64,
}

#[derive(Debug, Deserialize)]
struct ScoreOut {
    heldout_loss: f64,
    seconds: f64,
    cached: bool,
    #[serde(default)]
    heldout_cells: BTreeMap<String, CellLoss>,
    #[serde(default)]
    covers: Vec<String>,
}

/// The variant whose q is each dataset's measured downstream value, not a proxy's
/// ([`downstream_q`]; applied by `crate::engine::validate::apply_variant` from the validate
/// stage's cache). Its proxies still train and report their own q per seed under [`PROXY_OF_DOWNSTREAM`].
pub const DOWNSTREAM: &str = "downstream";

/// The proxy definition whose q a `downstream` table keeps per seed (`q_per_seed`): the paper's.
pub const PROXY_OF_DOWNSTREAM: &str = "paper";

/// q of a dataset under the `downstream` variant: its downstream successes s over trials n,
/// Laplace-smoothed, (s + 1) / (n + 2), so never 0 (Eq. 3's ρ = q_1 / q_K stays finite) and
/// never 1.
pub fn downstream_q(successes: u64, trials: u64) -> f64 {
    (successes as f64 + 1.0) / (trials as f64 + 2.0)
}

/// One proxy seed's q of every dataset under `variant`, from each dataset's held-out loss
/// (`paper`: q = 1 / loss) or its per-cell losses `cells[k][c]` (`cell-norm`: q_k = 1 /
/// mean_c (l_kc / m_c), m_c the mean of l_jc over the datasets j; `covered`: the mean over the
/// held-out cells dataset k contains, `covers[k]`, all cells where it contains none).
pub fn variant_q(
    variant: &str,
    losses: &[f64],
    cells: &[BTreeMap<String, f64>],
    covers: &[Vec<String>],
) -> Result<Vec<f64>> {
    if variant == "paper" || variant == DOWNSTREAM {
        return Ok(losses.iter().map(|l| 1.0 / l).collect());
    }
    let names: BTreeSet<&String> = cells.iter().flat_map(|c| c.keys()).collect();
    let mut mean = BTreeMap::new();
    for c in &names {
        let v: Vec<f64> = cells.iter().filter_map(|m| m.get(*c).copied()).collect();
        if v.len() != cells.len() {
            return Err(BenchError::invalid(
                "quality cells",
                format!("held-out cell '{c}' is missing from some datasets' losses"),
            ));
        }
        mean.insert(c.as_str(), v.iter().sum::<f64>() / v.len() as f64);
    }
    if names.is_empty() {
        return Err(BenchError::invalid("quality cells", "no per-cell losses"));
    }
    let mut out = Vec::with_capacity(cells.len());
    for (k, m) in cells.iter().enumerate() {
        let keep: Vec<&str> = match variant {
            "covered" if covers[k].iter().any(|c| m.contains_key(c)) => covers[k]
                .iter()
                .map(String::as_str)
                .filter(|c| m.contains_key(*c))
                .collect(),
            "covered" | "cell-norm" => m.keys().map(String::as_str).collect(),
            other => {
                return Err(BenchError::invalid(
                    "quality.variant",
                    format!("'{other}' is unknown"),
                ))
            }
        };
        let norm: f64 = keep.iter().map(|c| m[*c] / mean[c]).sum::<f64>() / keep.len() as f64;
        out.push(1.0 / norm);
    }
    Ok(out)
}

/// Proxy config overrides for the preset's model and step count.
pub fn proxy_overrides(q: &QualityPreset) -> serde_json::Value {
    let mut o = serde_json::json!({"total_steps": q.steps});
    if q.model == "mlp" {
        o["model"] = serde_json::json!("mlp");
        o["model_params"] = serde_json::json!({});
        o["history"] = serde_json::json!(1);
    }
    o
}

/// `cache/quality/<key>.lock`, the key covering what a [`score`] call computes (datasets,
/// held-out split, proxy config, seeds); the scores themselves are written atomically by
/// `policies.quality`, each under its own content key.
fn lock_path(
    cache: &Path,
    datasets: &[Dataset],
    heldout: &[String],
    q: &QualityPreset,
    keys: Option<&FeatureKeys>,
) -> std::path::PathBuf {
    use sha2::{Digest, Sha256};
    let paths: Vec<&str> = datasets.iter().map(|d| d.path.as_str()).collect();
    let mut key = serde_json::json!([paths, heldout, proxy_overrides(q), q.seeds]);
    if let (Some(k), Some(a)) = (keys, key.as_array_mut()) {
        a.push(serde_json::json!([k.state, k.action]));
    }
    let key = key.to_string();
    let hex: String = Sha256::digest(key.as_bytes())
        .iter()
        .take(8)
        .map(|b| format!("{b:02x}"))
        .collect();
    cache.join(format!("{hex}.lock"))
}

/// Scores every dataset under every proxy seed and tiers them (K tiers by percentiles).
pub fn score(
    exec: &dyn Executor,
    root: &Path,
    datasets: &[Dataset],
    heldout: &[String],
    q: &QualityPreset,
    k: usize,
    on_done: impl FnMut(),
) -> Result<QualityTable> {
    score_features(exec, root, datasets, heldout, q, k, None, on_done)
}

/// The state and action features a user's own datasets learn from (`bench mix`,
/// `policies.own_data`); None in [`score_features`] = PyramidBench's own columns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureKeys {
    pub state: String,
    pub action: String,
}

/// [`score`], reading every dataset's frames from the features `keys` names (the same q:
/// 1 / held-out BC loss of the proxy trained on the dataset alone).
#[allow(clippy::too_many_arguments)]
pub fn score_features(
    exec: &dyn Executor,
    root: &Path,
    datasets: &[Dataset],
    heldout: &[String],
    q: &QualityPreset,
    k: usize,
    keys: Option<&FeatureKeys>,
    mut on_done: impl FnMut(),
) -> Result<QualityTable> {
    if datasets.is_empty() {
        return Err(BenchError::invalid("datasets", "nothing to score"));
    }
    if heldout.is_empty() {
        return Err(BenchError::invalid("heldout", "no held-out datasets"));
    }
    let cache = crate::paths::cache_dir(root).join("quality");
    let seeds = q.seeds as usize;
    // Two processes scoring the same datasets the same way: the second waits for the first
    // and then finds every score in the cache, instead of training the same proxies again.
    let _lock = crate::paths::FileLock::wait(&lock_path(&cache, datasets, heldout, q, keys))?;
    let mut units = Vec::new();
    for d in datasets {
        for s in 0..seeds {
            let mut args = serde_json::json!({
                "dataset": d.path,
                "heldout": heldout,
                "config": proxy_overrides(q),
                "seed": s,
                "cache_dir": cache.to_string_lossy(),
            });
            if q.variant != "paper" && q.variant != DOWNSTREAM {
                args["cells"] = serde_json::json!(true);
            }
            if let Some(k) = keys {
                args["state_key"] = serde_json::json!(k.state);
                args["action_key"] = serde_json::json!(k.action);
            }
            units.push(PyCallJob::new("policies.quality", "quality_score", args));
        }
    }
    let mut outs: Vec<Option<std::result::Result<ScoreOut, String>>> =
        (0..units.len()).map(|_| None).collect();
    executor::run(exec, &units, |i, r| {
        outs[i] = Some(r.and_then(|v| serde_json::from_value(v).map_err(|e| e.to_string())));
        on_done();
    })?;
    let (mut seconds, mut cached) = (0.0, 0u64);
    let mut raw_loss = vec![vec![0.0; datasets.len()]; seeds];
    let mut cells = vec![vec![BTreeMap::new(); datasets.len()]; seeds];
    let mut covers = vec![Vec::new(); datasets.len()];
    let mut losses = vec![0.0; datasets.len()];
    for (di, d) in datasets.iter().enumerate() {
        for (s, row) in raw_loss.iter_mut().enumerate() {
            match outs[di * seeds + s].take() {
                Some(Ok(o)) => {
                    row[di] = o.heldout_loss;
                    cells[s][di] = o
                        .heldout_cells
                        .iter()
                        .map(|(c, l)| (c.clone(), l.loss))
                        .collect();
                    covers[di] = o.covers;
                    losses[di] += o.heldout_loss / seeds as f64;
                    seconds += o.seconds;
                    cached += o.cached as u64;
                }
                Some(Err(e)) => {
                    return Err(BenchError::Worker {
                        worker: 0,
                        reason: format!("quality of '{}' (seed {s}): {e}", d.name),
                    })
                }
                None => {
                    return Err(BenchError::Worker {
                        worker: 0,
                        reason: format!("quality of '{}' did not finish", d.name),
                    })
                }
            }
        }
    }
    let per_seed = (0..seeds)
        .map(|s| variant_q(&q.variant, &raw_loss[s], &cells[s], &covers))
        .collect::<Result<Vec<_>>>()?;
    let truth = datasets
        .iter()
        .map(|d| GroundTruth::read(Path::new(&d.path)))
        .collect::<Result<Vec<_>>>()?;
    let q_mean: Vec<f64> = (0..datasets.len())
        .map(|i| per_seed.iter().map(|r| r[i]).sum::<f64>() / seeds as f64)
        .collect();
    let tier_of = tiers::assign(&q_mean, k);
    let tier_diversity = diversity(datasets, &tier_of, k);
    let entries = datasets
        .iter()
        .enumerate()
        .map(|(i, d)| Dataset {
            scores: Some(Scores {
                q: q_mean[i],
                q_per_seed: per_seed.iter().map(|r| r[i]).collect(),
                heldout_loss: losses[i],
                tier: tier_of[i],
            }),
            ..d.clone()
        })
        .collect();
    Ok(QualityTable {
        k,
        datasets: entries,
        kendall_tau: crate::stats::rank::mean_pairwise_tau(&per_seed),
        tier_diversity,
        proxy_seconds: seconds,
        cached_units: cached,
        variant: q.variant.clone(),
        truth,
        downstream: Vec::new(),
    })
}

/// Distinct embodiments per tier (index 0 = Tier 1) of `datasets` tiered as `tier_of`.
fn diversity(datasets: &[Dataset], tier_of: &[usize], k: usize) -> Vec<usize> {
    (0..k)
        .map(|t| {
            datasets
                .iter()
                .zip(tier_of)
                .filter(|(_, &tt)| tt == t + 1)
                .flat_map(|(d, _)| d.embodiments.iter().map(String::as_str))
                .collect::<BTreeSet<&str>>()
                .len()
        })
        .collect()
}

impl QualityTable {
    /// The `downstream` variant: every dataset's q becomes [`downstream_q`] of its downstream
    /// (successes, trials) in `counts` (`datasets` order), its tier and the tiers' diversity
    /// follow from those q (as for any variant), and `downstream` holds the success rates.
    /// `q_per_seed`, `heldout_loss` and `kendall_tau` stay the proxies' (the paper's q per proxy
    /// seed), so their stability stays measured.
    pub fn set_downstream_q(&mut self, counts: &[(u64, u64)]) -> Result<()> {
        if counts.len() != self.datasets.len() {
            return Err(BenchError::invalid(
                "downstream values",
                format!(
                    "{} values for {} datasets",
                    counts.len(),
                    self.datasets.len()
                ),
            ));
        }
        let q: Vec<f64> = counts.iter().map(|&(s, n)| downstream_q(s, n)).collect();
        let tier_of = tiers::assign(&q, self.k);
        for (i, d) in self.datasets.iter_mut().enumerate() {
            let s = d.scores.get_or_insert_with(|| Scores {
                q: 0.0,
                q_per_seed: Vec::new(),
                heldout_loss: f64::NAN,
                tier: 0,
            });
            s.q = q[i];
            s.tier = tier_of[i];
        }
        self.tier_diversity = diversity(&self.datasets, &tier_of, self.k);
        self.downstream = counts
            .iter()
            .map(|&(s, n)| Some(s as f64 / n.max(1) as f64))
            .collect();
        self.variant = DOWNSTREAM.into();
        Ok(())
    }

    /// The rows of a run's `quality.json`.
    pub fn rows(&self) -> Vec<QualityRow> {
        self.datasets
            .iter()
            .enumerate()
            .map(|(i, d)| {
                let (q, tier) = d.scores.as_ref().map_or((f64::NAN, 0), |s| (s.q, s.tier));
                let truth = self.truth.get(i).cloned().unwrap_or_default();
                QualityRow {
                    dataset: d.name.clone(),
                    profile: d.profile.clone(),
                    embodiments: d.embodiments.clone(),
                    size: d.episodes,
                    q,
                    tier: tier as u64,
                    q_per_seed: d
                        .scores
                        .as_ref()
                        .map_or_else(Vec::new, |s| s.q_per_seed.clone()),
                    intended_tier: truth.intended_tier,
                    label_error: truth.label_error,
                    failed_share: truth.failed_share,
                    variant: Some(self.variant.clone()),
                    downstream: self.downstream.get(i).copied().flatten(),
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dataset(name: &str, robot: &str, proxy_q: f64) -> Dataset {
        Dataset {
            name: name.into(),
            path: format!("/nowhere/{name}"),
            profile: "p".into(),
            embodiments: vec![robot.into()],
            episodes: 10,
            tasks: Vec::new(),
            scores: Some(Scores {
                q: proxy_q,
                q_per_seed: vec![proxy_q, proxy_q + 0.5],
                heldout_loss: 1.0 / proxy_q,
                tier: 1,
            }),
        }
    }

    #[test]
    fn downstream_q_is_laplace_smoothed_and_retiers_by_hand() {
        // Hand-derived: (19 + 1) / (20 + 2), (2 + 1) / (20 + 2), (0 + 1) / (40 + 2).
        assert_eq!(downstream_q(19, 20), 20.0 / 22.0);
        assert_eq!(downstream_q(2, 20), 3.0 / 22.0);
        assert_eq!(downstream_q(0, 40), 1.0 / 42.0);
        assert_eq!(downstream_q(0, 0), 0.5);
        // The proxy ranks them the other way round (q 3 > 2 > 1 in this order), so the
        // downstream tiers must come from the counts, not the proxy. Order: 2/20, 0/40, 19/20.
        let datasets = vec![
            dataset("mid", "Panda", 3.0),
            dataset("low", "Sawyer", 2.0),
            dataset("high", "Jaco", 1.0),
        ];
        let mut t = QualityTable {
            k: 3,
            datasets,
            kendall_tau: Some(0.25),
            tier_diversity: vec![1, 1, 1],
            proxy_seconds: 0.0,
            cached_units: 0,
            variant: DOWNSTREAM.into(),
            truth: Vec::new(),
            downstream: Vec::new(),
        };
        t.set_downstream_q(&[(2, 20), (0, 40), (19, 20)]).unwrap();
        let q: Vec<f64> = t.datasets.iter().map(|d| d.q().unwrap()).collect();
        assert_eq!(q, vec![3.0 / 22.0, 1.0 / 42.0, 20.0 / 22.0]);
        let tiers: Vec<usize> = t
            .datasets
            .iter()
            .map(|d| d.scores.as_ref().unwrap().tier)
            .collect();
        assert_eq!(tiers, vec![2, 3, 1], "high in Tier 1, mid in 2, low in 3");
        assert_eq!(t.tier_diversity, vec![1, 1, 1]);
        assert_eq!(
            t.downstream,
            vec![Some(0.1), Some(0.0), Some(0.95)],
            "the raw success rates"
        );
        // The proxies' own q per seed and their τ stay as measured.
        assert_eq!(
            t.datasets[0].scores.as_ref().unwrap().q_per_seed,
            vec![3.0, 3.5]
        );
        assert_eq!(t.kendall_tau, Some(0.25));
        // Eq. 3's ρ = q_1 / q_K on these tiers: finite although the Tier-3 dataset never
        // succeeded.
        let rho = crate::theory::closed_form::rho(&q).unwrap();
        assert!((rho - 20.0 * 42.0 / 22.0).abs() < 1e-12, "{rho}");
        assert!(
            crate::theory::closed_form::rho(&[0.1, 0.0, 0.95]).is_err(),
            "the raw rates would give ρ = 0.95 / 0"
        );
        let rows = t.rows();
        assert_eq!(rows[2].variant.as_deref(), Some(DOWNSTREAM));
        assert_eq!((rows[2].tier, rows[2].downstream), (1, Some(0.95)));
        assert!(
            t.set_downstream_q(&[(1, 2)]).is_err(),
            "one count per dataset"
        );
    }

    #[test]
    fn downstream_proxies_keep_the_papers_q() {
        let q = variant_q(DOWNSTREAM, &[0.5, 0.25], &[], &[]).unwrap();
        assert_eq!(q, vec![2.0, 4.0]);
    }
}
