//! The wire format between the pool and its workers: one JSON object per line.
use serde::{Deserialize, Serialize};

/// Pool -> worker.
#[derive(Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Request {
    Run {
        id: u64,
        kind: String,
        payload: serde_json::Value,
    },
    Shutdown,
}

/// Worker -> pool.
#[derive(Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reply {
    Ready { pid: u32 },
    Done { id: u64, output: serde_json::Value },
    Failed { id: u64, reason: String },
}
