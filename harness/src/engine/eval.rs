//! Stage 4: evaluation trials as worker units, seeded from
//! (run seed, method, task, embodiment, trial index).
use crate::jobs::{ControllerSpec, EpisodeJob};
use crate::results::{Split, TrialKey};
use crate::sim::{EnvSpec, PairInfo};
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
            let list = if p.split == "unseen" {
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
                split: if p.split == "unseen" {
                    Split::Unseen
                } else {
                    Split::Seen
                },
                job: EpisodeJob {
                    env: EnvSpec::new(&p.suite, &p.task, &p.robot),
                    seed: crate::seed::trial_seed(seed, method, &p.task, &p.robot, t),
                    controller: ControllerSpec::Policy {
                        path: policy_path.into(),
                        task_text: plan.task_text.get(&p.task).cloned(),
                    },
                    max_steps,
                },
            });
        }
    }
    out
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
