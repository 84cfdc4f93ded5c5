//! `alpha-0`: Table 2: pyramidmix with alpha = 0 (uniform tier weights; mu has no effect) + Eq. (7)
use super::pyramidmix::{AlphaRule, PyramidMix};
use super::registry::Entry;

pub(crate) const ENTRY: Entry = Entry {
    name: "alpha-0",
    about: "Table 2: pyramidmix with alpha = 0 (uniform tier weights; mu has no effect) + Eq. (7)",
    build: |cfg| {
        let mut s = PyramidMix::new("alpha-0", cfg);
        s.alpha = AlphaRule::Fixed(0.0);
        Ok(Box::new(s))
    },
};
