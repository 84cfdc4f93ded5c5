//! The embedded interpreter, initialised so that it *is* the project's venv python.
//!
//! `VIRTUAL_ENV`/`PYTHONPATH` alone are not enough (the venv's `.pth` files and `sys.executable`
//! break), so the interpreter is started from a `PyConfig` whose `executable` is the venv's
//! `bin/python`; CPython then finds `pyvenv.cfg` and sets up `site` exactly as the venv's own
//! python would. The project root goes first on `sys.path` so `envs` and `policies` import.
//! After start-up the GIL is released; code takes it with `Python::attach`.
use crate::errors::{BenchError, Result};
use crate::paths;
use pyo3::prelude::*;
use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

static STARTED: OnceLock<std::result::Result<PathBuf, String>> = OnceLock::new();

/// Starts the interpreter once per process (later calls return the same outcome).
pub fn start(root: &Path) -> Result<()> {
    let outcome = STARTED.get_or_init(|| start_inner(root).map_err(|e| e.to_string()));
    match outcome {
        Ok(_) => Ok(()),
        Err(msg) => Err(BenchError::Python {
            context: "interpreter start-up".into(),
            message: msg.clone(),
        }),
    }
}

fn start_inner(root: &Path) -> Result<PathBuf> {
    let python = paths::venv_python(root)?;
    let exe = CString::new(python.to_string_lossy().as_bytes())
        .map_err(|_| BenchError::invalid("venv path", "contains a NUL byte"))?;
    // SAFETY: the PyConfig is initialised by CPython before use and cleared after
    // Py_InitializeFromConfig; this runs once per process (OnceLock) before any other Python use.
    unsafe {
        if pyo3::ffi::Py_IsInitialized() != 0 {
            return Err(BenchError::Python {
                context: "interpreter start-up".into(),
                message: "already initialised by someone else".into(),
            });
        }
        let mut config = std::mem::MaybeUninit::<pyo3::ffi::PyConfig>::zeroed();
        pyo3::ffi::PyConfig_InitPythonConfig(config.as_mut_ptr());
        let mut config = config.assume_init();
        let status =
            pyo3::ffi::PyConfig_SetBytesString(&mut config, &mut config.executable, exe.as_ptr());
        check_status(status, "setting PyConfig.executable")?;
        // No signal handlers: Ctrl-C must reach the Rust side.
        config.install_signal_handlers = 0;
        let status = pyo3::ffi::Py_InitializeFromConfig(&config);
        pyo3::ffi::PyConfig_Clear(&mut config);
        check_status(status, "Py_InitializeFromConfig")?;
        pyo3::ffi::PyEval_SaveThread();
    }
    Python::attach(|py| -> Result<()> {
        let sys = py.import("sys").map_err(|e| py_err(py, "import sys", e))?;
        let path = sys.getattr("path").map_err(|e| py_err(py, "sys.path", e))?;
        path.call_method1("insert", (0, root.to_string_lossy().as_ref()))
            .map_err(|e| py_err(py, "sys.path.insert", e))?;
        let prefix: String = sys
            .getattr("prefix")
            .and_then(|p| p.extract())
            .map_err(|e| py_err(py, "sys.prefix", e))?;
        let venv = paths::venv_dir(root);
        let want = venv.canonicalize().unwrap_or(venv.clone());
        let have = Path::new(&prefix)
            .canonicalize()
            .unwrap_or_else(|_| PathBuf::from(&prefix));
        if want != have {
            return Err(BenchError::PythonEnvMissing {
                venv,
                reason: format!("embedded interpreter came up with sys.prefix {prefix}"),
                fix: paths::SETUP_COMMAND,
            });
        }
        Ok(())
    })?;
    Ok(python)
}

unsafe fn check_status(status: pyo3::ffi::PyStatus, what: &str) -> Result<()> {
    if pyo3::ffi::PyStatus_Exception(status) != 0 {
        let msg = if status.err_msg.is_null() {
            "unknown error".to_string()
        } else {
            std::ffi::CStr::from_ptr(status.err_msg)
                .to_string_lossy()
                .into_owned()
        };
        return Err(BenchError::Python {
            context: what.into(),
            message: msg,
        });
    }
    Ok(())
}

/// Converts a Python exception into a one-line error, keeping the exception's last line.
pub fn py_err(py: Python<'_>, context: &str, e: PyErr) -> BenchError {
    let message = e
        .value(py)
        .str()
        .map(|s| s.to_string())
        .unwrap_or_else(|_| "unprintable exception".into());
    let kind = e
        .get_type(py)
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "Exception".into());
    let first = message.lines().next().unwrap_or("").to_string();
    BenchError::Python {
        context: context.into(),
        message: format!("{kind}: {first}"),
    }
}

/// Imports a project module (e.g. `envs.registry`).
pub fn import<'py>(py: Python<'py>, module: &str) -> Result<Bound<'py, PyModule>> {
    py.import(module)
        .map_err(|e| py_err(py, &format!("import {module}"), e))
}
