//! `pyramidmix-coverage`: Eq. (2): w ∝ (q + mu D)^alpha*, smallest mu >= 0 meeting D_min, no online update
use super::pyramidmix::PyramidMix;
use super::registry::Entry;

pub(crate) const ENTRY: Entry = Entry {
    name: "pyramidmix-coverage",
    about: "Eq. (2): w ∝ (q + mu D)^alpha*, smallest mu >= 0 meeting D_min, no online update",
    build: |cfg| {
        let mut s = PyramidMix::new("pyramidmix-coverage", cfg);
        s.delta = None;
        Ok(Box::new(s))
    },
};
