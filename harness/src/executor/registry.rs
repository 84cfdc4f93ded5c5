//! The job kinds a worker can run, by [`Job::KIND`]: built by the layer that knows the jobs
//! (`engine::jobs::registry`) and handed to the worker loop ([`crate::workers::worker_main`]).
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

/// Job kinds and their handlers, in registration order.
#[derive(Clone, Default)]
pub struct Registry {
    handlers: Vec<(&'static str, Handler)>,
}

impl Registry {
    pub fn new() -> Registry {
        Registry::default()
    }

    /// This registry with `J` added (a kind already registered is kept once).
    pub fn with<J: Job>(mut self) -> Registry {
        if !self.handlers.iter().any(|(k, _)| *k == J::KIND) {
            self.handlers.push((J::KIND, handle::<J>));
        }
        self
    }

    /// Runs the unit `payload` of job kind `kind`; an unknown kind lists the known ones.
    pub fn dispatch(
        &self,
        kind: &str,
        payload: serde_json::Value,
        ctx: &mut WorkerContext,
    ) -> Result<serde_json::Value, String> {
        match self.handlers.iter().find(|(k, _)| *k == kind) {
            Some((_, h)) => h(payload, ctx),
            None => Err(format!(
                "unknown job kind '{kind}' (known: {})",
                self.names().join(", ")
            )),
        }
    }

    pub fn names(&self) -> Vec<&'static str> {
        self.handlers.iter().map(|(k, _)| *k).collect()
    }
}
