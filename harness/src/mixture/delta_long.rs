//! `delta-long`: Table 2: pyramidmix with Delta = 10% of training (50k of 500k)
use super::pyramidmix::PyramidMix;
use super::registry::Entry;

pub(crate) const ENTRY: Entry = Entry {
    name: "delta-long",
    about: "Table 2: pyramidmix with Delta = 10% of training (50k of 500k)",
    build: |cfg| {
        let mut s = PyramidMix::new("delta-long", cfg);
        s.delta = Some(super::DELTA_LONG);
        Ok(Box::new(s))
    },
};
