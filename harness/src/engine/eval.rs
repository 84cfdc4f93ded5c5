//! Stage 4: evaluation trials as worker units, seeded from
//! (evaluation seed, task, embodiment, trial index) only: every method and training seed is
//! evaluated on the same episodes (`seed::trial_seed`).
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
pub struct EvalGrid {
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

impl EvalGrid {
    /// From the registry's pairs, keeping `robots_per_split` robots of each split (0 = all).
    pub fn new(pairs: Vec<PairInfo>, robots_per_split: usize) -> EvalGrid {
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
        EvalGrid {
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

/// Trials of one trained policy not yet in `done`, on the episodes of `eval_seed`.
#[allow(clippy::too_many_arguments)]
pub fn eval_units(
    plan: &EvalGrid,
    method: &str,
    seed: u64,
    eval_seed: u64,
    policy_path: &str,
    trials: u64,
    max_steps: Option<u64>,
    done: &HashSet<TrialKey>,
    record: u64,
    record_dir: &std::path::Path,
) -> Vec<EvalUnit> {
    let cells = TrialCells {
        method,
        seed,
        eval_seed,
        trials,
        max_steps,
        record,
        record_dir,
    };
    cells.units(plan, done, |p| ControllerSpec::Policy {
        path: policy_path.into(),
        task_text: plan.task_text.get(&p.task).cloned(),
    })
}

/// The trials of one (method, training seed) over a plan's cells: trial `t` of cell
/// (task, robot) gets `trial_seed(eval_seed, task, robot, t)`, the same episode for every method
/// and training seed, and the first `record` trials of each cell are recorded.
#[derive(Debug, Clone, Copy)]
pub struct TrialCells<'a> {
    pub method: &'a str,
    /// The training seed (the trial's identity, not its episode).
    pub seed: u64,
    /// The evaluation seed the episodes derive from.
    pub eval_seed: u64,
    pub trials: u64,
    pub max_steps: Option<u64>,
    pub record: u64,
    pub record_dir: &'a std::path::Path,
}

impl TrialCells<'_> {
    /// The units not yet in `done`, the controller of each cell from `controller`.
    pub fn units(
        &self,
        plan: &EvalGrid,
        done: &HashSet<TrialKey>,
        controller: impl Fn(&PairInfo) -> ControllerSpec,
    ) -> Vec<EvalUnit> {
        let (method, seed) = (self.method, self.seed);
        let mut out = Vec::new();
        for p in &plan.pairs {
            for t in 0..self.trials {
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
                        seed: crate::seed::trial_seed(self.eval_seed, &p.task, &p.robot, t),
                        controller: controller(p),
                        max_steps: self.max_steps,
                        record: (t < self.record).then(|| RecordSpec {
                            path: self
                                .record_dir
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
                        step_budget_s: None,
                    },
                });
            }
        }
        out
    }
}

/// The episode recordings' viewer layout, `recordings/episode.rbl` (`envs.recording_blueprint`),
/// written before any trial is recorded: every recording of the folder carries it inside
/// ([`crate::recording::BLUEPRINT_FILE`]).
pub fn write_episode_blueprint(record_dir: &std::path::Path) -> Result<()> {
    use pyo3::prelude::*;
    let path = record_dir.join(crate::recording::BLUEPRINT_FILE);
    Python::attach(|py| {
        crate::python::import(py, "envs.recording_blueprint")?
            .call_method1("save", (path.to_string_lossy().as_ref(),))
            .map(|_| ())
            .map_err(|e| crate::python::py_err(py, "envs.recording_blueprint.save", e))
    })
}

/// The log line of one finished unit; a unit that returned no outcome (its worker failed twice,
/// its recording could not be written, an I/O error) is a faulted trial with the reason: not an
/// outcome, redone on rerun.
pub fn trial_record(unit: &EvalUnit, outcome: executor::UnitResult<EpisodeOutcome>) -> TrialRecord {
    let (o, fault) = match outcome {
        Ok(o) => (o, None),
        // The outside policy hung or ended its process: its failed trial, with the reason.
        Err(e) if e.starts_with(crate::workers::watchdog::POLICY_TAG) => (
            EpisodeOutcome {
                success: false,
                steps: 0,
                ret: 0.0,
                progress: 0.0,
                wall_s: 0.0,
                error: Some(format!(
                    "policy {}",
                    &e[crate::workers::watchdog::POLICY_TAG.len()..]
                )),
            },
            None,
        ),
        Err(e) => (
            EpisodeOutcome {
                success: false,
                steps: 0,
                ret: 0.0,
                progress: 0.0,
                wall_s: 0.0,
                error: None,
            },
            Some(format!("worker: {e}")),
        ),
    };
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
        progress: o.progress,
        error: o.error,
        fault,
    }
}

