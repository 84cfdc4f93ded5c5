//! What `trials.jsonl` admits: only trials of its own run. A line for a method or training seed
//! the run does not have, a trial seed that is not the episode of (eval seed, task, robot,
//! trial) (`seed::trial_seed`), or a second outcome of a trial that disagrees with the first is
//! refused in one line naming the file and line: the log was edited or mixed with another
//! run's, and no number read from it could be trusted.
use super::{
    read_json, read_trials_numbered, RunMeta, TrialKey, TrialRecord, RUN_FILE, TRIALS_FILE,
};
use crate::errors::{BenchError, Result};
use std::collections::HashMap;
use std::path::Path;

/// The records of `run_dir`'s log, checked against its `run.json` when there is one.
pub fn read_admitted(run_dir: &Path) -> Result<Vec<TrialRecord>> {
    let numbered = read_trials_numbered(run_dir)?;
    let meta_path = run_dir.join(RUN_FILE);
    if !meta_path.is_file() {
        return Ok(numbered.into_iter().map(|(_, r)| r).collect());
    }
    let meta: RunMeta = read_json(&meta_path)?;
    admit(run_dir, &meta, numbered)
}

/// Checks numbered records of `run_dir`'s log against the run's `meta`; the records, in order.
pub fn admit(
    run_dir: &Path,
    meta: &RunMeta,
    numbered: Vec<(usize, TrialRecord)>,
) -> Result<Vec<TrialRecord>> {
    let path = run_dir.join(TRIALS_FILE);
    let refuse = |line: usize, why: String| {
        BenchError::Config {
        path: path.clone(),
        reason: format!("line {line}: {why}; not a trial of this run (remove the line or start a new run folder)"),
    }
    };
    let mut first: HashMap<TrialKey, (usize, &TrialRecord)> = HashMap::new();
    for (line, r) in &numbered {
        if !meta.methods.contains(&r.method) {
            return Err(refuse(
                *line,
                format!(
                    "method '{}' is not one of the run's ({})",
                    r.method,
                    meta.methods.join(", ")
                ),
            ));
        }
        if !meta.seeds.contains(&r.seed) {
            return Err(refuse(
                *line,
                format!(
                    "training seed {} is not one of the run's {:?}",
                    r.seed, meta.seeds
                ),
            ));
        }
        if let Some(e) = meta.eval_seed {
            let want = crate::seed::trial_seed(e, &r.task, &r.embodiment, r.trial);
            if r.trial_seed != want {
                return Err(refuse(
                    *line,
                    format!(
                        "trial seed {} is not the episode of evaluation seed {e}, {} {} trial {} ({want})",
                        r.trial_seed, r.task, r.embodiment, r.trial
                    ),
                ));
            }
        }
        if r.fault.is_some() {
            continue;
        }
        match first.get(&r.key()) {
            Some((l0, r0)) if !same_outcome(r0, r) => {
                return Err(refuse(
                    *line,
                    format!(
                        "{} seed {} {} {} trial {} is logged at line {l0} with another outcome",
                        r.method, r.seed, r.task, r.embodiment, r.trial
                    ),
                ));
            }
            Some(_) => {}
            None => {
                first.insert(r.key(), (*line, r));
            }
        }
    }
    Ok(numbered.into_iter().map(|(_, r)| r).collect())
}

/// Two records of one trial agree (the same episode run twice gives the same outcome; only
/// the wall time may differ).
fn same_outcome(a: &TrialRecord, b: &TrialRecord) -> bool {
    a.success == b.success
        && a.steps == b.steps
        && a.ret.to_bits() == b.ret.to_bits()
        && a.error == b.error
        && a.split == b.split
}
