//! `uniform`: equal probability per dataset.
use super::registry::{Build, Corpus, Entry};
use super::{tiers, Mixture, MixtureInput, Strategy, TrainingSignal};
use crate::errors::Result;

pub(crate) const ENTRY: Entry = Entry {
    name: "uniform",
    label: "Uniform",
    table1: true,
    table2: false,
    corpus: Corpus::Main,
    about: "equal probability per dataset",
    build: Build::Own(|cfg| Ok(Box::new(Uniform { k: cfg.k }))),
};

struct Uniform {
    k: usize,
}

impl Strategy for Uniform {
    fn name(&self) -> &str {
        "uniform"
    }
    fn initial_weights(&self, input: &MixtureInput) -> Result<Mixture> {
        let t = tiers::tiering(input, self.k)?;
        Mixture::from_datasets("uniform", t, vec![1.0; input.datasets.len()], None, None)
    }
    fn update_interval(&self, _total_steps: u64) -> Option<u64> {
        None
    }
    fn update(&mut self, current: &Mixture, _signal: &TrainingSignal) -> Result<Mixture> {
        Ok(current.clone())
    }
}
