//! `uniform`: equal probability per dataset.
use super::entry::{Build, Corpus, Entry};
use super::{tiers, Mixture, MixtureInput, Strategy, TrainingSignal};
use crate::errors::Result;

pub(crate) const ENTRY: Entry = Entry {
    name: "uniform",
    label: "Uniform",
    table1: true,
    table2: false,
    corpus: Corpus::Main,
    about: "equal probability per dataset",
    build: Build::Own(|cfg| {
        Ok(Box::new(Uniform {
            name: "uniform",
            k: cfg.k,
        }))
    }),
};

/// Equal weight per dataset, never updated; `name` is the strategy it serves (`uniform`, or
/// `clean-data` on the clean corpus).
pub(crate) struct Uniform {
    pub name: &'static str,
    pub k: usize,
}

impl Strategy for Uniform {
    fn name(&self) -> &str {
        self.name
    }
    fn initial_weights(&self, input: &MixtureInput) -> Result<Mixture> {
        let t = tiers::tiering(input, self.k)?;
        Mixture::from_datasets(self.name, t, vec![1.0; input.datasets.len()], None, None)
    }
    fn update_interval(&self, _total_steps: u64) -> Option<u64> {
        None
    }
    fn update(&mut self, current: &Mixture, _signal: &TrainingSignal) -> Result<Mixture> {
        Ok(current.clone())
    }
}
