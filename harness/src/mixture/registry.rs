//! Strategies by name. The table itself is [`super::ENTRIES`] (one line per strategy file).
use super::entry::{Build, Corpus, Entry};
use super::pyramidmix::PyramidMix;
use super::{Strategy, StrategyConfig, ENTRIES};
use crate::errors::{BenchError, Result};

/// The registry line of `name`, if registered.
pub fn entry(name: &str) -> Option<&'static Entry> {
    ENTRIES.iter().find(|e| e.name == name)
}

/// The report's label of a method: its registry label, else the name itself.
pub fn label(name: &str) -> &str {
    entry(name).map_or(name, |e| e.label)
}

/// Table 2's rows (the ablations), in registry order.
pub fn ablations() -> Vec<&'static str> {
    ENTRIES
        .iter()
        .filter(|e| e.table2)
        .map(|e| e.name)
        .collect()
}

/// The corpus `name`'s policies train on (`Main` for unknown names).
pub fn corpus_of(name: &str) -> Corpus {
    entry(name).map_or(Corpus::Main, |e| e.corpus)
}

/// Strategies renamed, old name first: an old name is refused with its new one.
const RENAMED: &[(&str, &str)] = &[("oracle", super::clean_data::NAME)];

/// The new name of a renamed strategy (`oracle` is `clean-data` since 2026-12-20).
pub fn renamed(old: &str) -> Option<&'static str> {
    RENAMED.iter().find(|(o, _)| *o == old).map(|(_, n)| *n)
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
    match entry(name) {
        Some(e) => match e.build {
            Build::Own(f) => f(cfg),
            Build::PyramidMix(o) => Ok(Box::new(PyramidMix::variant(e.name, cfg, o))),
        },
        None => Err(BenchError::unknown("mixture strategy", name, &names())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mixture::entry::Override;

    #[test]
    fn only_the_clean_data_reference_trains_on_the_clean_corpus() {
        let clean: Vec<&str> = names()
            .into_iter()
            .filter(|n| corpus_of(n) == Corpus::Clean)
            .collect();
        assert_eq!(clean, ["clean-data"]);
        assert_eq!(corpus_of("no-such-method"), Corpus::Main);
        let e = entry("clean-data").unwrap();
        assert!(!e.table1 && !e.table2);
        assert!(entry("oracle").is_none());
        assert_eq!(renamed("oracle"), Some("clean-data"));
        assert_eq!(renamed("uniform"), None);
    }

    #[test]
    fn table_2_rows_and_labels_come_from_the_registry() {
        // The paper's Table 2 variants (plus §5.5's K sweep), in its order.
        assert_eq!(
            ablations(),
            vec![
                "pyramidmix-coverage",
                "alpha-1",
                "alpha-0",
                "no-coverage",
                "gradient-only",
                "beta-0.25",
                "delta-short",
                "delta-long",
                "k-2",
                "k-5"
            ]
        );
        assert_eq!(label("pyramidmix"), "PyramidMix (full)");
        assert_eq!(label("temperature"), "Temp-T (T = 2)");
        assert_eq!(label("not-registered"), "not-registered");
    }

    #[test]
    fn a_variant_is_the_full_method_with_its_overrides() {
        let cfg = StrategyConfig::default();
        let full = PyramidMix::variant("pyramidmix", &cfg, &[]);
        let v = PyramidMix::variant("k-5", &cfg, &[Override::K(5), Override::Static]);
        assert_eq!((v.k, v.delta, v.beta), (5, None, full.beta));
        assert_eq!(full.delta, Some(super::super::DELTA_DEFAULT));
        for e in ENTRIES {
            let s = build(e.name, &cfg).expect("every entry builds");
            assert_eq!(s.name(), e.name);
        }
    }
}
