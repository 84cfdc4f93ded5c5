//! Mixture strategies: every method the benchmark compares, behind one object-safe trait.
//!
//! Adding a strategy = one file here with a `pub(crate) const ENTRY: entry::Entry` and one
//! line in [`ENTRIES`]; a variant of `pyramidmix` (an ablation) = one row of [`ENTRIES`] naming
//! the [`Override`]s. The trainer calls, per run:
//! `registry::build(name, &cfg)?` → `initial_weights(&input)?` → every
//! `update_interval(total_steps)` steps `update(&current, &signal)?`.
use crate::errors::{BenchError, Result};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};

pub mod entry;
pub mod registry;
pub mod tiers;

pub mod clean_data;
mod exact_optimum;
mod octo_size_weighted;
mod pyramidmix;
mod quality_filter;
mod remix_dro;
mod schedule;
mod temperature;
mod uniform;

pub use crate::theory::online::AlignmentTarget;
pub use entry::{Build, Corpus, Entry, Override};
pub use schedule::{task_matched, task_shares, SWITCH_FRACTION};
use schedule::{Late, Schedule, COLLAPSE_TIER};
pub use tiers::Tiering;

/// The registry: one line per strategy, in the order `names()` lists them. A strategy with its
/// own type is one file here; a variant of the full method is one row (the parameters it
/// overrides), and the report reads its label and tables from the row.
pub(crate) const ENTRIES: &[Entry] = &[
    uniform::ENTRY,
    quality_filter::ENTRY,
    temperature::ENTRY,
    octo_size_weighted::ENTRY,
    Entry {
        name: "pyramidmix-static",
        label: "PyramidMix (static)",
        about: "Eq. (6): w ∝ q^alpha* over tiers (mu = 0), no online update",
        table1: true,
        table2: false,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::NoCoverage, Override::Static]),
    },
    Entry {
        name: "pyramidmix-coverage",
        label: "Static w* only (Eq. 2)",
        about: "Table 2's static w* only: the full method's Eq. (2) init w ∝ (q + mu D)^alpha*, smallest mu >= 0 meeting D_min, no online update",
        table1: true,
        table2: true,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::Static]),
    },
    pyramidmix::ENTRY,
    Entry {
        name: "alpha-1",
        label: "alpha-1",
        about: "Table 2: pyramidmix with alpha = 1 instead of alpha*",
        table1: false,
        table2: true,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::Alpha(1.0)]),
    },
    Entry {
        name: "alpha-0",
        label: "alpha-0",
        about:
            "Table 2: pyramidmix with alpha = 0 (uniform tier weights; mu has no effect) + Eq. (7)",
        table1: false,
        table2: true,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::Alpha(0.0)]),
    },
    Entry {
        name: "no-coverage",
        label: "no-coverage",
        about: "Table 2: pyramidmix without the coverage constraint (Eq. 6 init, mu = 0) + Eq. (7)",
        table1: false,
        table2: true,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::NoCoverage]),
    },
    Entry {
        name: "gradient-only",
        label: "gradient-only",
        about: "Table 2: uniform-over-datasets init + Eq. (7) (no static init)",
        table1: false,
        table2: true,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::UniformInit]),
    },
    Entry {
        name: "beta-0.25",
        label: "beta-0.25",
        about: "Table 2: pyramidmix with beta-hat = 0.25 in Eq. (3)",
        table1: false,
        table2: true,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::Beta(0.25)]),
    },
    Entry {
        name: "delta-short",
        label: "delta-short",
        about: "Table 2: pyramidmix with Delta = 0.2% of training (1k of 500k)",
        table1: false,
        table2: true,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::Delta(DELTA_SHORT)]),
    },
    Entry {
        name: "delta-long",
        label: "delta-long",
        about: "Table 2: pyramidmix with Delta = 10% of training (50k of 500k)",
        table1: false,
        table2: true,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::Delta(DELTA_LONG)]),
    },
    Entry {
        name: "k-2",
        label: "k-2",
        about: "§5.5: pyramidmix with K = 2 tiers (median split)",
        table1: false,
        table2: true,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::K(2)]),
    },
    Entry {
        name: "k-5",
        label: "k-5",
        about: "§5.5: pyramidmix with K = 5 tiers (quintile bands)",
        table1: false,
        table2: true,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::K(5)]),
    },
    Entry {
        name: "pyramidmix-heldout-align",
        label: "PyramidMix (held-out align)",
        about: "pyramidmix with G_k = cos(g_k, g_val), g_val the gradient of the clean held-out split (DoGE-style)",
        table1: false,
        table2: false,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::Target(AlignmentTarget::HeldOut)]),
    },
    Entry {
        name: "pyramidmix-loo",
        label: "PyramidMix (leave-one-out)",
        about: "pyramidmix with G_k = cos(g_k, sum_{j!=k} w_j g_j): a tier cannot align with itself",
        table1: false,
        table2: false,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::Target(AlignmentTarget::LeaveOneOut)]),
    },
    Entry {
        name: "pyramidmix-anchored",
        label: "PyramidMix (anchored)",
        about: "pyramidmix with the tier weights kept within a factor c (anchor_factor, default 2) of its Eq. (2) init w*",
        table1: false,
        table2: false,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::Anchored]),
    },
    Entry {
        name: "eta-0.01",
        label: "PyramidMix (eta = 0.01)",
        about: "issue 29: pyramidmix with Eq. (7) step size eta = 0.01 (eta = 0.1 is pyramidmix)",
        table1: false,
        table2: false,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::Eta(0.01)]),
    },
    Entry {
        name: "eta-0.03",
        label: "PyramidMix (eta = 0.03)",
        about: "issue 29: pyramidmix with Eq. (7) step size eta = 0.03 (eta = 0.1 is pyramidmix)",
        table1: false,
        table2: false,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::Eta(0.03)]),
    },
    Entry {
        name: "align-8x",
        label: "PyramidMix (8x alignment batch)",
        about: "issue 29: pyramidmix with each tier's alignment mini-batch 8x the preset's alignment_batch (less noise in G_k)",
        table1: false,
        table2: false,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::AlignBatch(8)]),
    },
    Entry {
        name: "pyramidmix-two-batch",
        label: "PyramidMix (two-batch G_k)",
        about: "issue 29: pyramidmix with G_k from two independent alignment mini-batches per tier (their symmetrised cross Gram: unbiased inner products and squared norms)",
        table1: false,
        table2: false,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::TwoBatch]),
    },
    Entry {
        name: "align-trajectories",
        label: "PyramidMix (trajectory alignment batch)",
        about: "issue 29: pyramidmix with each tier's alignment batch all frames of alignment_batch whole episodes (the paper's 128 trajectories), drawn with the training sampler's within-tier shares",
        table1: false,
        table2: false,
        corpus: Corpus::Main,
        build: Build::PyramidMix(&[Override::AlignTrajectories]),
    },
    Entry {
        name: "schedule-tier3",
        label: "Static, then Tier 3 at 78%",
        about: "issue 29 (a), the schedule alone: pyramidmix-static's weights, then from 78% of training (the median step Eq. 7 passed 0.95 in the full runs) all mass on Tier 3, the tier it collapsed onto",
        table1: true,
        table2: false,
        corpus: Corpus::Main,
        build: Build::Own(|cfg| Ok(Schedule::boxed("schedule-tier3", cfg, Late::Tier(COLLAPSE_TIER)))),
    },
    Entry {
        name: "schedule-quality-filter",
        label: "Static, then Quality-filter at 78%",
        about: "issue 29 (a) as the issue words it: pyramidmix-static's weights, then from 78% of training Quality-filter's (Tier 1 alone)",
        table1: true,
        table2: false,
        corpus: Corpus::Main,
        build: Build::Own(|cfg| Ok(Schedule::boxed("schedule-quality-filter", cfg, Late::Tier(1)))),
    },
    Entry {
        name: "schedule-tasks-tier3",
        label: "Static, then Tier 3's task mix at 78%",
        about: "issue 29 (b) for the measured collapse: pyramidmix-static's weights, then from 78% of training the quality-blind mixture of all datasets with Tier 3's per-task shares",
        table1: true,
        table2: false,
        corpus: Corpus::Main,
        build: Build::Own(|cfg| Ok(Schedule::boxed("schedule-tasks-tier3", cfg, Late::Tasks(COLLAPSE_TIER)))),
    },
    Entry {
        name: "schedule-tasks-tier1",
        label: "Static, then Tier 1's task mix at 78%",
        about: "issue 29 (b) as the issue words it: pyramidmix-static's weights, then from 78% of training the quality-blind mixture of all datasets with Tier 1's per-task shares",
        table1: true,
        table2: false,
        corpus: Corpus::Main,
        build: Build::Own(|cfg| Ok(Schedule::boxed("schedule-tasks-tier1", cfg, Late::Tasks(1)))),
    },
    exact_optimum::ENTRY,
    remix_dro::ENTRY,
    clean_data::ENTRY,
];

