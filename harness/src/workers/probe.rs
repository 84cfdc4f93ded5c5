//! A probe: reports which interpreter a worker embeds, optionally holding for a while
//! (used to check the embedding, to start a pool's workers ([`super::Pool::warm`]) and to test
//! worker replacement). Every worker runs it, whatever registry it is handed.
use crate::executor::{Job, WorkerContext};
use crate::python::py_err;
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ProbeJob {
    pub hold_ms: u64,
    /// Abort the worker process after holding (simulates a crashed simulator).
    #[serde(default)]
    pub crash: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ProbeReport {
    pub pid: u32,
    pub executable: String,
    pub prefix: String,
    pub version: String,
    pub numpy: String,
}

impl Job for ProbeJob {
    const KIND: &'static str = "probe";
    type Output = ProbeReport;

    fn run(self, _ctx: &mut WorkerContext) -> anyhow::Result<ProbeReport> {
        let report = Python::attach(|py| -> crate::errors::Result<ProbeReport> {
            let sys = py.import("sys").map_err(|e| py_err(py, "sys", e))?;
            let get = |name: &str| -> crate::errors::Result<String> {
                sys.getattr(name)
                    .and_then(|v| v.str().map(|s| s.to_string()))
                    .map_err(|e| py_err(py, name, e))
            };
            let numpy = py
                .import("numpy")
                .and_then(|m| m.getattr("__version__"))
                .and_then(|v| v.extract::<String>())
                .map_err(|e| py_err(py, "import numpy", e))?;
            Ok(ProbeReport {
                pid: std::process::id(),
                executable: get("executable")?,
                prefix: get("prefix")?,
                version: get("version")?.lines().next().unwrap_or("").to_string(),
                numpy,
            })
        })?;
        if self.hold_ms > 0 {
            std::thread::sleep(std::time::Duration::from_millis(self.hold_ms));
        }
        if self.crash {
            std::process::abort();
        }
        Ok(report)
    }
}
