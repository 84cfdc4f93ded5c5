//! The environment boundary: Rust owns the episode loop over Python simulators.
//!
//! Python side: `envs.registry.make(suite, task, robot, **options)` returns an object with
//! `reset(seed) -> dict[str, ndarray]`, `step(action) -> (obs, reward, done, info)`,
//! `expert(params)`, `close()` (contract in `envs/api.py`). Observations are read zero-copy as
//! `&[f64]` slices of the numpy arrays; actions go back to `step` as the very array the
//! controller produced, so the loop adds no conversions.
mod episode;
mod spec;

pub use episode::StepHook;
pub use episode::{
    run_episode, Controller, EpisodeOptions, EpisodeOutcome, ExpertController, PolicyController,
};
pub use spec::{filter_pairs, registry_pairs, ControlPath, EnvSpec, PairInfo, Split};

use crate::errors::{BenchError, Result};
use crate::python::{import, py_err};
use numpy::{PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

/// One live (suite, task, robot) environment, reused across episodes.
pub struct SimEnv {
    pub spec: EnvSpec,
    obj: Py<PyAny>,
    pub action_dim: usize,
    pub max_steps: u64,
}

/// A named-array observation, borrowed from Python for the current step.
pub struct Observation<'py> {
    dict: Bound<'py, PyDict>,
}

/// The outcome of one control step.
pub struct Step<'py> {
    pub obs: Observation<'py>,
    pub reward: f64,
    pub done: bool,
    pub success: bool,
    pub progress: f64,
    pub error: Option<String>,
}

impl<'py> Observation<'py> {
    pub fn from_any(obj: Bound<'py, PyAny>, context: &str) -> Result<Self> {
        let dict = obj.cast_into::<PyDict>().map_err(|_| BenchError::Python {
            context: context.into(),
            message: "observation is not a dict of arrays".into(),
        })?;
        Ok(Observation { dict })
    }

    /// The named array, zero-copy. The slice lives as long as the returned guard.
    pub fn array(&self, key: &str) -> Result<PyReadonlyArray1<'py, f64>> {
        let item = self
            .dict
            .get_item(key)
            .map_err(|e| py_err(self.dict.py(), "observation", e))?
            .ok_or_else(|| BenchError::Python {
                context: "observation".into(),
                message: format!("missing key '{key}'"),
            })?;
        item.extract::<PyReadonlyArray1<'py, f64>>()
            .map_err(|_| BenchError::Python {
                context: "observation".into(),
                message: format!("'{key}' is not a 1-D float64 array"),
            })
    }

    /// Keys of the observation, in the adapter's order.
    pub fn keys(&self) -> Vec<String> {
        self.dict
            .keys()
            .iter()
            .filter_map(|k| k.extract::<String>().ok())
            .collect()
    }

    /// True when every array of the observation is finite (NaN physics guard).
    pub fn all_finite(&self) -> Result<Option<String>> {
        for (k, v) in self.dict.iter() {
            if let Ok(a) = v.extract::<PyReadonlyArray1<'py, f64>>() {
                let ok = match a.as_slice() {
                    Ok(s) => s.iter().all(|x| x.is_finite()),
                    Err(_) => a.as_array().iter().all(|x| x.is_finite()),
                };
                if !ok {
                    return Ok(Some(k.extract::<String>().unwrap_or_else(|_| "?".into())));
                }
            }
        }
        Ok(None)
    }

    pub fn as_any(&self) -> &Bound<'py, PyAny> {
        self.dict.as_any()
    }
}

impl SimEnv {
    /// Builds the environment through `envs.registry.make`.
    pub fn make(py: Python<'_>, spec: &EnvSpec) -> Result<Self> {
        let registry = import(py, "envs.registry")?;
        let kwargs = PyDict::new(py);
        if let serde_json::Value::Object(map) = &spec.options {
            let json = import(py, "json")?;
            for (k, v) in map {
                let val = json
                    .call_method1("loads", (v.to_string(),))
                    .map_err(|e| py_err(py, "env options", e))?;
                kwargs
                    .set_item(k, val)
                    .map_err(|e| py_err(py, "env options", e))?;
            }
        }
        let obj = registry
            .call_method(
                "make",
                (spec.suite.as_str(), spec.task.as_str(), spec.robot.as_str()),
                Some(&kwargs),
            )
            .map_err(|e| py_err(py, &format!("make {}", spec.label()), e))?;
        let action_dim: usize = obj
            .getattr("action_dim")
            .and_then(|v| v.extract())
            .map_err(|e| py_err(py, "env.action_dim", e))?;
        let max_steps: u64 = obj
            .getattr("max_steps")
            .and_then(|v| v.extract())
            .map_err(|e| py_err(py, "env.max_steps", e))?;
        Ok(SimEnv {
            spec: spec.clone(),
            obj: obj.unbind(),
            action_dim,
            max_steps,
        })
    }

