//! Stage 4: evaluation trials as worker units, seeded from
//! (run seed, method, task, embodiment, trial index).
use super::Context;
use crate::errors::Result;
use crate::executor;
use crate::jobs::{ControllerSpec, EpisodeJob, RecordSpec};
use crate::progress::{self, Stage};
use crate::results::{Split, TrialKey, TrialLog, TrialRecord};
use crate::sim::{ControlPath, EnvSpec, EpisodeOutcome, PairInfo};
use std::collections::{BTreeMap, HashSet};

/// Which (task, robot) pairs a run evaluates, by split.
#[derive(Debug, Clone)]
pub struct EvalPlan {
    pub suite: String,
    pub tasks: Vec<String>,
    pub seen: Vec<String>,
    pub unseen: Vec<String>,
    pub pairs: Vec<PairInfo>,
    /// Task id -> the task string datasets and policies use.
    pub task_text: std::collections::BTreeMap<String, String>,
    /// Control path of the robosuite tasks.
    pub control: ControlPath,
}

impl EvalPlan {
    /// From the registry's pairs, keeping `robots_per_split` robots of each split (0 = all).
    pub fn new(pairs: Vec<PairInfo>, robots_per_split: usize) -> EvalPlan {
        let mut tasks: Vec<String> = Vec::new();
        let (mut seen, mut unseen): (Vec<String>, Vec<String>) = (Vec::new(), Vec::new());
        for p in &pairs {
            if !tasks.contains(&p.task) {
                tasks.push(p.task.clone());
            }
            let list = if p.split == Split::Unseen {
                &mut unseen
            } else {
                &mut seen
            };
            if !list.contains(&p.robot) {
                list.push(p.robot.clone());
            }
        }
        if robots_per_split > 0 {
            seen.truncate(robots_per_split);
            unseen.truncate(robots_per_split);
        }
        let pairs: Vec<PairInfo> = pairs
            .into_iter()
            .filter(|p| seen.contains(&p.robot) || unseen.contains(&p.robot))
            .collect();
        EvalPlan {
            suite: pairs.first().map(|p| p.suite.clone()).unwrap_or_default(),
            tasks,
            seen,
            unseen,
            pairs,
            task_text: Default::default(),
            control: ControlPath::default(),
        }
    }
}

/// One trial to run, with the identity it is logged under.
#[derive(Debug, Clone)]
pub struct EvalUnit {
    pub key: TrialKey,
    pub split: Split,
    pub job: EpisodeJob,
}

/// Trials of one trained policy not yet in `done`.
#[allow(clippy::too_many_arguments)]
pub fn eval_units(
    plan: &EvalPlan,
    method: &str,
    seed: u64,
    policy_path: &str,
    trials: u64,
    max_steps: Option<u64>,
    done: &HashSet<TrialKey>,
    record: u64,
    record_dir: &std::path::Path,
) -> Vec<EvalUnit> {
    let mut out = Vec::new();
    for p in &plan.pairs {
        for t in 0..trials {
            let key = TrialKey {
                method: method.into(),
                seed,
                task: p.task.clone(),
                embodiment: p.robot.clone(),
                trial: t,
            };
            if done.contains(&key) {
                continue;
            }
            out.push(EvalUnit {
                key,
                split: p.split,
                job: EpisodeJob {
                    env: EnvSpec::new(&p.suite, &p.task, &p.robot).with_control(plan.control),
                    seed: crate::seed::trial_seed(seed, method, &p.task, &p.robot, t),
                    controller: ControllerSpec::Policy {
                        path: policy_path.into(),
                        task_text: plan.task_text.get(&p.task).cloned(),
                    },
                    max_steps,
                    record: (t < record).then(|| RecordSpec {
                        path: record_dir
                            .join(format!(
                                "{method}-seed{seed}-{}-{}-trial{t}.rrd",
                                p.task, p.robot
                            ))
                            .to_string_lossy()
                            .into_owned(),
                        method: method.into(),
                        seed,
                        trial: t,
                    }),
                },
            });
        }
    }
    out
}

