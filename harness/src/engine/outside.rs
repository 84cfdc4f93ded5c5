//! `bench eval`: an outside Python policy (`module:factory`, protocol in `policies/outside.py`)
//! on the trials a `bench run` of the same preset uses: the same cells (tasks x seen + unseen
//! robots), step limit and recordings, the same episodes (`seed::trial_seed(eval_seed, task,
//! robot, trial)`, common to every method and training seed), and the same run-folder format
//! (`run.json`, `trials.jsonl`, `summary.json`), so `bench report` and `bench regress` read it.
//! The policy spec is kept in `outside.json`. Rerunning the same command runs only the missing
//! trials.
use super::{
    embodiments_of, now_rfc3339, run_trials, write_episode_blueprint, write_meta, Context,
    EvalGrid, TrialCells,
};
use crate::errors::{BenchError, Result};
use crate::jobs::{ControllerSpec, OutsidePolicy};
use crate::paths::git_rev;
use crate::progress::{self, Stage};
use crate::results::{self, RunMeta, Summary, TrialLog, TrialRecord};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Where the policy spec of a `bench eval` run folder is kept.
pub const OUTSIDE_FILE: &str = "outside.json";

/// Everything `bench eval` was asked for, resolved.
#[derive(Debug, Clone)]
pub struct OutsideRequest {
    pub preset: String,
    pub policy: OutsidePolicy,
    /// The method label of the trials (`trials.jsonl`'s `method`, recordings' names).
    pub name: String,
    /// The training-seed label of the trials (pairs them with a strategy's seed `seed`).
    pub seed: u64,
    /// The evaluation seed the episodes derive from.
    pub eval_seed: u64,
    pub trials: u64,
    pub max_steps: Option<u64>,
    /// Seconds a trial may take per control step (its deadline: the step limit times this).
    pub step_budget_s: Option<f64>,
    pub record: u64,
    pub out: PathBuf,
    pub command: String,
}

/// `outside.json`: which policy made the trials of the folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutsideMeta {
    pub name: String,
    pub policy: OutsidePolicy,
}

/// What an evaluation did.
#[derive(Debug, Clone)]
pub struct OutsideReport {
    pub planned: usize,
    pub ran: usize,
    pub already: usize,
    /// Trials (of the folder) that ended with an error, and the first reason.
    pub errors: usize,
    pub first_error: Option<String>,
    pub summary: Summary,
    /// Every trial of the folder.
    pub trials: Vec<TrialRecord>,
}

/// A method label for outside trials: letters, digits, `.`, `_`, `-` (it names files), and not
/// a strategy's name (a report would mistake the trials for that strategy's).
pub fn check_name(name: &str) -> Result<()> {
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
    {
        return Err(BenchError::invalid(
            "--name",
            format!("'{name}' must be non-empty letters, digits, '.', '_' or '-'"),
        ));
    }
    if crate::mixture::registry::names().contains(&name) {
        return Err(BenchError::invalid(
            "--name",
            format!(
                "'{name}' is a strategy's name; pick another (every method meets the same episodes, so its trials pair with {name}'s anyway)"
            ),
        ));
    }
    Ok(())
}

/// The default method label of a policy spec: `outside-<factory>`, sanitised.
pub fn default_name(spec: &str) -> String {
    let factory = spec.rsplit(':').next().unwrap_or(spec);
    let clean: String = factory
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '-'
            }
        })
        .collect();
    format!("outside-{clean}")
}

/// Resolves the spec in this process (imports the module, finds the factory, does not call it),
/// so a typo fails in one line before any worker starts; returns the factory's name.
pub fn check_policy(policy: &OutsidePolicy) -> Result<String> {
    use pyo3::prelude::*;
    Python::attach(|py| {
        let m = crate::python::import(py, "policies.outside")?;
        m.call_method1(
            "check_spec",
            (policy.spec.as_str(), policy.search_path.clone()),
        )
        .and_then(|s| s.extract::<String>())
        .map_err(|e| crate::python::py_err(py, &format!("policy {}", policy.spec), e))
    })
}