/// The alignment-target comparison of issue 20 (the report's block of it): the static start,
/// Eq. (7) as written and the three variants, in this order.
pub const ALIGNMENT_COMPARISON: &[&str] = &[
    "pyramidmix-static",
    "pyramidmix",
    "pyramidmix-heldout-align",
    "pyramidmix-loo",
    "pyramidmix-anchored",
];

/// Issue 29's controls and variants registered so far (the report and docs/theory.md name them;
/// each runs on the same episodes and seeds as `pyramidmix`).
pub const ISSUE29_VARIANTS: &[&str] = &[
    "eta-0.01",
    "eta-0.03",
    "align-8x",
    "pyramidmix-two-batch",
    "align-trajectories",
    "schedule-tier3",
    "schedule-quality-filter",
    "schedule-tasks-tier3",
    "schedule-tasks-tier1",
];

/// One source dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dataset {
    pub name: String,
    /// Proxy quality q = 1 / held-out loss (> 0).
    pub quality: f64,
    /// Number of trajectories (0 = unknown; strategies that need sizes refuse it).
    pub size: u64,
    /// Embodiments (robots) contributing to the dataset; D_k counts distinct names per tier.
    pub embodiments: Vec<String>,
    /// Pre-assigned tier (1 = best); `None` lets the strategy tier by percentiles.
    pub tier: Option<usize>,
}

