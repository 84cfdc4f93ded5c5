//! `oracle`: the ceiling row. Equal probability per dataset, like `uniform`, but over the
//! preset's oracle corpus (`oracle = ...` in the preset: the corpus's datasets, same tasks, robots
//! and episode counts, recorded by the clean expert). It is not a mixture of the corpus: it says
//! how much of the gap to the experts is the policy and how much is the data.
use super::entry::{Build, Corpus, Entry};
use super::uniform::Uniform;

pub const NAME: &str = "oracle";

pub(crate) const ENTRY: Entry = Entry {
    name: NAME,
    label: "Oracle (clean expert data)",
    table1: false,
    table2: false,
    corpus: Corpus::Oracle,
    about: "equal probability per dataset of the oracle corpus (clean expert demonstrations of the same tasks, robots and episode counts): a ceiling, not a mixture",
    build: Build::Own(|cfg| Ok(Box::new(Uniform { name: NAME, k: cfg.k }))),
};
