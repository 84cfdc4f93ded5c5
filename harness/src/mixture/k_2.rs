//! `k-2`: §5.5: pyramidmix with K = 2 tiers (median split)
use super::pyramidmix::PyramidMix;
use super::registry::Entry;

pub(crate) const ENTRY: Entry = Entry {
    name: "k-2",
    about: "§5.5: pyramidmix with K = 2 tiers (median split)",
    build: |cfg| {
        let mut s = PyramidMix::new("k-2", cfg);
        s.k = 2;
        Ok(Box::new(s))
    },
};
