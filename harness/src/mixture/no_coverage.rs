//! `no-coverage`: Table 2: pyramidmix without the coverage constraint (Eq. 6 init, mu = 0) + Eq. (7)
use super::pyramidmix::PyramidMix;
use super::registry::Entry;

pub(crate) const ENTRY: Entry = Entry {
    name: "no-coverage",
    about: "Table 2: pyramidmix without the coverage constraint (Eq. 6 init, mu = 0) + Eq. (7)",
    build: |cfg| {
        let mut s = PyramidMix::new("no-coverage", cfg);
        s.coverage = false;
        Ok(Box::new(s))
    },
};