/// What a strategy computes weights from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MixtureInput {
    pub datasets: Vec<Dataset>,
    /// Trajectories drawn over the whole training run (steps × batch). Used by `exact-optimum`'s
    /// epoch caps; `None` means N_draw = total corpus size (the paper's n_k = w_k N, N = Σ N_k).
    pub draws: Option<u64>,
    /// Each dataset's tasks (its manifest's `tasks`, input order; empty = not known), for the
    /// task-matched schedule. Old job files lack it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tasks: Vec<Vec<String>>,
}

impl MixtureInput {
    pub fn new(datasets: Vec<Dataset>) -> Self {
        MixtureInput {
            datasets,
            draws: None,
            tasks: Vec::new(),
        }
    }

    /// Non-empty; unique non-empty names; every quality finite and > 0.
    pub fn validate(&self) -> Result<()> {
        if self.datasets.is_empty() {
            return Err(BenchError::invalid("datasets", "empty input (no datasets)"));
        }
        let mut seen = BTreeSet::new();
        for d in &self.datasets {
            if d.name.is_empty() {
                return Err(BenchError::invalid(
                    "datasets",
                    "a dataset has an empty name",
                ));
            }
            if !seen.insert(d.name.as_str()) {
                return Err(BenchError::invalid(
                    "datasets",
                    format!("duplicate dataset name '{}'", d.name),
                ));
            }
            if !d.quality.is_finite() || d.quality <= 0.0 {
                return Err(BenchError::invalid(
                    "quality",
                    format!(
                        "dataset '{}' has q = {}; qualities must be finite and > 0",
                        d.name, d.quality
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Sizes as f64, refusing unknown (0) sizes for a strategy that needs them.
    pub fn sizes(&self, who: &str) -> Result<Vec<f64>> {
        for d in &self.datasets {
            if d.size == 0 {
                return Err(BenchError::invalid(
                    "sizes",
                    format!(
                        "dataset '{}' has no size (0); {who} needs dataset sizes",
                        d.name
                    ),
                ));
            }
        }
        Ok(self.datasets.iter().map(|d| d.size as f64).collect())
    }
}

/// How a tier's weight is split over its datasets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SplitRule {
    /// Equal share per dataset in the tier (default).
    #[default]
    Uniform,
    /// Share proportional to the dataset's trajectory count.
    SizeProportional,
}

impl std::str::FromStr for SplitRule {
    type Err = BenchError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "uniform" => Ok(SplitRule::Uniform),
            "size" | "size-proportional" => Ok(SplitRule::SizeProportional),
            _ => Err(BenchError::unknown(
                "split rule",
                s,
                &["uniform", "size-proportional"],
            )),
        }
    }
}

/// Shared strategy settings; each strategy reads what it needs (ablations override one).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StrategyConfig {
    /// Scaling exponent β̂ ([`crate::theory::check::PAPER_BETA`] is the paper's value until the trainer measures one).
    pub beta: f64,
    /// Temperature T of `temperature` (w ∝ N^{1/T}).
    pub temperature: f64,
    /// Number of quality tiers K.
    pub k: usize,
    /// Eq. (7) step size η.
    pub eta: f64,
    /// Coverage floor D_min for Σ w_k D_k ≥ D_min (None: no floor, μ = 0, unless
    /// `coverage_rule` derives one).
    pub min_coverage: Option<f64>,
    /// A rule deriving D_min from the corpus's tiers (exclusive with `min_coverage`); old job
    /// files lack it: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coverage_rule: Option<CoverageRule>,
    /// `octo-size-weighted` hand weights by dataset name (missing names: 1.0).
    pub hand_weights: BTreeMap<String, f64>,
    /// `exact-optimum`: no dataset drawn more than this many epochs (None: no cap).
    pub max_epochs: Option<f64>,
    /// How tier weights are split over a tier's datasets.
    pub split: SplitRule,
    /// `remix-dro` exponentiated-gradient step size (DoReMi's 1.0).
    pub dro_step: f64,
    /// `remix-dro` mixing with uniform after each step (DoReMi's 1e-3).
    pub dro_smoothing: f64,
    /// `pyramidmix-anchored`: the tier weights stay within this factor c of the initialisation
    /// w* (w*/c <= w <= c w*); c = 1 is the static method. Old job files lack it: the default.
    #[serde(default = "default_anchor_factor")]
    pub anchor_factor: f64,
}

/// How the coverage floor D_min of Eq. (2) is derived when no number is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CoverageRule {
    /// D_min = the coverage of equal tier weights, (1/K') Σ_k D_k over the K' non-empty tiers
    /// (Eq. 2's own α = 0 point): reweighting toward quality may not lower the expected number
    /// of embodiments seen below the quality-blind tier mixture's. Always reachable by Eq. (2):
    /// as μ → ∞, w ∝ D^α and Σ D^(α+1) / Σ D^α ≥ mean D for α ≥ 0 (Chebyshev's sum inequality).
    EqualTiers,
}

impl CoverageRule {
    pub fn name(self) -> &'static str {
        match self {
            CoverageRule::EqualTiers => "equal-tiers",
        }
    }

