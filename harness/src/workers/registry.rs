//! Job kinds a worker can run: one line per job type.
use super::{Job, WorkerContext};

type Handler = fn(serde_json::Value, &mut WorkerContext) -> Result<serde_json::Value, String>;

fn handle<J: Job>(
    payload: serde_json::Value,
    ctx: &mut WorkerContext,
) -> Result<serde_json::Value, String> {
    let job: J =
        serde_json::from_value(payload).map_err(|e| format!("bad {} unit: {e}", J::KIND))?;
    let out = job.run(ctx).map_err(|e| crate::errors::one_line(&e))?;
    serde_json::to_value(out).map_err(|e| format!("{} output: {e}", J::KIND))
}

/// The registry. Adding a job kind = one line here.
const HANDLERS: &[(&str, Handler)] = &[
    (
        crate::jobs::EpisodeJob::KIND,
        handle::<crate::jobs::EpisodeJob>,
    ),
    (crate::jobs::ProbeJob::KIND, handle::<crate::jobs::ProbeJob>),
    (
        crate::jobs::PyCallJob::KIND,
        handle::<crate::jobs::PyCallJob>,
    ),
    (
        crate::training::TrainJob::KIND,
        handle::<crate::training::TrainJob>,
    ),
];

pub fn dispatch(
    kind: &str,
    payload: serde_json::Value,
    ctx: &mut WorkerContext,
) -> Result<serde_json::Value, String> {
    match HANDLERS.iter().find(|(k, _)| *k == kind) {
        Some((_, h)) => h(payload, ctx),
        None => Err(format!(
            "unknown job kind '{kind}' (known: {})",
            names().join(", ")
        )),
    }
}

pub fn names() -> Vec<&'static str> {
    HANDLERS.iter().map(|(k, _)| *k).collect()
}