/// Runs the missing trials of `req` over `plan` on the context's executor, reporting to its
/// reporter (stage `trials`).
pub fn evaluate_outside(
    cx: &Context,
    req: &OutsideRequest,
    plan: &EvalGrid,
) -> Result<OutsideReport> {
    std::fs::create_dir_all(&req.out).map_err(|e| BenchError::io(&req.out, e))?;
    // One process per run folder; held until this function returns.
    let _lock = crate::paths::DirLock::acquire(&req.out)?;
    let meta = RunMeta {
        preset: req.preset.clone(),
        methods: vec![req.name.clone()],
        seeds: vec![req.seed],
        trials: req.trials,
        tasks: plan.tasks.clone(),
        embodiments: embodiments_of(plan),
        suite: plan.suite.clone(),
        started: now_rfc3339(),
        command: req.command.clone(),
        git_rev: git_rev(cx.root),
        controller: plan.control,
        n_datasets: None,
        eval_seed: Some(req.eval_seed),
        baselines: Vec::new(),
        beta: None,
        beta_source: None,
        corpus_fingerprint: None,
        fingerprint: None,
    };
    // What else an outside policy's trials depend on: the step cap and the code (the policy
    // itself is checked against outside.json below).
    let mut fields: super::fingerprint::Fields =
        vec![("max_steps".into(), serde_json::json!(req.max_steps))];
    fields.extend(super::fingerprint::code_field(cx.root)?);
    if write_meta(&req.out, &meta, &fields)? == super::MetaCheck::Legacy {
        cx.reporter
            .report(crate::progress::Event::Warning(super::legacy_warning(
                &req.out,
            )));
    }
    let outside = OutsideMeta {
        name: req.name.clone(),
        policy: req.policy.clone(),
    };
    let path = req.out.join(OUTSIDE_FILE);
    if path.exists() {
        let old: OutsideMeta = results::read_json(&path)?;
        if old != outside {
            return Err(BenchError::Config {
                path,
                reason:
                    "this run folder holds trials of another policy; pass --out to start a new one"
                        .into(),
            });
        }
    } else {
        results::write_json(&path, &outside)?;
    }
    let mut log = TrialLog::open(&req.out)?;
    let already = log.done().len();
    let record_dir = req.out.join("recordings");
    let cells = TrialCells {
        method: &req.name,
        seed: req.seed,
        eval_seed: req.eval_seed,
        trials: req.trials,
        max_steps: req.max_steps,
        record: req.record,
        record_dir: &record_dir,
    };
    let mut units = cells.units(plan, log.done(), |p| ControllerSpec::Outside {
        policy: req.policy.clone(),
        task_text: plan.task_text.get(&p.task).cloned(),
    });
    for u in &mut units {
        u.job.step_budget_s = req.step_budget_s;
    }
    if req.record > 0 && !units.is_empty() {
        write_episode_blueprint(&record_dir)?;
    }
    progress::started(cx.reporter, Stage::Trials, units.len());
    let ran = run_trials(cx, &units, &mut log)?;
    progress::finished(cx.reporter, Stage::Trials, "");
    let all = log.into_records();
    let errored: Vec<_> = all.iter().filter(|t| t.error.is_some()).collect();
    let summary = crate::stats::summary::write_summary_of(&req.out, &all)?;
    Ok(OutsideReport {
        planned: units.len() + already,
        ran,
        already,
        errors: errored.len(),
        first_error: errored.first().and_then(|t| t.error.clone()),
        summary,
        trials: all.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_file_safe_and_not_strategies() {
        assert!(check_name("my-policy_v2.1").is_ok());
        assert!(check_name("").is_err());
        assert!(check_name("a/b").is_err());
        let e = check_name("pyramidmix").unwrap_err().to_string();
        assert!(e.contains("strategy's name"), "{e}");
        assert_eq!(
            default_name("policies.examples.scripted_expert:make"),
            "outside-make"
        );
        assert_eq!(default_name("x.py:My Policy"), "outside-My-Policy");
        assert!(check_name(&default_name("m:f")).is_ok());
    }
}