/// The log line of one finished unit; a unit whose worker failed twice is a failed trial with
/// the reason.
pub fn trial_record(unit: &EvalUnit, outcome: executor::UnitResult<EpisodeOutcome>) -> TrialRecord {
    let o = outcome.unwrap_or_else(|e| EpisodeOutcome {
        success: false,
        steps: 0,
        ret: 0.0,
        progress: 0.0,
        wall_s: 0.0,
        error: Some(format!("worker: {e}")),
    });
    TrialRecord {
        method: unit.key.method.clone(),
        seed: unit.key.seed,
        task: unit.key.task.clone(),
        embodiment: unit.key.embodiment.clone(),
        split: unit.split,
        trial: unit.key.trial,
        trial_seed: unit.job.seed,
        success: o.success,
        steps: o.steps,
        ret: o.ret,
        wall_s: o.wall_s,
        error: o.error,
    }
}

/// Runs `units`, appending one trial record per finished unit to `log` (and its file) as it
/// lands; returns how many ran. The caller brackets it with the [`Stage::Trials`] events.
pub fn run_trials(cx: &Context, units: &[EvalUnit], log: &mut TrialLog) -> Result<usize> {
    let jobs: Vec<EpisodeJob> = units.iter().map(|u| u.job.clone()).collect();
    let mut write_err = None;
    executor::run(cx.exec, &jobs, |i, r| {
        if let Err(e) = log.append(trial_record(&units[i], r)) {
            write_err.get_or_insert(e);
        }
        progress::unit(cx.reporter, Stage::Trials, None);
    })?;
    match write_err {
        Some(e) => Err(e),
        None => Ok(units.len()),
    }
}

/// The task strings of the collection side (`envs.collect.collect.TASK_TEXT`).
pub fn task_texts() -> crate::errors::Result<BTreeMap<String, String>> {
    use pyo3::prelude::*;
    Python::attach(|py| {
        crate::python::import(py, "envs.collect.collect")?
            .getattr("TASK_TEXT")
            .and_then(|d| d.extract::<BTreeMap<String, String>>())
            .map_err(|e| crate::python::py_err(py, "envs.collect.collect.TASK_TEXT", e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(task: &str, robot: &str, split: Split) -> PairInfo {
        PairInfo {
            suite: "robosuite".into(),
            task: task.into(),
            robot: robot.into(),
            split,
        }
    }

    fn plan() -> EvalPlan {
        EvalPlan::new(
            vec![
                pair("stack", "Panda", Split::Seen),
                pair("stack", "Sawyer", Split::Seen),
                pair("stack", "UR5e", Split::Unseen),
                pair("drawer", "Panda", Split::Seen),
                pair("drawer", "Sawyer", Split::Seen),
                pair("drawer", "UR5e", Split::Unseen),
            ],
            1,
        )
    }

    #[test]
    fn robots_per_split_keeps_the_first_of_each_split() {
        let p = plan();
        assert_eq!(p.seen, vec!["Panda"]);
        assert_eq!(p.unseen, vec!["UR5e"]);
        assert_eq!(p.tasks, vec!["stack", "drawer"]);
        assert_eq!(p.pairs.len(), 4);
    }

    #[test]
    fn units_skip_done_trials_and_seed_from_the_trial_identity() {
        let p = plan();
        let mut done = HashSet::new();
        done.insert(TrialKey {
            method: "uniform".into(),
            seed: 0,
            task: "stack".into(),
            embodiment: "Panda".into(),
            trial: 1,
        });
        let dir = std::path::Path::new("/tmp/rec");
        let units = eval_units(&p, "uniform", 0, "/p.pt", 3, Some(50), &done, 1, dir);
        assert_eq!(units.len(), 4 * 3 - 1);
        for u in &units {
            assert_eq!(
                u.job.seed,
                crate::seed::trial_seed(0, "uniform", &u.key.task, &u.key.embodiment, u.key.trial)
            );
            assert_eq!(
                u.job.record.is_some(),
                u.key.trial == 0,
                "first trial recorded"
            );
            assert_eq!(u.split == Split::Unseen, u.key.embodiment == "UR5e");
        }
        let again = eval_units(&p, "uniform", 0, "/p.pt", 3, Some(50), &done, 1, dir);
        let seeds: Vec<u64> = units.iter().map(|u| u.job.seed).collect();
        assert_eq!(seeds, again.iter().map(|u| u.job.seed).collect::<Vec<_>>());
    }
}
