//! `remix-dro`: group-DRO dataset weights on excess loss against a reference policy, in the
//! style of Re-Mix (Hejna et al., 2024; DoReMi's update). Start uniform over datasets; every
//! Δ = 1% of training, with λ_i = max(L_i − L_ref,i, 0):
//!   w_i ← w_i·exp(η_dro·λ_i) / Σ_j w_j·exp(η_dro·λ_j),  then  w ← (1 − c)·w + c/n,
//! step η_dro = `StrategyConfig::dro_step` (default 1.0, DoReMi's) and smoothing
//! c = `dro_smoothing` (default 1e-3). The trainer supplies both per-dataset loss vectors.
use super::entry::{Build, Corpus, Entry};
use super::{
    interval_from_fraction, tiers, Mixture, MixtureInput, Strategy, TrainingSignal, DELTA_DEFAULT,
};
use crate::errors::{BenchError, Result};

pub(crate) const ENTRY: Entry = Entry {
    name: "remix-dro",
    label: "remix-dro",
    table1: true,
    table2: false,
    corpus: Corpus::Main,
    about: "group-DRO exponentiated gradient on excess loss vs a reference (Re-Mix/DoReMi style)",
    build: Build::Own(|cfg| {
        Ok(Box::new(RemixDro {
            k: cfg.k,
            step: cfg.dro_step,
            smoothing: cfg.dro_smoothing,
        }))
    }),
};

struct RemixDro {
    k: usize,
    step: f64,
    smoothing: f64,
}

fn losses<'a>(v: &'a Option<Vec<f64>>, name: &str, n: usize) -> Result<&'a [f64]> {
    let v = v
        .as_deref()
        .ok_or_else(|| BenchError::invalid("signal", format!("remix-dro needs {name}")))?;
    if v.len() != n {
        return Err(BenchError::invalid(
            name,
            format!("{} entries for {n} datasets", v.len()),
        ));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(BenchError::invalid(
            name,
            format!("entry {} is {}", i + 1, v[i]),
        ));
    }
    Ok(v)
}

impl Strategy for RemixDro {
    fn name(&self) -> &str {
        "remix-dro"
    }
    fn initial_weights(&self, input: &MixtureInput) -> Result<Mixture> {
        let t = tiers::tiering(input, self.k)?;
        Mixture::from_datasets("remix-dro", t, vec![1.0; input.datasets.len()], None, None)
    }
    fn update_interval(&self, total_steps: u64) -> Option<u64> {
        interval_from_fraction(total_steps, DELTA_DEFAULT)
    }
    fn update(&mut self, current: &Mixture, signal: &TrainingSignal) -> Result<Mixture> {
        let n = current.dataset_weights.len();
        let l = losses(&signal.dataset_losses, "dataset_losses", n)?;
        let r = losses(&signal.reference_losses, "reference_losses", n)?;
        let logs: Vec<f64> = current
            .dataset_weights
            .iter()
            .zip(l.iter().zip(r))
            .map(|(&w, (&li, &ri))| w.ln() + self.step * (li - ri).max(0.0))
            .collect();
        let m = logs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let e: Vec<f64> = logs.iter().map(|x| (x - m).exp()).collect();
        let s: f64 = e.iter().sum();
        let raw = e
            .iter()
            .map(|v| (1.0 - self.smoothing) * v / s + self.smoothing / n as f64)
            .collect();
        Mixture::from_datasets("remix-dro", current.tiering.clone(), raw, None, None)
    }
}