    /// D_min of this rule on `tiering` (0 with no non-empty tier).
    pub fn floor(self, tiering: &Tiering) -> f64 {
        match self {
            CoverageRule::EqualTiers => {
                let ne = tiering.nonempty();
                if ne.is_empty() {
                    return 0.0;
                }
                ne.iter().map(|&t| tiering.diversity[t] as f64).sum::<f64>() / ne.len() as f64
            }
        }
    }
}

impl std::str::FromStr for CoverageRule {
    type Err = BenchError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "equal-tiers" => Ok(CoverageRule::EqualTiers),
            _ => Err(BenchError::unknown("coverage rule", s, &["equal-tiers"])),
        }
    }
}

impl StrategyConfig {
    /// The coverage floor D_min on `tiering`: the given number, else the rule's, else none.
    pub fn coverage_floor(&self, tiering: &Tiering) -> Option<f64> {
        self.min_coverage
            .or_else(|| self.coverage_rule.map(|r| r.floor(tiering)))
    }
}

/// The documented default of [`StrategyConfig::anchor_factor`].
pub const ANCHOR_FACTOR_DEFAULT: f64 = 2.0;

fn default_anchor_factor() -> f64 {
    ANCHOR_FACTOR_DEFAULT
}

impl Default for StrategyConfig {
    fn default() -> Self {
        StrategyConfig {
            beta: crate::theory::check::PAPER_BETA,
            temperature: 2.0,
            k: 3,
            eta: 0.1,
            min_coverage: None,
            coverage_rule: None,
            hand_weights: BTreeMap::new(),
            max_epochs: None,
            split: SplitRule::Uniform,
            dro_step: 1.0,
            dro_smoothing: 1e-3,
            anchor_factor: ANCHOR_FACTOR_DEFAULT,
        }
    }
}

