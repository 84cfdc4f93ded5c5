//! One seeded episode of an environment under a controller, in a worker.
use crate::errors::Result;
use crate::executor::{Job, WorkerContext};
use crate::python::py_err;
use crate::recording::{EpisodeMeta, EpisodeRecorder, StepFrame};
use crate::sim::{
    run_episode, Controller, EnvSpec, EpisodeOptions, EpisodeOutcome, ExpertController,
    PolicyController, Step,
};
use crate::workers::watchdog::{self, Blame};
use numpy::{PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};

/// Who acts in the episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "type")]
pub enum ControllerSpec {
    /// The task's scripted expert with parameters (null = the clean expert).
    Expert {
        #[serde(default)]
        params: serde_json::Value,
    },
    /// A trained policy file written by `policies.export.save_policy`; `task_text` is the task
    /// string of the policy's vocabulary (the datasets' `meta/tasks.parquet`), default the id.
    Policy {
        path: String,
        #[serde(default)]
        task_text: Option<String>,
    },
    /// An outside Python policy (`bench eval --policy module:factory`), loaded once per worker
    /// through `policies.outside.OutsideAdapter`; `task_text` as for `Policy`.
    Outside {
        policy: OutsidePolicy,
        #[serde(default)]
        task_text: Option<String>,
    },
}

/// Which outside policy to load: `spec` is `module:factory` or `file.py:factory`, `checkpoint`
/// goes to `factory(checkpoint=...)`, `search_path` is prepended to `sys.path` (the directory
/// `bench eval` was started in, so a module there imports).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutsidePolicy {
    pub spec: String,
    #[serde(default)]
    pub checkpoint: Option<String>,
    #[serde(default)]
    pub search_path: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeJob {
    pub env: EnvSpec,
    pub seed: u64,
    pub controller: ControllerSpec,
    #[serde(default)]
    pub max_steps: Option<u64>,
    /// Write a rerun recording of this episode.
    #[serde(default)]
    pub record: Option<RecordSpec>,
    /// Seconds the episode may take per control step (its deadline: step limit + 1 times this;
    /// None: [`crate::workers::watchdog::DEFAULT_STEP_BUDGET_S`]).
    #[serde(default)]
    pub step_budget_s: Option<f64>,
}

/// An outside policy's controller, with its `reset()`/`act()` marked as the policy's phase: a
/// hang or a process exit there is the policy's failed trial ([`watchdog::classify`]).
struct PolicyPhase<'py> {
    inner: Box<dyn Controller<'py> + 'py>,
    steps: u64,
}

impl<'py> Controller<'py> for PolicyPhase<'py> {
    fn reset(&mut self, obs: &crate::sim::Observation<'py>, seed: u64) -> Result<()> {
        watchdog::enter("policy reset()", Blame::Policy, 0);
        let r = self.inner.reset(obs, seed);
        watchdog::enter("the simulator", Blame::Infra, 0);
        r
    }

    fn act(&mut self, obs: &crate::sim::Observation<'py>) -> Result<Bound<'py, PyAny>> {
        watchdog::enter("policy act()", Blame::Policy, self.steps);
        let r = self.inner.act(obs);
        watchdog::enter("the simulator", Blame::Infra, self.steps);
        self.steps += 1;
        r
    }
}

/// A trained policy's or an expert's controller, counting its steps for the deadline's message
/// ("in the simulator at step N") without a phase-file write per step ([`watchdog::at_step`]).
struct Counted<'py> {
    inner: Box<dyn Controller<'py> + 'py>,
    steps: u64,
}

impl<'py> Controller<'py> for Counted<'py> {
    fn reset(&mut self, obs: &crate::sim::Observation<'py>, seed: u64) -> Result<()> {
        self.steps = 0;
        watchdog::at_step(0);
        self.inner.reset(obs, seed)
    }

    fn act(&mut self, obs: &crate::sim::Observation<'py>) -> Result<Bound<'py, PyAny>> {
        watchdog::at_step(self.steps);
        let r = self.inner.act(obs);
        self.steps += 1;
        r
    }
}

/// Where and under which identity an episode is recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordSpec {
    pub path: String,
    pub method: String,
    pub seed: u64,
    pub trial: u64,
}

impl Job for EpisodeJob {
    const KIND: &'static str = "episode";
    type Output = EpisodeOutcome;

