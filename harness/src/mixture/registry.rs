//! Strategies by name. The table itself is [`super::ENTRIES`] (one line per strategy file).
use super::{Strategy, StrategyConfig, ENTRIES};
use crate::errors::{BenchError, Result};

/// One registry line: a name, a one-line description and a constructor.
#[derive(Clone, Copy)]
pub struct Entry {
    pub name: &'static str,
    pub about: &'static str,
    pub build: fn(&StrategyConfig) -> Result<Box<dyn Strategy>>,
}

/// All strategy names, in registry order.
pub fn names() -> Vec<&'static str> {
    ENTRIES.iter().map(|e| e.name).collect()
}

/// All registry lines.
pub fn entries() -> &'static [Entry] {
    ENTRIES
}

/// Builds a strategy by name after validating the config; unknown names list the known ones.
pub fn build(name: &str, cfg: &StrategyConfig) -> Result<Box<dyn Strategy>> {
    cfg.validate()?;
    match ENTRIES.iter().find(|e| e.name == name) {
        Some(e) => (e.build)(cfg),
        None => Err(BenchError::unknown("mixture strategy", name, &names())),
    }
}