    pub fn py_object<'py>(&self, py: Python<'py>) -> &Bound<'py, PyAny> {
        self.obj.bind(py)
    }

    pub fn reset<'py>(&self, py: Python<'py>, seed: u64) -> Result<Observation<'py>> {
        let obs = self
            .obj
            .bind(py)
            .call_method1("reset", (seed,))
            .map_err(|e| py_err(py, &format!("reset {}", self.spec.label()), e))?;
        Observation::from_any(obs, "reset")
    }

    /// One control step with an action array produced by a controller.
    pub fn step<'py>(&self, py: Python<'py>, action: &Bound<'py, PyAny>) -> Result<Step<'py>> {
        let out = self
            .obj
            .bind(py)
            .call_method1("step", (action,))
            .map_err(|e| py_err(py, &format!("step {}", self.spec.label()), e))?;
        let tuple = out.cast_into::<PyTuple>().map_err(|_| BenchError::Python {
            context: "step".into(),
            message: "step() must return (obs, reward, done, info)".into(),
        })?;
        let bad = |what: &str| BenchError::Python {
            context: "step".into(),
            message: format!("step() returned a bad {what}"),
        };
        let obs = Observation::from_any(tuple.get_item(0).map_err(|_| bad("obs"))?, "step")?;
        let reward: f64 = tuple
            .get_item(1)
            .and_then(|v| v.extract())
            .map_err(|_| bad("reward"))?;
        let done: bool = tuple
            .get_item(2)
            .and_then(|v| v.extract())
            .map_err(|_| bad("done"))?;
        let info = tuple
            .get_item(3)
            .map_err(|_| bad("info"))?
            .cast_into::<PyDict>()
            .map_err(|_| bad("info"))?;
        let get_f = |k: &str| -> Option<f64> {
            info.get_item(k)
                .ok()
                .flatten()
                .and_then(|v| v.extract().ok())
        };
        let success = info
            .get_item("success")
            .ok()
            .flatten()
            .and_then(|v| v.extract::<bool>().ok())
            .unwrap_or(false);
        let progress = get_f("progress").unwrap_or(if success { 1.0 } else { 0.0 });
        let error = info
            .get_item("error")
            .ok()
            .flatten()
            .filter(|v| !v.is_none())
            .map(|v| v.str().map(|s| s.to_string()).unwrap_or_default());
        Ok(Step {
            obs,
            reward,
            done,
            success,
            progress,
            error,
        })
    }

    /// The task's scripted expert with the given parameters (JSON object or null).
    pub fn expert<'py>(
        &self,
        py: Python<'py>,
        params: &serde_json::Value,
    ) -> Result<Bound<'py, PyAny>> {
        let json = import(py, "json")?;
        let p = json
            .call_method1("loads", (params.to_string(),))
            .map_err(|e| py_err(py, "expert params", e))?;
        self.obj
            .bind(py)
            .call_method1("expert", (p,))
            .map_err(|e| py_err(py, &format!("expert {}", self.spec.label()), e))
    }

    pub fn close(&self, py: Python<'_>) {
        let _ = self.obj.bind(py).call_method0("close");
    }
}

/// Checks an action array: 1-D float64 of the env's action size, finite.
pub fn check_action(action: &Bound<'_, PyAny>, dim: usize) -> Result<()> {
    let arr = action
        .extract::<PyReadonlyArray1<'_, f64>>()
        .map_err(|_| BenchError::Python {
            context: "controller".into(),
            message: "act() must return a 1-D float64 numpy array".into(),
        })?;
    if arr.len() != dim {
        return Err(BenchError::Python {
            context: "controller".into(),
            message: format!("act() returned {} values, the env takes {dim}", arr.len()),
        });
    }
    if !arr.as_array().iter().all(|x| x.is_finite()) {
        return Err(BenchError::Python {
            context: "controller".into(),
            message: "act() returned a non-finite action".into(),
        });
    }
    Ok(())
}
