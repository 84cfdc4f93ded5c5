//! `temperature`: dataset-level temperature sampling w_i ∝ N_i^{1/T} (§5.1, default T = 2).
use super::entry::{Build, Corpus, Entry};
use super::{tiers, Mixture, MixtureInput, Strategy, TrainingSignal};
use crate::errors::Result;

pub(crate) const ENTRY: Entry = Entry {
    name: "temperature",
    label: "Temp-T (T = 2)",
    table1: true,
    table2: false,
    corpus: Corpus::Main,
    about: "w_i ∝ N_i^(1/T) over datasets (T = 2 by default)",
    build: Build::Own(|cfg| {
        Ok(Box::new(Temperature {
            k: cfg.k,
            t: cfg.temperature,
        }))
    }),
};

struct Temperature {
    k: usize,
    t: f64,
}

impl Strategy for Temperature {
    fn name(&self) -> &str {
        "temperature"
    }
    fn initial_weights(&self, input: &MixtureInput) -> Result<Mixture> {
        let tiering = tiers::tiering(input, self.k)?;
        let sizes = input.sizes("temperature")?;
        // In log space: N^{1/T} = exp(ln N / T), shifted by the max for large N.
        let logs: Vec<f64> = sizes.iter().map(|n| n.ln() / self.t).collect();
        let m = logs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let raw = logs.iter().map(|l| (l - m).exp()).collect();
        Mixture::from_datasets("temperature", tiering, raw, None, None)
    }
    fn update_interval(&self, _total_steps: u64) -> Option<u64> {
        None
    }
    fn update(&mut self, current: &Mixture, _signal: &TrainingSignal) -> Result<Mixture> {
        Ok(current.clone())
    }
}