impl StrategyConfig {
    /// One-line errors naming the offending field.
    pub fn validate(&self) -> Result<()> {
        crate::theory::closed_form::check_beta(self.beta)?;
        if !self.temperature.is_finite() || self.temperature <= 0.0 {
            return Err(BenchError::invalid(
                "temperature",
                format!("T = {}; must be finite and > 0", self.temperature),
            ));
        }
        if self.k == 0 {
            return Err(BenchError::invalid("k", "0 tiers; K must be >= 1"));
        }
        if !self.eta.is_finite() || self.eta < 0.0 {
            return Err(BenchError::invalid(
                "eta",
                format!("{}; must be finite and >= 0", self.eta),
            ));
        }
        if let Some(d) = self.min_coverage {
            if !d.is_finite() || d < 0.0 {
                return Err(BenchError::invalid(
                    "min-coverage",
                    format!("{d}; must be finite and >= 0"),
                ));
            }
        }
        if let (Some(d), Some(r)) = (self.min_coverage, self.coverage_rule) {
            return Err(BenchError::invalid(
                "min-coverage",
                format!(
                    "D_min = {d} and the coverage rule '{}' both given; name one",
                    r.name()
                ),
            ));
        }
        if let Some(e) = self.max_epochs {
            if !e.is_finite() || e <= 0.0 {
                return Err(BenchError::invalid(
                    "max-epochs",
                    format!("{e}; must be finite and > 0"),
                ));
            }
        }
        for (n, w) in &self.hand_weights {
            if !w.is_finite() || *w < 0.0 {
                return Err(BenchError::invalid(
                    "hand-weights",
                    format!("'{n}' = {w}; must be finite and >= 0"),
                ));
            }
        }
        if !self.dro_step.is_finite() || self.dro_step < 0.0 {
            return Err(BenchError::invalid(
                "dro-step",
                format!("{}; must be finite and >= 0", self.dro_step),
            ));
        }
        if !self.anchor_factor.is_finite() || self.anchor_factor < 1.0 {
            return Err(BenchError::invalid(
                "anchor-factor",
                format!("{}; must be finite and >= 1", self.anchor_factor),
            ));
        }
        if !(0.0..=1.0).contains(&self.dro_smoothing) {
            return Err(BenchError::invalid(
                "dro-smoothing",
                format!("{}; must lie in [0, 1]", self.dro_smoothing),
            ));
        }
        Ok(())
    }
}

