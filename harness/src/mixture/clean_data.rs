//! `clean-data`: the clean-data reference row. Equal probability per dataset, like `uniform`,
//! but over the preset's clean corpus (`clean_data = ...` in the preset: the corpus's datasets,
//! same tasks, robots and episode counts, recorded by the clean expert). It is not a mixture of
//! the corpus, and not a ceiling (on unseen robots it has scored below mixtures of the mixed
//! corpus): it says how much of the gap to the experts is the policy and how much is the data.
//! It was called `oracle` until 2026-12-20.
use super::entry::{Build, Corpus, Entry};
use super::uniform::Uniform;

pub const NAME: &str = "clean-data";

pub(crate) const ENTRY: Entry = Entry {
    name: NAME,
    label: "Clean-data reference",
    table1: false,
    table2: false,
    corpus: Corpus::Clean,
    about: "equal probability per dataset of the clean corpus (clean expert demonstrations of the same tasks, robots and episode counts): a reference, not a mixture and not a ceiling",
    build: Build::Own(|cfg| Ok(Box::new(Uniform { name: NAME, k: cfg.k }))),
};
