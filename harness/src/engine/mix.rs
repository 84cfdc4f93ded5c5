//! `bench mix`: a mixture for a user's own LeRobot v3.0 datasets. The benchmark's procedure on
//! data it did not build: the features are read and checked ([`crate::own_data`]), the proxy is
//! trained on each dataset alone and scored on the user's held-out datasets (q = 1 / held-out BC
//! loss, [`crate::quality::score_features`]), the datasets are tiered by the benchmark's
//! percentile rule, β is given or the preset's or the paper's (said so), and the method's
//! registered strategy gives the weights. Nothing is trained on the mixture here.
use super::{strategy_config, Context, FALLBACK};
use crate::corpus::Dataset;
use crate::errors::{BenchError, Result};
use crate::mixture::{registry, Dataset as MixDataset, Mixture, MixtureInput, StrategyConfig};
use crate::own_data::{self, Features, KeyChoice, OwnDataset};
use crate::presets::Preset;
use crate::progress::{self, Stage};
use crate::quality::{self, FeatureKeys, QualityTable};
use std::path::PathBuf;

/// What `bench mix` was asked for, resolved.
#[derive(Debug, Clone)]
pub struct MixRequest {
    pub datasets: Vec<PathBuf>,
    pub heldout: Vec<PathBuf>,
    pub method: String,
    /// Supplies the proxy (`[quality]`: steps, seeds, model) and the strategy's K, η, β.
    pub preset: Preset,
    /// `--beta` (None: the preset's `[strategy] beta`, else the paper's value).
    pub beta: Option<f64>,
    pub keys: KeyChoice,
}

/// The scores, tiers and weights of a [`mix`] call.
#[derive(Debug, Clone)]
pub struct MixOutcome {
    pub method: String,
    pub features: Features,
    pub datasets: Vec<OwnDataset>,
    pub heldout: Vec<OwnDataset>,
    /// The quality stage's table (datasets in input order, each with its scores).
    pub table: QualityTable,
    pub mixture: Mixture,
    pub beta: f64,
    pub beta_source: String,
    /// The strategy's configuration the weights came from (η, the coverage floor or its rule,
    /// the tier split, the anchor factor): written to the JSON, so a training loop can rebuild
    /// the mixture (`policies/mix_file.py`).
    pub strategy: StrategyConfig,
    /// Eq. (7) updates per 500k steps when the method is online (None: static).
    pub update_interval: Option<u64>,
    /// What the numbers do and do not say (the report's caveats, for these datasets).
    pub caveats: Vec<String>,
}

