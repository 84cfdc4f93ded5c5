//! The regression baseline (`reports/baselines/*.json`): successes/trials per method × split and
//! per method × split × task of one real run, with the command and git revision that made it.
//! Written only by `bench regress --update RUN_DIR`, never by hand.
//!
//! Format 2 adds, per group, the successes/trials of every training seed (`per_seed`: the
//! between-run spread the gate tests against) and the run's fingerprint; format 1 files (no
//! per-seed counts) are still read, and the gate falls back to its trial-level test for them.
use super::{pool_trials, read_json, write_json, Split, TrialRecord};
use crate::errors::{BenchError, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const REFERENCE_FORMAT: u32 = 2;
/// Formats this build reads.
pub const REFERENCE_FORMATS_READ: [u32; 2] = [1, 2];

/// Where the baseline's numbers came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceSource {
    pub run_dir: String,
    pub preset: String,
    pub run_command: String,
    pub run_git_rev: String,
    pub seeds: Vec<u64>,
    pub trials: u64,
    /// The run's fingerprint (`run.json`); absent in format 1 files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingerprint: Option<super::fingerprint::Fingerprint>,
}

/// Successes out of trials of one training seed in a group.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SeedCounts {
    pub seed: u64,
    pub successes: u64,
    pub trials: u64,
}

impl SeedCounts {
    pub fn rate(&self) -> f64 {
        self.successes as f64 / self.trials.max(1) as f64
    }
}

/// Successes out of trials for one method × split (`task` = None) or method × split × task.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReferenceGroup {
    pub method: String,
    pub split: Split,
    pub task: Option<String>,
    pub successes: u64,
    pub trials: u64,
    /// Per training seed, in seed order (empty in format 1 files).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub per_seed: Vec<SeedCounts>,
}

impl ReferenceGroup {
    /// The per-seed success rates, in seed order.
    pub fn seed_rates(&self) -> Vec<f64> {
        self.per_seed.iter().map(SeedCounts::rate).collect()
    }
}

/// A baseline file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    pub format: u32,
    /// The `bench regress --update ...` command line that wrote this file.
    pub command: String,
    /// The git revision of the tree that wrote it.
    pub git_rev: String,
    /// Seconds since the Unix epoch.
    pub created_unix: u64,
    pub source: ReferenceSource,
    pub groups: Vec<ReferenceGroup>,
}

impl Reference {
    pub fn load(path: &Path) -> Result<Reference> {
        let b: Reference = read_json(path)?;
        if !REFERENCE_FORMATS_READ.contains(&b.format) {
            return Err(BenchError::Config {
                path: path.to_path_buf(),
                reason: format!(
                    "baseline format {} (this build reads {REFERENCE_FORMATS_READ:?})",
                    b.format
                ),
            });
        }
        if !b.groups.iter().any(|g| g.task.is_none()) {
            return Err(BenchError::Config {
                path: path.to_path_buf(),
                reason: "the baseline has no method x split groups, so it gates nothing; rebuild it with `bench regress --update RUN_DIR`".into(),
            });
        }
        if b.groups.iter().any(|g| {
            g.successes > g.trials
                || g.trials == 0
                || g.per_seed
                    .iter()
                    .any(|c| c.successes > c.trials || c.trials == 0)
        }) {
            return Err(BenchError::Config {
                path: path.to_path_buf(),
                reason: "a group has successes > trials or no trials".into(),
            });
        }
        Ok(b)
    }

    /// Writes the baseline atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        write_json(path, self)
    }
}

/// Pools trials into groups: every method × split, then every method × split × task, each with
/// its per-seed counts.
pub fn group_counts(trials: &[TrialRecord]) -> Vec<ReferenceGroup> {
    let m = pool_trials(trials, |t| {
        vec![
            (t.method.clone(), t.split, None, t.seed),
            (t.method.clone(), t.split, Some(t.task.clone()), t.seed),
        ]
    });
    let mut by: std::collections::BTreeMap<(String, Split, Option<String>), Vec<SeedCounts>> =
        std::collections::BTreeMap::new();
    for ((method, split, task, seed), c) in m {
        by.entry((method, split, task))
            .or_default()
            .push(SeedCounts {
                seed,
                successes: c.successes,
                trials: c.trials,
            });
    }
    let mut groups: Vec<ReferenceGroup> = by
        .into_iter()
        .map(|((method, split, task), mut per_seed)| {
            per_seed.sort_by_key(|c| c.seed);
            ReferenceGroup {
                method,
                split,
                task,
                successes: per_seed.iter().map(|c| c.successes).sum(),
                trials: per_seed.iter().map(|c| c.trials).sum(),
                per_seed,
            }
        })
        .collect();
    groups.sort_by(|a, b| {
        (a.task.is_some(), &a.method, a.split, &a.task).cmp(&(
            b.task.is_some(),
            &b.method,
            b.split,
            &b.task,
        ))
    });
    groups
}

#[cfg(test)]
mod tests {
    use super::*;

    fn baseline(groups: Vec<ReferenceGroup>) -> Reference {
        Reference {
            format: REFERENCE_FORMAT,
            command: "bench regress --update r".into(),
            git_rev: "x".into(),
            created_unix: 0,
            source: ReferenceSource {
                run_dir: "r".into(),
                preset: "smoke".into(),
                run_command: "bench run".into(),
                run_git_rev: "x".into(),
                seeds: vec![0],
                trials: 2,
                fingerprint: None,
            },
            groups,
        }
    }

    #[test]
    fn a_baseline_with_no_groups_is_refused() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("b.json");
        baseline(vec![]).save(&p).unwrap();
        let e = Reference::load(&p).unwrap_err().to_string();
        assert!(e.contains("no method x split groups"), "{e}");
        let g = ReferenceGroup {
            method: "uniform".into(),
            split: Split::Seen,
            task: None,
            successes: 1,
            trials: 2,
            per_seed: vec![],
        };
        baseline(vec![g.clone()]).save(&p).unwrap();
        assert_eq!(Reference::load(&p).unwrap().groups, vec![g]);
    }
}
