//! `gradient-only`: Table 2: uniform-over-datasets init + Eq. (7) (no static init)
use super::pyramidmix::{Init, PyramidMix};
use super::registry::Entry;

pub(crate) const ENTRY: Entry = Entry {
    name: "gradient-only",
    about: "Table 2: uniform-over-datasets init + Eq. (7) (no static init)",
    build: |cfg| {
        let mut s = PyramidMix::new("gradient-only", cfg);
        s.init = Init::UniformDatasets;
        Ok(Box::new(s))
    },
};
