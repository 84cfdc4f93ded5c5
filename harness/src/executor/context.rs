//! What a worker keeps between units: the interpreter, live environments, loaded objects.
use crate::errors::Result;
use crate::sim::{EnvSpec, SimEnv};
use pyo3::prelude::*;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

use crate::recording::SceneDescription;

pub struct WorkerContext {
    pub root: PathBuf,
    pub index: usize,
    envs: HashMap<String, SimEnv>,
    objects: HashMap<String, Py<PyAny>>,
    scenes: HashMap<String, Arc<SceneDescription>>,
}

impl WorkerContext {
    pub fn new(root: PathBuf, index: usize) -> Self {
        WorkerContext {
            root,
            index,
            envs: HashMap::new(),
            objects: HashMap::new(),
            scenes: HashMap::new(),
        }
    }

    /// A live environment for `spec`, built on first use and reused after.
    pub fn env(&mut self, py: Python<'_>, spec: &EnvSpec) -> Result<&SimEnv> {
        let key = spec.cache_key();
        if !self.envs.contains_key(&key) {
            // Keep memory bounded: at most a handful of live simulators per worker.
            if self.envs.len() >= 4 {
                for (_, env) in self.envs.drain() {
                    env.close(py);
                }
                // Objects bound to a closed simulator (recording scenes) go with it.
                self.objects.retain(|k, _| !k.starts_with("scene:"));
                self.scenes.clear();
            }
            let env = SimEnv::make(py, spec)?;
            self.envs.insert(key.clone(), env);
        }
        Ok(&self.envs[&key])
    }

    /// A cached Python object (a loaded policy, a trainer), built by `make` on first use.
    pub fn object<'py>(
        &mut self,
        py: Python<'py>,
        key: &str,
        make: impl FnOnce(Python<'py>) -> Result<Bound<'py, PyAny>>,
    ) -> Result<Bound<'py, PyAny>> {
        if let Some(o) = self.objects.get(key) {
            return Ok(o.bind(py).clone());
        }
        let o = make(py)?;
        self.objects.insert(key.to_string(), o.clone().unbind());
        Ok(o)
    }

    /// The parsed static scene of an environment (for recordings), built once per env.
    pub fn scene(
        &mut self,
        key: &str,
        json: impl FnOnce() -> Result<String>,
    ) -> Result<Arc<SceneDescription>> {
        if let Some(s) = self.scenes.get(key) {
            return Ok(s.clone());
        }
        let s = Arc::new(SceneDescription::from_json(&json()?)?);
        self.scenes.insert(key.to_string(), s.clone());
        Ok(s)
    }
}
