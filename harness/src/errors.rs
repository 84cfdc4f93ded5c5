//! Typed errors. Every variant's message is one line naming the culprit.
use std::path::PathBuf;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum BenchError {
    #[error("invalid argument {name}: {reason}")]
    InvalidArgument { name: String, reason: String },

    #[error("unknown {kind} '{name}' (known: {known})")]
    Unknown {
        kind: &'static str,
        name: String,
        known: String,
    },

    #[error("Python environment not ready at {venv}: {reason}; fix it with: {fix}")]
    PythonEnvMissing {
        venv: PathBuf,
        reason: String,
        fix: &'static str,
    },

    #[error("python error in {context}: {message}")]
    Python { context: String, message: String },

    #[error("worker {worker}: {reason}")]
    Worker { worker: usize, reason: String },

    #[error("Ray cluster at {address}: {reason}")]
    Ray { address: String, reason: String },

    #[error("config {path}: {reason}")]
    Config { path: PathBuf, reason: String },

    #[error("io error on {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl BenchError {
    pub fn invalid(name: impl Into<String>, reason: impl Into<String>) -> Self {
        BenchError::InvalidArgument {
            name: name.into(),
            reason: reason.into(),
        }
    }

    pub fn unknown(kind: &'static str, name: impl Into<String>, known: &[&str]) -> Self {
        BenchError::Unknown {
            kind,
            name: name.into(),
            known: known.join(", "),
        }
    }

    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        BenchError::Io {
            path: path.into(),
            source,
        }
    }
}

pub type Result<T, E = BenchError> = std::result::Result<T, E>;

/// Formats an error chain on one line: `outer: inner: root`.
pub fn one_line(e: &anyhow::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    for c in e.chain() {
        let s = c.to_string().replace('\n', " ");
        if !parts.iter().any(|p| p.contains(&s)) {
            parts.push(s);
        }
    }
    parts.join(": ")
}
