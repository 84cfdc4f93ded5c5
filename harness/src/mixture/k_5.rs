//! `k-5`: §5.5: pyramidmix with K = 5 tiers (quintile bands)
use super::pyramidmix::PyramidMix;
use super::registry::Entry;

pub(crate) const ENTRY: Entry = Entry {
    name: "k-5",
    about: "§5.5: pyramidmix with K = 5 tiers (quintile bands)",
    build: |cfg| {
        let mut s = PyramidMix::new("k-5", cfg);
        s.k = 5;
        Ok(Box::new(s))
    },
};
