//! `delta-short`: Table 2: pyramidmix with Delta = 0.2% of training (1k of 500k)
use super::pyramidmix::PyramidMix;
use super::registry::Entry;

pub(crate) const ENTRY: Entry = Entry {
    name: "delta-short",
    about: "Table 2: pyramidmix with Delta = 0.2% of training (1k of 500k)",
    build: |cfg| {
        let mut s = PyramidMix::new("delta-short", cfg);
        s.delta = Some(super::DELTA_SHORT);
        Ok(Box::new(s))
    },
};
