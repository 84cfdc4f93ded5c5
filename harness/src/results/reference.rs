//! The regression reference (`reports/baselines/*.json`, `bench regress --baseline FILE`):
//! successes/trials per method × split and per method × split × task of one real run, with the
//! command and git revision that made it.
//! Written only by `bench regress --update RUN_DIR`, never by hand.
use super::{pool_trials, read_json, write_json, Split, TrialRecord};
use crate::errors::{BenchError, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const REFERENCE_FORMAT: u32 = 1;

/// Where the reference's numbers came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceSource {
    pub run_dir: String,
    pub preset: String,
    pub run_command: String,
    pub run_git_rev: String,
    pub seeds: Vec<u64>,
    pub trials: u64,
}

/// Successes out of trials for one method × split (`task` = None) or method × split × task.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReferenceGroup {
    pub method: String,
    pub split: Split,
    pub task: Option<String>,
    pub successes: u64,
    pub trials: u64,
}

/// A reference file.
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
        if b.format != REFERENCE_FORMAT {
            return Err(BenchError::Config {
                path: path.to_path_buf(),
                reason: format!(
                    "baseline format {} (this build reads {REFERENCE_FORMAT})",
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
        if b.groups
            .iter()
            .any(|g| g.successes > g.trials || g.trials == 0)
        {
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

/// Pools trials into groups: every method × split, then every method × split × task.
pub fn group_counts(trials: &[TrialRecord]) -> Vec<ReferenceGroup> {
    let m = pool_trials(trials, |t| {
        vec![
            (t.method.clone(), t.split, None),
            (t.method.clone(), t.split, Some(t.task.clone())),
        ]
    });
    let mut groups: Vec<ReferenceGroup> = m
        .into_iter()
        .map(|((method, split, task), c)| ReferenceGroup {
            method,
            split,
            task,
            successes: c.successes,
            trials: c.trials,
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
        };
        baseline(vec![g.clone()]).save(&p).unwrap();
        assert_eq!(Reference::load(&p).unwrap().groups, vec![g]);
    }
}