/// A mixture at both levels.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mixture {
    pub strategy: String,
    pub tiering: Tiering,
    /// Weight per tier (index 0 = Tier 1); sums to 1.
    pub tier_weights: Vec<f64>,
    /// Weight per dataset in input order; sums to 1; dataset i = tier weight × within_tier[i].
    pub dataset_weights: Vec<f64>,
    /// Each dataset's share of its tier.
    pub within_tier: Vec<f64>,
    /// The exponent used (Eq. 3's α* or an ablation's fixed α); None where not applicable.
    pub alpha: Option<f64>,
    /// Coverage multiplier μ of Eq. (2); None where no coverage constraint is used.
    pub mu: Option<f64>,
    /// Tier weights w* an anchored online update stays near (`pyramidmix-anchored`: its
    /// initialisation); None for every other strategy.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub anchor: Option<Vec<f64>>,
    /// Dataset weights a schedule switches to at its switch step (the issue-29 controls);
    /// None for every other strategy.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub switch_to: Option<Vec<f64>>,
}

impl Mixture {
    /// From tier weights (length K) and within-tier shares.
    pub fn from_tiers(
        strategy: &str,
        tiering: Tiering,
        tier_weights: Vec<f64>,
        within_tier: Vec<f64>,
        alpha: Option<f64>,
        mu: Option<f64>,
    ) -> Mixture {
        let dataset_weights = tiering
            .tier_of
            .iter()
            .zip(&within_tier)
            .map(|(&t, &s)| tier_weights[t - 1] * s)
            .collect();
        Mixture {
            strategy: strategy.to_string(),
            tiering,
            tier_weights,
            dataset_weights,
            within_tier,
            alpha,
            mu,
            anchor: None,
            switch_to: None,
        }
    }

    /// From dataset weights (normalised here); tier weights are the sums.
    pub fn from_datasets(
        strategy: &str,
        tiering: Tiering,
        raw: Vec<f64>,
        alpha: Option<f64>,
        mu: Option<f64>,
    ) -> Result<Mixture> {
        let s: f64 = raw.iter().sum();
        if s.is_nan() || s <= 0.0 || s.is_infinite() {
            return Err(BenchError::invalid(
                "weights",
                format!("{strategy}: all dataset weights are zero"),
            ));
        }
        let dataset_weights: Vec<f64> = raw.iter().map(|v| v / s).collect();
        let mut tier_weights = vec![0.0; tiering.k];
        for (i, &t) in tiering.tier_of.iter().enumerate() {
            tier_weights[t - 1] += dataset_weights[i];
        }
        let within_tier = tiering
            .tier_of
            .iter()
            .enumerate()
            .map(|(i, &t)| {
                let tw = tier_weights[t - 1];
                if tw > 0.0 {
                    dataset_weights[i] / tw
                } else {
                    1.0 / tiering.members[t - 1].len() as f64
                }
            })
            .collect();
        Ok(Mixture {
            strategy: strategy.to_string(),
            tiering,
            tier_weights,
            dataset_weights,
            within_tier,
            alpha,
            mu,
            anchor: None,
            switch_to: None,
        })
    }

    /// Same within-tier shares (and anchor), new tier weights.
    pub fn with_tier_weights(&self, tier_weights: Vec<f64>) -> Mixture {
        let mut m = Mixture::from_tiers(
            &self.strategy,
            self.tiering.clone(),
            tier_weights,
            self.within_tier.clone(),
            self.alpha,
            self.mu,
        );
        m.anchor.clone_from(&self.anchor);
        m.switch_to.clone_from(&self.switch_to);
        m
    }
}