    fn run(self, ctx: &mut WorkerContext) -> anyhow::Result<EpisodeOutcome> {
        watchdog::arm(watchdog::SETUP_DEADLINE, "setup", Blame::Infra);
        Python::attach(|py| -> anyhow::Result<EpisodeOutcome> {
            let mut controller: Box<dyn Controller<'_>> = match &self.controller {
                ControllerSpec::Expert { params } => {
                    let env = ctx.env(py, &self.env)?;
                    Box::new(Counted {
                        inner: Box::new(ExpertController::new(env.expert(py, params)?)),
                        steps: 0,
                    })
                }
                ControllerSpec::Policy { path, task_text } => {
                    let key = format!("policy:{path}");
                    let path = path.clone();
                    let obj = ctx.object(py, &key, |py| {
                        let m = crate::python::import(py, "policies.export")?;
                        m.call_method1("load_policy", (path.as_str(),))
                            .map_err(|e| py_err(py, &format!("load policy {path}"), e))
                    })?;
                    let task = task_text.as_deref().unwrap_or(&self.env.task);
                    Box::new(Counted {
                        inner: Box::new(PolicyController::new(obj, task, &self.env.robot)),
                        steps: 0,
                    })
                }
                ControllerSpec::Outside { policy, task_text } => {
                    let key = format!(
                        "outside:{}",
                        serde_json::to_string(policy).unwrap_or_else(|_| policy.spec.clone())
                    );
                    watchdog::enter("policy factory", Blame::Factory, 0);
                    let obj = ctx
                        .object(py, &key, |py| {
                            let m = crate::python::import(py, "policies.outside")?;
                            let kw = pyo3::types::PyDict::new(py);
                            kw.set_item("checkpoint", policy.checkpoint.as_deref())
                                .and_then(|_| kw.set_item("search_path", &policy.search_path))
                                .map_err(|e| py_err(py, "outside policy options", e))?;
                            m.call_method("OutsideAdapter", (policy.spec.as_str(),), Some(&kw))
                                .map_err(|e| py_err(py, &format!("load policy {}", policy.spec), e))
                        })
                        .map_err(|e| {
                            anyhow::anyhow!("{}{}: {e}", watchdog::FACTORY_TAG, policy.spec)
                        })?;
                    watchdog::enter("setup", Blame::Infra, 0);
                    let episode = obj
                        .call_method1(
                            "episode",
                            (
                                self.env.suite.as_str(),
                                self.env.task.as_str(),
                                self.env.robot.as_str(),
                                task_text.as_deref(),
                                self.env.options.get("controller").and_then(|c| c.as_str()),
                            ),
                        )
                        .map_err(|e| py_err(py, "outside policy episode", e))?;
                    Box::new(PolicyPhase {
                        inner: Box::new(ExpertController::new(episode)),
                        steps: 0,
                    })
                }
            };
            // The episode's own deadline: its step limit (and the reset) times the budget.
            let limit = self.max_steps.unwrap_or(ctx.env(py, &self.env)?.max_steps);
            let budget = self
                .step_budget_s
                .unwrap_or(watchdog::DEFAULT_STEP_BUDGET_S);
            watchdog::arm(
                watchdog::trial_deadline(limit, budget),
                "the simulator",
                Blame::Infra,
            );
            let opts = EpisodeOptions {
                max_steps: self.max_steps,
                check_actions: true,
            };
            let Some(rec) = &self.record else {
                let env = ctx.env(py, &self.env)?;
                return Ok(run_episode(
                    py,
                    env,
                    controller.as_mut(),
                    self.seed,
                    &opts,
                    None,
                ));
            };
            // Recorded episode: the static scene once per env, body poses every step.
            let env_obj = ctx.env(py, &self.env)?.py_object(py).clone();
            let key = format!("scene:{}", self.env.cache_key());
            let scene_obj = ctx.object(py, &key, |py| {
                crate::python::import(py, "envs.recording")?
                    .call_method1("EpisodeScene", (env_obj,))
                    .map_err(|e| py_err(py, "envs.recording.EpisodeScene", e))
            })?;
            let scene = ctx.scene(&key, || {
                scene_obj
                    .getattr("scene")
                    .and_then(|s| s.extract::<String>())
                    .map_err(|e| py_err(py, "scene json", e))
            })?;
            let meta = EpisodeMeta {
                task: self.env.task.clone(),
                robot: self.env.robot.clone(),
                method: rec.method.clone(),
                seed: rec.seed,
                trial: rec.trial,
            };
            let env = ctx.env(py, &self.env)?;
            let mut recorder = EpisodeRecorder::new(meta, scene, env.max_steps as usize);
            let mut frame = StepFrame::default();
            let mut hook = |_: u64, action: &Bound<'_, PyAny>, step: &Step<'_>| -> Result<()> {
                let poses = scene_obj
                    .call_method0("poses")
                    .map_err(|e| py_err(py, "scene poses", e))?;
                let get = |i: usize| -> Result<Vec<f64>> {
                    poses
                        .get_item(i)
                        .and_then(|a| Ok(a.extract::<PyReadonlyArray1<f64>>()?.to_vec()?))
                        .map_err(|e| py_err(py, "scene poses", e))
                };
                frame.body_pos = get(0)?;
                frame.body_quat = get(1)?;
                frame.sim_time = poses
                    .get_item(2)
                    .and_then(|t| t.extract())
                    .map_err(|e| py_err(py, "scene time", e))?;
                frame.eef_pos = step.obs.array("eef_pos")?.to_vec().unwrap_or_default();
                frame.gripper = step
                    .obs
                    .array("gripper")?
                    .to_vec()
                    .ok()
                    .and_then(|g| g.first().copied())
                    .unwrap_or(0.0);
                frame.action = action
                    .extract::<PyReadonlyArray1<f64>>()
                    .map_err(|e| py_err(py, "action", e))?
                    .to_vec()
                    .unwrap_or_default();
                frame.reward = step.reward;
                frame.progress = step.progress;
                frame.success = step.success;
                recorder.push(&frame)
            };
            let out = run_episode(
                py,
                env,
                controller.as_mut(),
                self.seed,
                &opts,
                Some(&mut hook),
            );
            if !recorder.is_empty() {
                let failure = if out.success {
                    None
                } else {
                    Some(
                        out.error
                            .clone()
                            .unwrap_or_else(|| "no success within the step limit".into()),
                    )
                };
                recorder.write(std::path::Path::new(&rec.path), failure.as_deref())?;
            }
            Ok(out)
        })
    }
}
