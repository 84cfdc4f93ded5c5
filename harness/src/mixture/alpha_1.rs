//! `alpha-1`: Table 2: pyramidmix with alpha = 1 instead of alpha*
use super::pyramidmix::{AlphaRule, PyramidMix};
use super::registry::Entry;

pub(crate) const ENTRY: Entry = Entry {
    name: "alpha-1",
    about: "Table 2: pyramidmix with alpha = 1 instead of alpha*",
    build: |cfg| {
        let mut s = PyramidMix::new("alpha-1", cfg);
        s.alpha = AlphaRule::Fixed(1.0);
        Ok(Box::new(s))
    },
};
