//! One seeded episode of an environment under a controller, in a worker.
use crate::errors::Result;
use crate::python::py_err;
use crate::sim::{
    run_episode, Controller, EnvSpec, EpisodeOptions, EpisodeOutcome, ExpertController,
    PolicyController,
};
use crate::workers::{Job, WorkerContext};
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
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeJob {
    pub env: EnvSpec,
    pub seed: u64,
    pub controller: ControllerSpec,
    #[serde(default)]
    pub max_steps: Option<u64>,
}

impl Job for EpisodeJob {
    const KIND: &'static str = "episode";
    type Output = EpisodeOutcome;

    fn run(self, ctx: &mut WorkerContext) -> anyhow::Result<EpisodeOutcome> {
        Python::attach(|py| -> Result<EpisodeOutcome> {
            let mut controller: Box<dyn Controller<'_>> = match &self.controller {
                ControllerSpec::Expert { params } => {
                    let env = ctx.env(py, &self.env)?;
                    Box::new(ExpertController::new(env.expert(py, params)?))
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
                    Box::new(PolicyController::new(obj, task, &self.env.robot))
                }
            };
            let env = ctx.env(py, &self.env)?;
            let opts = EpisodeOptions {
                max_steps: self.max_steps,
                check_actions: true,
            };
            Ok(run_episode(
                py,
                env,
                controller.as_mut(),
                self.seed,
                &opts,
                None,
            ))
        })
        .map_err(Into::into)
    }
}
