//! Deterministic seeds derived from named parts, e.g. (evaluation seed, task, embodiment, trial).
//!
//! The derivation is SHA-256 over the parts joined with an unambiguous separator, truncated to 63
//! bits so that every simulator and numpy accepts it. It never depends on the process, the worker
//! or the order in which units run.
use sha2::{Digest, Sha256};

/// One part of a seed derivation.
pub enum SeedPart<'a> {
    Int(u64),
    Str(&'a str),
}

impl From<u64> for SeedPart<'_> {
    fn from(v: u64) -> Self {
        SeedPart::Int(v)
    }
}

impl<'a> From<&'a str> for SeedPart<'a> {
    fn from(v: &'a str) -> Self {
        SeedPart::Str(v)
    }
}

/// Derives a 63-bit seed from its parts.
pub fn derive(parts: &[SeedPart<'_>]) -> u64 {
    let mut h = Sha256::new();
    for p in parts {
        match p {
            SeedPart::Int(v) => {
                h.update(b"i");
                h.update(v.to_le_bytes());
            }
            SeedPart::Str(s) => {
                h.update(b"s");
                h.update((s.len() as u64).to_le_bytes());
                h.update(s.as_bytes());
            }
        }
    }
    let d = h.finalize();
    let mut b = [0u8; 8];
    b.copy_from_slice(&d[..8]);
    u64::from_le_bytes(b) >> 1
}

/// The seed of one evaluation trial: trial `trial` of cell (task, embodiment) under evaluation
/// seed `eval_seed`. It depends on nothing else (not the method, not the training seed), so
/// every method and every training seed meets the same initial states (common evaluation
/// episodes) and trial `i` of two methods is a true pair; another `eval_seed` gives a fresh set.
pub fn trial_seed(eval_seed: u64, task: &str, embodiment: &str, trial: u64) -> u64 {
    derive(&[
        "episode".into(),
        eval_seed.into(),
        task.into(),
        embodiment.into(),
        trial.into(),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_parts_same_seed_and_parts_matter() {
        let a = trial_seed(0, "stack", "Panda", 3);
        assert_eq!(a, trial_seed(0, "stack", "Panda", 3));
        assert_ne!(a, trial_seed(0, "stack", "Panda", 4));
        assert_ne!(a, trial_seed(1, "stack", "Panda", 3));
        assert_ne!(a, trial_seed(0, "drawer", "Panda", 3));
        assert_ne!(a, trial_seed(0, "stack", "UR5e", 3));
        assert!(a < (1u64 << 63));
    }

    #[test]
    fn string_boundaries_are_unambiguous() {
        let a = derive(&["ab".into(), "c".into()]);
        let b = derive(&["a".into(), "bc".into()]);
        assert_ne!(a, b);
    }
}
