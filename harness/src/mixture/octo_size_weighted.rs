//! `octo-size-weighted`: Octo's released mixture, hand weight × dataset size (its
//! `balance_weights`): w_i ∝ h_i · N_i, h_i from `StrategyConfig::hand_weights` (default 1.0).
use super::entry::{Build, Corpus, Entry};
use super::{tiers, Mixture, MixtureInput, Strategy, TrainingSignal};
use crate::errors::{BenchError, Result};
use std::collections::BTreeMap;

pub(crate) const ENTRY: Entry = Entry {
    name: "octo-size-weighted",
    label: "octo-size-weighted",
    table1: true,
    table2: false,
    corpus: Corpus::Main,
    about: "w_i ∝ hand_weight_i × N_i (Octo's balance_weights; hand weights default 1.0)",
    build: Build::Own(|cfg| {
        Ok(Box::new(OctoSizeWeighted {
            k: cfg.k,
            hand: cfg.hand_weights.clone(),
        }))
    }),
};

struct OctoSizeWeighted {
    k: usize,
    hand: BTreeMap<String, f64>,
}

impl Strategy for OctoSizeWeighted {
    fn name(&self) -> &str {
        "octo-size-weighted"
    }
    fn initial_weights(&self, input: &MixtureInput) -> Result<Mixture> {
        let tiering = tiers::tiering(input, self.k)?;
        let sizes = input.sizes("octo-size-weighted")?;
        for name in self.hand.keys() {
            if !input.datasets.iter().any(|d| &d.name == name) {
                return Err(BenchError::invalid(
                    "hand-weights",
                    format!("'{name}' is not a dataset of the input"),
                ));
            }
        }
        let raw = input
            .datasets
            .iter()
            .zip(&sizes)
            .map(|(d, n)| self.hand.get(&d.name).copied().unwrap_or(1.0) * n)
            .collect();
        Mixture::from_datasets("octo-size-weighted", tiering, raw, None, None)
    }
    fn update_interval(&self, _total_steps: u64) -> Option<u64> {
        None
    }
    fn update(&mut self, current: &Mixture, _signal: &TrainingSignal) -> Result<Mixture> {
        Ok(current.clone())
    }
}