/// Scores, tiers and weighs the request's datasets.
pub fn mix(cx: &Context, req: &MixRequest) -> Result<MixOutcome> {
    // The method first: a misspelt name costs no proxy training.
    let (beta, beta_source) = match (req.beta, req.preset.strategy.beta) {
        (Some(b), _) => (b, "given (--beta)".to_string()),
        (None, Some(b)) => (b, format!("the preset's ({})", req.preset.name)),
        (None, None) => (
            crate::theory::check::PAPER_BETA,
            format!("{FALLBACK} (these datasets' scaling law is not measured; set it with --beta)"),
        ),
    };
    if !(beta.is_finite() && beta > 0.0 && beta < 1.0) {
        return Err(BenchError::invalid(
            "--beta",
            format!("{beta}: β must be in (0, 1)"),
        ));
    }
    let cfg = strategy_config(&req.preset, beta);
    let strategy = registry::build(&req.method, &cfg)?;
    let (own, held, features) = own_data::inspect_all(&req.datasets, &req.heldout, &req.keys)?;
    let keys = FeatureKeys {
        state: features.state.key.clone(),
        action: features.action.key.clone(),
    };
    let records: Vec<Dataset> = own
        .iter()
        .map(|d| Dataset {
            name: d.name.clone(),
            path: d.path.to_string_lossy().into_owned(),
            profile: "own".into(),
            embodiments: d.embodiments.clone(),
            episodes: d.episodes,
            tasks: Vec::new(),
            scores: None,
        })
        .collect();
    let heldout: Vec<String> = held
        .iter()
        .map(|d| d.path.to_string_lossy().into_owned())
        .collect();
    let q = &req.preset.quality;
    if q.variant == quality::DOWNSTREAM {
        return Err(BenchError::invalid(
            "quality.variant 'downstream'",
            "your own datasets have no downstream value (it is measured on PyramidBench's tasks, `bench quality --validate`); pick a proxy variant (paper, cell-norm, covered)",
        ));
    }
    progress::started(
        cx.reporter,
        Stage::Quality,
        records.len() * q.seeds as usize,
    );
    let table = quality::score_features(
        cx.exec,
        cx.root,
        &records,
        &heldout,
        q,
        req.preset.strategy.k,
        Some(&keys),
        || progress::unit(cx.reporter, Stage::Quality, None),
    )?;
    progress::finished(cx.reporter, Stage::Quality, "");
    let input = MixtureInput::new(
        table
            .datasets
            .iter()
            .map(|d| MixDataset {
                name: d.name.clone(),
                quality: d.q().unwrap_or(f64::NAN),
                size: d.episodes,
                embodiments: d.embodiments.clone(),
                tier: None,
            })
            .collect(),
    );
    let mixture = strategy.initial_weights(&input)?;
    let update_interval = strategy.update_interval(500_000);
    let caveats = caveats(
        req,
        &table,
        &mixture,
        &beta_source,
        update_interval.is_some(),
    );
    Ok(MixOutcome {
        method: req.method.clone(),
        features,
        datasets: own,
        heldout: held,
        table,
        mixture,
        beta,
        beta_source,
        strategy: cfg,
        update_interval,
        caveats,
    })
}

/// The report's validity caveats, said of these datasets.
fn caveats(
    req: &MixRequest,
    table: &QualityTable,
    mixture: &Mixture,
    beta_source: &str,
    online: bool,
) -> Vec<String> {
    let q = &req.preset.quality;
    let mut out = vec![format!(
        "q = 1 / held-out BC loss of a small proxy ({} model, {} steps, trained on each dataset alone; the paper's is a 12M-parameter Transformer trained 50k steps): it says how well a dataset teaches the behaviour of the {} held-out dataset(s) given, not task success; held-out datasets of another behaviour rank the datasets by that behaviour.",
        q.model,
        q.steps,
        req.heldout.len()
    )];
    out.push(match table.kendall_tau {
        Some(tau) => format!(
            "Proxy seed stability: Kendall's τ of the rankings across {} proxy seeds = {tau:.3} (the paper reports 0.91); a low τ means the tiers are not a stable property of the data.",
            q.seeds
        ),
        None => "Proxy seed stability is not measured: one proxy seed (give --proxy-seeds 2 or more for Kendall's τ).".to_string(),
    });
    let empty = mixture
        .tiering
        .members
        .iter()
        .filter(|m| m.is_empty())
        .count();
    out.push(format!(
        "Tiers are percentile bands of q over these {} datasets (K = {}){}; with few datasets one dataset more or less moves the cut points.",
        table.datasets.len(),
        mixture.tiering.k,
        if empty > 0 {
            format!(", {empty} of them empty (weight 0; the strategy uses the non-empty tiers)")
        } else {
            String::new()
        }
    ));
    if beta_source.starts_with(FALLBACK) {
        out.push(format!(
            "β = {}: {beta_source}.",
            crate::theory::check::PAPER_BETA
        ));
    }
    if online {
        out.push(format!(
            "These are {}'s initial weights; it updates them online during training (Eq. 7, every Δ steps from per-tier gradient alignments: policies.sampling takes them through Mixture.update).",
            req.method
        ));
    }
    out.push("Nothing here trains a policy on the mixture: whether these weights beat uniform mixing on your data is untested (the benchmark's evidence is its own corpus, README Table 1).".to_string());
    out
}
