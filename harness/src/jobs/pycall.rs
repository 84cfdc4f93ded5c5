//! A call of a project Python function with JSON keyword arguments and a JSON-able result,
//! run in a worker (data collection, quality proxies and other Python-owned units).
use crate::executor::{Job, WorkerContext};
use crate::python::{import, py_err};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PyCallJob {
    /// Importable module, e.g. `envs.collect.collect`.
    pub module: String,
    pub function: String,
    /// Keyword arguments (a JSON object).
    pub kwargs: serde_json::Value,
}

impl PyCallJob {
    pub fn new(module: &str, function: &str, kwargs: serde_json::Value) -> Self {
        PyCallJob {
            module: module.into(),
            function: function.into(),
            kwargs,
        }
    }
}

/// Calls `module.function(**kwargs)` in this process and returns its result as JSON.
pub fn call(
    py: Python<'_>,
    module: &str,
    function: &str,
    kwargs: &serde_json::Value,
) -> crate::errors::Result<serde_json::Value> {
    let json = import(py, "json")?;
    let m = import(py, module)?;
    let where_ = format!("{module}.{function}");
    let kw = json
        .call_method1("loads", (kwargs.to_string(),))
        .map_err(|e| py_err(py, &where_, e))?
        .cast_into::<PyDict>()
        .map_err(|_| crate::errors::BenchError::invalid("kwargs", "must be a JSON object"))?;
    let out = m
        .call_method(function, (), Some(&kw))
        .map_err(|e| py_err(py, &where_, e))?;
    let text: String = json
        .call_method1("dumps", (out,))
        .and_then(|s| s.extract())
        .map_err(|e| py_err(py, &format!("{where_} result"), e))?;
    serde_json::from_str(&text).map_err(|e| crate::errors::BenchError::Python {
        context: where_,
        message: e.to_string(),
    })
}

impl Job for PyCallJob {
    const KIND: &'static str = "pycall";
    type Output = serde_json::Value;

    fn run(self, _ctx: &mut WorkerContext) -> anyhow::Result<serde_json::Value> {
        Ok(Python::attach(|py| {
            call(py, &self.module, &self.function, &self.kwargs)
        })?)
    }
}
