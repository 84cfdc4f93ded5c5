//! `quality-filter`: Tier-1 datasets only, equal weights (§5.1).
use super::entry::{Build, Corpus, Entry};
use super::{tiers, Mixture, MixtureInput, Strategy, TrainingSignal};
use crate::errors::Result;

pub(crate) const ENTRY: Entry = Entry {
    name: "quality-filter",
    label: "Quality-filter",
    table1: true,
    table2: false,
    corpus: Corpus::Main,
    about: "Tier-1 datasets only, equal weights",
    build: Build::Own(|cfg| Ok(Box::new(QualityFilter { k: cfg.k }))),
};

struct QualityFilter {
    k: usize,
}

impl Strategy for QualityFilter {
    fn name(&self) -> &str {
        "quality-filter"
    }
    fn initial_weights(&self, input: &MixtureInput) -> Result<Mixture> {
        let t = tiers::tiering(input, self.k)?;
        // Tier 1 is never empty: the best dataset is always >= every cut point.
        let raw = t
            .tier_of
            .iter()
            .map(|&k| if k == 1 { 1.0 } else { 0.0 })
            .collect();
        Mixture::from_datasets("quality-filter", t, raw, None, None)
    }
    fn update_interval(&self, _total_steps: u64) -> Option<u64> {
        None
    }
    fn update(&mut self, current: &Mixture, _signal: &TrainingSignal) -> Result<Mixture> {
        Ok(current.clone())
    }
}