/// Runs `units`, appending one trial record per finished unit to `log` (and its file) as it
/// lands; returns how many ran. The caller brackets it with the [`Stage::Trials`] events.
pub fn run_trials(cx: &Context, units: &[EvalUnit], log: &mut TrialLog) -> Result<usize> {
    let jobs: Vec<EpisodeJob> = units.iter().map(|u| u.job.clone()).collect();
    let mut write_err = None;
    let mut factory_err = None;
    executor::run(cx.exec, &jobs, |i, r| {
        // The outside policy's factory failed: one error of the run, no trial logged.
        if let Err(e) = &r {
            if let Some(why) = e.strip_prefix(crate::workers::watchdog::FACTORY_TAG) {
                factory_err.get_or_insert_with(|| why.to_string());
                return;
            }
        }
        if let Err(e) = log.append(trial_record(&units[i], r)) {
            write_err.get_or_insert(e);
        }
        progress::unit(cx.reporter, Stage::Trials, None);
    })?;
    if let Some(why) = factory_err {
        return Err(crate::errors::BenchError::invalid(
            "--policy",
            format!("the policy's factory failed in a worker: {why}"),
        ));
    }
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

    fn plan() -> EvalGrid {
        EvalGrid::new(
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
        let units = eval_units(&p, "uniform", 0, 5, "/p.pt", 3, Some(50), &done, 1, dir);
        assert_eq!(units.len(), 4 * 3 - 1);
        for u in &units {
            assert_eq!(
                u.job.seed,
                crate::seed::trial_seed(5, &u.key.task, &u.key.embodiment, u.key.trial)
            );
            assert_eq!(
                u.job.record.is_some(),
                u.key.trial == 0,
                "first trial recorded"
            );
            assert_eq!(u.split == Split::Unseen, u.key.embodiment == "UR5e");
        }
        let again = eval_units(&p, "uniform", 0, 5, "/p.pt", 3, Some(50), &done, 1, dir);
        let seeds: Vec<u64> = units.iter().map(|u| u.job.seed).collect();
        assert_eq!(seeds, again.iter().map(|u| u.job.seed).collect::<Vec<_>>());
    }

    /// The episode seeds of every (cell, trial) of one method's units.
    fn episodes(units: &[EvalUnit]) -> Vec<((String, String, u64), u64)> {
        units
            .iter()
            .map(|u| {
                let k = &u.key;
                ((k.task.clone(), k.embodiment.clone(), k.trial), u.job.seed)
            })
            .collect()
    }

    #[test]
    fn every_method_and_training_seed_meets_the_same_episodes_and_eval_seeds_are_disjoint() {
        let p = plan();
        let dir = std::path::Path::new("/tmp/rec");
        let none = HashSet::new();
        let uniform = eval_units(&p, "uniform", 0, 0, "/u.pt", 20, None, &none, 0, dir);
        let pyramid = eval_units(&p, "pyramidmix", 0, 0, "/p.pt", 20, None, &none, 0, dir);
        let pyramid_s1 = eval_units(&p, "pyramidmix", 1, 0, "/p1.pt", 20, None, &none, 0, dir);
        assert_eq!(
            episodes(&uniform),
            episodes(&pyramid),
            "methods share episodes"
        );
        assert_eq!(
            episodes(&pyramid),
            episodes(&pyramid_s1),
            "training seeds share episodes"
        );
        assert!(uniform.iter().zip(&pyramid_s1).all(|(a, b)| a.key != b.key));
        // Within one eval seed every (cell, trial) has its own episode.
        let seeds0: HashSet<u64> = uniform.iter().map(|u| u.job.seed).collect();
        assert_eq!(seeds0.len(), uniform.len());
        // Another eval seed: the same cells and trial indices, none of the episodes.
        let other = eval_units(&p, "uniform", 0, 1, "/u.pt", 20, None, &none, 0, dir);
        assert_eq!(other.len(), uniform.len());
        let seeds1: HashSet<u64> = other.iter().map(|u| u.job.seed).collect();
        assert_eq!(seeds1.len(), other.len());
        assert!(seeds0.is_disjoint(&seeds1), "eval seeds 0 and 1 overlap");
    }

    #[test]
    fn outside_cells_get_the_strategies_episodes_and_labels_stay_ours() {
        let p = plan();
        let dir = std::path::Path::new("/tmp/rec");
        let theirs = eval_units(
            &p,
            "uniform",
            2,
            3,
            "/p.pt",
            2,
            None,
            &HashSet::new(),
            0,
            dir,
        );
        let cells = TrialCells {
            method: "mine",
            seed: 2,
            eval_seed: 3,
            trials: 2,
            max_steps: None,
            record: 1,
            record_dir: dir,
        };
        let ours = cells.units(&p, &HashSet::new(), |_| ControllerSpec::Expert {
            params: serde_json::Value::Null,
        });
        assert_eq!(ours.len(), theirs.len());
        for (a, b) in ours.iter().zip(&theirs) {
            assert_eq!(a.job.seed, b.job.seed);
            assert_eq!(a.key.method, "mine");
            assert_eq!(
                (&a.key.task, &a.key.embodiment, a.key.trial),
                (&b.key.task, &b.key.embodiment, b.key.trial)
            );
        }
        let rec = ours[0].job.record.as_ref().expect("trial 0 recorded");
        assert!(
            rec.path.ends_with("mine-seed2-stack-Panda-trial0.rrd"),
            "{}",
            rec.path
        );
    }
}
