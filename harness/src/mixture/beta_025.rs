//! `beta-0.25`: Table 2: pyramidmix with beta-hat = 0.25 in Eq. (3)
use super::pyramidmix::PyramidMix;
use super::registry::Entry;

pub(crate) const ENTRY: Entry = Entry {
    name: "beta-0.25",
    about: "Table 2: pyramidmix with beta-hat = 0.25 in Eq. (3)",
    build: |cfg| {
        let mut s = PyramidMix::new("beta-0.25", cfg);
        s.beta = 0.25;
        Ok(Box::new(s))
    },
};
