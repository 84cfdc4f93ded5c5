//! `oracle`: the ceiling row. Equal probability per dataset, like `uniform`, but over the
//! preset's oracle corpus (`oracle = ...` in the preset: the corpus's datasets, same tasks, robots
//! and episode counts, recorded by the clean expert). It is not a mixture of the corpus: it says
//! how much of the gap to the experts is the policy and how much is the data.
use super::registry::{Build, Corpus, Entry};
use super::{tiers, Mixture, MixtureInput, Strategy, TrainingSignal};
use crate::errors::Result;

pub const NAME: &str = "oracle";

pub(crate) const ENTRY: Entry = Entry {
    name: NAME,
    label: "Oracle (clean expert data)",
    table1: false,
    table2: false,
    corpus: Corpus::Oracle,
    about: "equal probability per dataset of the oracle corpus (clean expert demonstrations of the same tasks, robots and episode counts): a ceiling, not a mixture",
    build: Build::Own(|cfg| Ok(Box::new(Oracle { k: cfg.k }))),
};

struct Oracle {
    k: usize,
}

impl Strategy for Oracle {
    fn name(&self) -> &str {
        NAME
    }
    fn initial_weights(&self, input: &MixtureInput) -> Result<Mixture> {
        let t = tiers::tiering(input, self.k)?;
        Mixture::from_datasets(NAME, t, vec![1.0; input.datasets.len()], None, None)
    }
    fn update_interval(&self, _total_steps: u64) -> Option<u64> {
        None
    }
    fn update(&mut self, current: &Mixture, _signal: &TrainingSignal) -> Result<Mixture> {
        Ok(current.clone())
    }
}
