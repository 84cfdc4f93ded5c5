//! One line of the strategy registry ([`super::ENTRIES`]): what a strategy is called, where
//! the report shows it, which corpus it trains on and how it is built (its own type, or the full
//! method with [`Override`]s).
use super::{Strategy, StrategyConfig};
use crate::errors::Result;
use crate::theory::online::AlignmentTarget;

/// One registry line: a name, the report's label for it, a one-line description, which of the
/// report's tables it is a row of, and how it is built.
#[derive(Clone, Copy)]
pub struct Entry {
    pub name: &'static str,
    /// The row name in the report's tables.
    pub label: &'static str,
    pub about: &'static str,
    /// A row of Table 1 (methods against `uniform`).
    pub table1: bool,
    /// A row of Table 2 (ablations against `pyramidmix`).
    pub table2: bool,
    /// Which corpus its policies train on.
    pub corpus: Corpus,
    pub build: Build,
}

/// The corpus a strategy's policies train on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Corpus {
    /// The preset's mixed-quality corpus: every mixture strategy.
    Main,
    /// The preset's clean corpus (the same datasets recorded by the clean expert): the
    /// clean-data reference row, not a mixture; reports show it apart from Tables 1 and 2.
    Clean,
}

/// How a strategy is constructed.
#[derive(Clone, Copy)]
pub enum Build {
    /// Its own type.
    Own(fn(&StrategyConfig) -> Result<Box<dyn Strategy>>),
    /// The full method (`pyramidmix`) with these parameters changed.
    PyramidMix(&'static [Override]),
}

/// One parameter of the full method that a variant changes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Override {
    /// A fixed α instead of α* (Eq. 3).
    Alpha(f64),
    /// β̂ in Eq. (3) instead of the measured one.
    Beta(f64),
    /// K tiers.
    K(usize),
    /// No coverage constraint (μ = 0).
    NoCoverage,
    /// Uniform-over-datasets initialisation instead of Eq. (2)/(6).
    UniformInit,
    /// Δ as a fraction of training.
    Delta(f64),
    /// No online update.
    Static,
    /// G_k aligned with this target instead of Eq. (7)'s mixture gradient.
    Target(AlignmentTarget),
    /// Eq. (7)'s step size η instead of the preset's.
    Eta(f64),
    /// Alignment mini-batches this many times the preset's `alignment_batch`.
    AlignBatch(usize),
    /// G_k from two independent alignment mini-batches per tier: the symmetrised cross Gram
    /// (G_A G_Bᵀ + G_B G_Aᵀ)/2, whose every entry (the diagonal too) is unbiased.
    TwoBatch,
    /// Each tier's alignment batch is all frames of `alignment_batch` whole episodes (the
    /// paper's "128 trajectories"), not `alignment_batch` frames.
    AlignTrajectories,
    /// After each Eq. (7) step, the KL projection onto w*/c <= w <= c w* (w* the
    /// initialisation, c = [`StrategyConfig::anchor_factor`]).
    Anchored,
}
