//! The Rust-owned episode loop.
use super::{check_action, Observation, SimEnv};
use crate::errors::Result;
use crate::python::py_err;
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Anything that maps observations to actions: a scripted expert or a trained policy.
pub trait Controller<'py> {
    fn reset(&mut self, obs: &Observation<'py>, seed: u64) -> Result<()>;
    fn act(&mut self, obs: &Observation<'py>) -> Result<Bound<'py, PyAny>>;
}

/// A Python object with `reset(obs, seed)` and `act(obs) -> ndarray` (experts and policies).
pub struct ExpertController<'py> {
    obj: Bound<'py, PyAny>,
}

impl<'py> ExpertController<'py> {
    pub fn new(obj: Bound<'py, PyAny>) -> Self {
        ExpertController { obj }
    }
}

impl<'py> Controller<'py> for ExpertController<'py> {
    fn reset(&mut self, obs: &Observation<'py>, seed: u64) -> Result<()> {
        self.obj
            .call_method1("reset", (obs.as_any(), seed))
            .map_err(|e| py_err(self.obj.py(), "controller.reset", e))?;
        Ok(())
    }

    fn act(&mut self, obs: &Observation<'py>) -> Result<Bound<'py, PyAny>> {
        self.obj
            .call_method1("act", (obs.as_any(),))
            .map_err(|e| py_err(self.obj.py(), "controller.act", e))
    }
}

/// A trained policy (`policies.export.Policy`): reset with the task and embodiment it acts for
/// (they select its task embedding and normalisation row), then `act(obs)`.
pub struct PolicyController<'py> {
    obj: Bound<'py, PyAny>,
    task: String,
    embodiment: String,
}

impl<'py> PolicyController<'py> {
    pub fn new(obj: Bound<'py, PyAny>, task: &str, embodiment: &str) -> Self {
        PolicyController {
            obj,
            task: task.into(),
            embodiment: embodiment.into(),
        }
    }
}

impl<'py> Controller<'py> for PolicyController<'py> {
    fn reset(&mut self, _obs: &Observation<'py>, _seed: u64) -> Result<()> {
        let py = self.obj.py();
        let kw = pyo3::types::PyDict::new(py);
        kw.set_item("task", self.task.as_str())
            .and_then(|_| kw.set_item("embodiment", self.embodiment.as_str()))
            .map_err(|e| py_err(py, "policy.reset", e))?;
        self.obj
            .call_method("reset", (), Some(&kw))
            .map_err(|e| py_err(py, "policy.reset", e))?;
        Ok(())
    }

    fn act(&mut self, obs: &Observation<'py>) -> Result<Bound<'py, PyAny>> {
        self.obj
            .call_method1("act", (obs.as_any(),))
            .map_err(|e| py_err(self.obj.py(), "policy.act", e))
    }
}

#[derive(Debug, Clone, Default)]
pub struct EpisodeOptions {
    /// Step limit; `None` uses the task's own.
    pub max_steps: Option<u64>,
    /// Validate every action (shape, finiteness) before stepping.
    pub check_actions: bool,
}

/// What one episode produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeOutcome {
    pub success: bool,
    pub steps: u64,
    #[serde(rename = "return")]
    pub ret: f64,
    pub progress: f64,
    pub wall_s: f64,
    pub error: Option<String>,
}

/// Per-step hook (recording, data collection); called after every step with the new obs and
/// the action that produced it.
pub type StepHook<'a, 'py> =
    dyn FnMut(u64, &Bound<'py, PyAny>, &super::Step<'py>) -> Result<()> + 'a;

/// Runs one seeded episode. Simulator and controller failures end the episode as failed with
/// the reason in `error`; they are not errors of the run.
pub fn run_episode<'py>(
    py: Python<'py>,
    env: &SimEnv,
    controller: &mut dyn Controller<'py>,
    seed: u64,
    opts: &EpisodeOptions,
    mut hook: Option<&mut StepHook<'_, 'py>>,
) -> EpisodeOutcome {
    let t0 = Instant::now();
    let limit = opts.max_steps.unwrap_or(env.max_steps);
    let mut out = EpisodeOutcome {
        success: false,
        steps: 0,
        ret: 0.0,
        progress: 0.0,
        wall_s: 0.0,
        error: None,
    };
    let result: Result<()> = (|| {
        let mut obs = env.reset(py, seed)?;
        controller.reset(&obs, seed)?;
        while out.steps < limit {
            let action = controller.act(&obs)?;
            if opts.check_actions {
                check_action(&action, env.action_dim)?;
            }
            let step = env.step(py, &action)?;
            out.steps += 1;
            out.ret += step.reward;
            out.progress = out.progress.max(step.progress);
            if let Some(h) = hook.as_mut() {
                h(out.steps, &action, &step)?;
            }
            if let Some(e) = step.error {
                out.error = Some(format!("simulator: {e}"));
                out.success = false;
                return Ok(());
            }
            if !step.reward.is_finite() {
                out.error = Some("simulator: non-finite reward".into());
                return Ok(());
            }
            if let Some(k) = step.obs.all_finite()? {
                out.error = Some(format!("simulator: non-finite observation '{k}'"));
                return Ok(());
            }
            if step.success {
                out.success = true;
                out.progress = 1.0;
                return Ok(());
            }
            if step.done {
                return Ok(());
            }
            obs = step.obs;
        }
        Ok(())
    })();
    if let Err(e) = result {
        out.success = false;
        out.error = Some(e.to_string());
    }
    out.wall_s = t0.elapsed().as_secs_f64();
    out
}