/// What the trainer measured since the last update.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainingSignal {
    /// Training step at which the signal was taken.
    pub step: u64,
    /// G_k per tier (length K, index 0 = Tier 1) under the strategy's
    /// [`Strategy::alignment_target`]: cos(g_k, Σ_j w_j g_j) for Eq. (7).
    pub tier_alignment: Option<Vec<f64>>,
    /// Per-dataset training loss (input order), for `remix-dro`.
    pub dataset_losses: Option<Vec<f64>>,
    /// Per-dataset loss of the reference policy (input order), for `remix-dro`.
    pub reference_losses: Option<Vec<f64>>,
}

/// A mixture strategy. Object safe: the registry hands out `Box<dyn Strategy>`.
pub trait Strategy: Send {
    /// The registry name (the CLI's `--method`).
    fn name(&self) -> &str;
    /// The weights to start training with.
    fn initial_weights(&self, input: &MixtureInput) -> Result<Mixture>;
    /// Steps between online updates for a run of `total_steps`; None = static strategy.
    fn update_interval(&self, total_steps: u64) -> Option<u64>;
    /// One online update; static strategies return `current` unchanged.
    fn update(&mut self, current: &Mixture, signal: &TrainingSignal) -> Result<Mixture>;
    /// What the G_k of [`TrainingSignal::tier_alignment`] align each tier's gradient with
    /// (Eq. 7's mixture gradient unless a strategy says otherwise).
    fn alignment_target(&self) -> AlignmentTarget {
        AlignmentTarget::Mixture
    }
    /// The alignment mini-batch per tier as a multiple of the job's `alignment_batch` (1 unless
    /// a variant says otherwise).
    fn alignment_batch_factor(&self) -> usize {
        1
    }
    /// G_k from two independent alignment mini-batches per tier: the trainer returns their
    /// symmetrised cross Gram instead of one batch's Gram (false unless a variant says so).
    fn two_batch_alignment(&self) -> bool {
        false
    }
    /// Each tier's alignment batch is all frames of `alignment_batch` whole episodes instead of
    /// `alignment_batch` frames (false unless a variant says so).
    fn alignment_trajectories(&self) -> bool {
        false
    }
}

/// Δ as a fraction of the run: max(1, round(total × fraction)); None for a 0-step run.
pub fn interval_from_fraction(total_steps: u64, fraction: f64) -> Option<u64> {
    if total_steps == 0 {
        return None;
    }
    Some(((total_steps as f64 * fraction).round() as u64).max(1))
}

/// The paper's Δ = 5k of 500k steps.
pub const DELTA_DEFAULT: f64 = 0.01;
/// Table 2's Δ = 1k of 500k.
pub const DELTA_SHORT: f64 = 0.002;
/// Table 2's Δ = 50k of 500k.
pub const DELTA_LONG: f64 = 0.10;

/// Each dataset's share of its tier under a split rule.
pub fn within_tier_shares(
    input: &MixtureInput,
    tiering: &Tiering,
    rule: SplitRule,
    who: &str,
) -> Result<Vec<f64>> {
    let n = input.datasets.len();
    let mut out = vec![0.0; n];
    match rule {
        SplitRule::Uniform => {
            for m in &tiering.members {
                for &i in m {
                    out[i] = 1.0 / m.len() as f64;
                }
            }
        }
        SplitRule::SizeProportional => {
            let sizes = input.sizes(&format!("{who} with the size-proportional split"))?;
            for m in &tiering.members {
                let s: f64 = m.iter().map(|&i| sizes[i]).sum();
                for &i in m {
                    out[i] = sizes[i] / s;
                }
            }
        }
    }
    Ok(out)
}

/// Expands weights over the non-empty tiers to length K (zeros for empty tiers).
pub fn expand(tiering: &Tiering, nonempty: &[usize], w: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; tiering.k];
    for (j, &t) in nonempty.iter().enumerate() {
        out[t] = w[j];
    }
    out
}
