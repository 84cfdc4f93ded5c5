//! `pyramidmix`: the full method (Algorithm 1): Eq. (2) coverage initialisation with α* from
//! Eq. (3), then the Eq. (7) update every Δ = 1% of training. The Table 2 ablations are this
//! type with the [`Override`]s of their row in [`super::ENTRIES`].
use super::entry::{Build, Corpus, Entry, Override};
use super::{
    expand, interval_from_fraction, tiers, within_tier_shares, Mixture, MixtureInput, SplitRule,
    Strategy, StrategyConfig, TrainingSignal, DELTA_DEFAULT,
};
use crate::errors::Result;
use crate::theory::closed_form::{alpha_star, coverage_weights, eq7_step, power_weights, rho};
use crate::theory::online::{project_to_anchor, AlignmentTarget};

pub(crate) const ENTRY: Entry = Entry {
    name: "pyramidmix",
    label: "PyramidMix (full)",
    table1: true,
    table2: false,
    corpus: Corpus::Main,
    about: "Eq. (2) coverage init with alpha* (Eq. 3) + Eq. (7) update every 1% of training",
    build: Build::PyramidMix(&[]),
};

impl PyramidMix {
    /// The full method with `overrides` applied.
    pub(crate) fn variant(
        name: &'static str,
        cfg: &StrategyConfig,
        overrides: &[Override],
    ) -> PyramidMix {
        let mut s = PyramidMix::new(name, cfg);
        for o in overrides {
            match *o {
                Override::Alpha(a) => s.alpha = AlphaRule::Fixed(a),
                Override::Beta(b) => s.beta = b,
                Override::K(k) => s.k = k,
                Override::NoCoverage => s.coverage = false,
                Override::UniformInit => s.init = Init::UniformDatasets,
                Override::Delta(d) => s.delta = Some(d),
                Override::Static => s.delta = None,
                Override::Target(t) => s.target = t,
                Override::Anchored => s.anchor = Some(cfg.anchor_factor),
                Override::Eta(e) => s.eta = e,
                Override::AlignBatch(f) => s.align_factor = f.max(1),
                Override::TwoBatch => s.two_batch = true,
                Override::AlignTrajectories => s.trajectories = true,
            }
        }
        s
    }
}

/// Which exponent the initialisation uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum AlphaRule {
    /// Eq. (3) with ρ = q_1/q_K over tier qualities.
    Star,
    Fixed(f64),
}

/// How the initial weights are formed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Init {
    /// Eq. (2)/(6) over tier qualities.
    Closed,
    /// Uniform over datasets (the `uniform` baseline), tier weights = member fractions.
    UniformDatasets,
}

#[derive(Debug, Clone)]
pub(crate) struct PyramidMix {
    pub name: &'static str,
    pub alpha: AlphaRule,
    pub beta: f64,
    pub k: usize,
    pub coverage: bool,
    pub init: Init,
    /// Δ as a fraction of the run; None = static.
    pub delta: Option<f64>,
    pub eta: f64,
    pub min_coverage: Option<f64>,
    pub coverage_rule: Option<super::CoverageRule>,
    pub split: SplitRule,
    /// What G_k aligns each tier with (Eq. 7: the mixture gradient).
    pub target: AlignmentTarget,
    /// Anchor factor c: weights kept within [w*/c, c w*] of the initialisation; None = free.
    pub anchor: Option<f64>,
    /// The alignment mini-batch as a multiple of the preset's `alignment_batch`.
    pub align_factor: usize,
    /// G_k from two independent alignment batches per tier (their cross Gram).
    pub two_batch: bool,
    /// Alignment batches of whole episodes (`alignment_batch` of them per tier).
    pub trajectories: bool,
}

impl PyramidMix {
    /// The full method's parameters from the config.
    pub fn new(name: &'static str, cfg: &StrategyConfig) -> Self {
        PyramidMix {
            name,
            alpha: AlphaRule::Star,
            beta: cfg.beta,
            k: cfg.k,
            coverage: true,
            init: Init::Closed,
            delta: Some(DELTA_DEFAULT),
            eta: cfg.eta,
            min_coverage: cfg.min_coverage,
            coverage_rule: cfg.coverage_rule,
            split: cfg.split,
            target: AlignmentTarget::Mixture,
            anchor: None,
            align_factor: 1,
            two_batch: false,
            trajectories: false,
        }
    }
}

impl Strategy for PyramidMix {
    fn name(&self) -> &str {
        self.name
    }

    fn initial_weights(&self, input: &MixtureInput) -> Result<Mixture> {
        let tiering = tiers::tiering(input, self.k)?;
        if self.init == Init::UniformDatasets {
            let n = input.datasets.len();
            return Mixture::from_datasets(self.name, tiering, vec![1.0; n], None, None);
        }
        let ne = tiering.nonempty();
        let q: Vec<f64> = ne.iter().map(|&t| tiering.quality[t]).collect();
        let d: Vec<f64> = ne.iter().map(|&t| tiering.diversity[t] as f64).collect();
        let alpha = match self.alpha {
            AlphaRule::Star => alpha_star(rho(&q)?, self.beta, ne.len())?,
            AlphaRule::Fixed(a) => a,
        };
        // α = 0 makes μ irrelevant in Eq. (2): coverage is not enforced (reported mu = None).
        let (w, mu) = if self.coverage && alpha > 0.0 {
            let floor = self
                .min_coverage
                .or_else(|| self.coverage_rule.map(|r| r.floor(&tiering)));
            match floor {
                Some(dmin) => {
                    let s = coverage_weights(&q, &d, alpha, dmin)?;
                    (s.weights, Some(s.mu))
                }
                None => (power_weights(&q, alpha)?, Some(0.0)),
            }
        } else {
            (power_weights(&q, alpha)?, None)
        };
        let tw = expand(&tiering, &ne, &w);
        let within = within_tier_shares(input, &tiering, self.split, self.name)?;
        let mut m = Mixture::from_tiers(self.name, tiering, tw, within, Some(alpha), mu);
        if self.anchor.is_some() {
            m.anchor = Some(m.tier_weights.clone());
        }
        Ok(m)
    }

    fn update_interval(&self, total_steps: u64) -> Option<u64> {
        interval_from_fraction(total_steps, self.delta?)
    }

    fn update(&mut self, current: &Mixture, signal: &TrainingSignal) -> Result<Mixture> {
        if self.delta.is_none() {
            return Ok(current.clone());
        }
        let g = signal.tier_alignment.as_deref().ok_or_else(|| {
            crate::errors::BenchError::invalid(
                "signal",
                format!(
                    "{} needs per-tier alignments G_k (tier_alignment)",
                    self.name
                ),
            )
        })?;
        let mut w = eq7_step(&current.tier_weights, g, self.eta)?;
        if let Some(c) = self.anchor {
            let anchor = current.anchor.as_deref().ok_or_else(|| {
                crate::errors::BenchError::invalid(
                    "mixture",
                    format!("{}: the current mixture carries no anchor w*", self.name),
                )
            })?;
            w = project_to_anchor(&w, anchor, c)?;
        }
        Ok(current.with_tier_weights(w))
    }

    fn alignment_target(&self) -> AlignmentTarget {
        self.target
    }

    fn alignment_batch_factor(&self) -> usize {
        self.align_factor
    }

    fn two_batch_alignment(&self) -> bool {
        self.two_batch
    }

    fn alignment_trajectories(&self) -> bool {
        self.trajectories
    }
}
