//! `pyramidmix-static`: Eq. (6): w ∝ q^alpha* over tiers (mu = 0), no online update
use super::pyramidmix::PyramidMix;
use super::registry::Entry;

pub(crate) const ENTRY: Entry = Entry {
    name: "pyramidmix-static",
    about: "Eq. (6): w ∝ q^alpha* over tiers (mu = 0), no online update",
    build: |cfg| {
        let mut s = PyramidMix::new("pyramidmix-static", cfg);
        s.coverage = false;
        s.delta = None;
        Ok(Box::new(s))
    },
};
