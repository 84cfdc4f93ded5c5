//! One interface for running units of work: submit serialised units, get their outcomes back in
//! any order. The local worker pool ([`crate::workers::Pool`]) is the first implementation; a
//! distributed one ([`crate::ray::RayExecutor`]; Slurm the same way) only has to ship a [`Unit`]'s kind and JSON payload to a
//! `bench worker` elsewhere and hand back what it replied.
//!
//! Every stage of the pipeline goes through [`run`], never through a concrete executor, so the
//! stages can be tested with a fake one (`engine`'s tests).
mod context;
mod registry;

pub use context::WorkerContext;
pub use registry::Registry;

use crate::errors::{BenchError, Result};
use serde::{de::DeserializeOwned, Deserialize, Serialize};

/// A self-contained unit of work that a worker process can run.
///
/// Units carry everything they need (paths, seeds, parameters), so they can as well be shipped
/// to another machine by a distributed engine.
pub trait Job: Serialize + DeserializeOwned + Send + 'static {
    /// The name under which a worker's [`Registry`] dispatches this job.
    const KIND: &'static str;
    type Output: Serialize + DeserializeOwned + Send + 'static;
    fn run(self, ctx: &mut WorkerContext) -> anyhow::Result<Self::Output>;
}

/// The outcome of one unit: its output, or the reason it failed.
pub type UnitResult<T> = std::result::Result<T, String>;

/// A self-contained, serialised unit: the job kind a worker's [`Registry`] dispatches on
/// ([`Job::KIND`]) and the job itself as JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Unit {
    pub kind: String,
    pub payload: serde_json::Value,
}

impl Unit {
    /// Serialises a typed job.
    pub fn of<J: Job>(job: &J) -> Result<Unit> {
        Ok(Unit {
            kind: J::KIND.to_string(),
            payload: serde_json::to_value(job).map_err(|e| BenchError::Worker {
                worker: 0,
                reason: format!("cannot encode {} unit: {e}", J::KIND),
            })?,
        })
    }
}

/// Runs units somewhere and streams their outcomes back.
pub trait Executor {
    /// How many units can run at the same time.
    fn parallelism(&self) -> usize;

    /// Where units run, for the run summary ("2 workers", "Ray at ADDR: 4 slots on 2 nodes").
    fn describe(&self) -> String {
        format!("{} workers", self.parallelism())
    }

    /// Runs every unit; `on_outcome(index, outcome)` is called on the calling thread as each
    /// finishes, in completion order (any order). A unit that fails is an `Err` outcome, not an
    /// error of the call; the call fails only when the executor itself cannot go on (no worker
    /// starts), and then not every index has had an outcome.
    fn execute(
        &self,
        units: Vec<Unit>,
        on_outcome: &mut dyn FnMut(usize, UnitResult<serde_json::Value>),
    ) -> Result<()>;
}

/// Runs typed jobs on any executor: serialises them, decodes each output as `J::Output`.
pub fn run<J: Job>(
    exec: &dyn Executor,
    jobs: &[J],
    mut on_outcome: impl FnMut(usize, UnitResult<J::Output>),
) -> Result<()> {
    if jobs.is_empty() {
        return Ok(());
    }
    let units = jobs.iter().map(Unit::of).collect::<Result<Vec<_>>>()?;
    let total = units.len();
    let mut done = 0usize;
    exec.execute(units, &mut |i, r| {
        done += 1;
        let r = r.and_then(|v| {
            serde_json::from_value::<J::Output>(v)
                .map_err(|e| format!("bad {} output: {e}", J::KIND))
        });
        on_outcome(i, r);
    })?;
    if done < total {
        return Err(BenchError::Worker {
            worker: 0,
            reason: format!("{} of {total} units did not finish", total - done),
        });
    }
    Ok(())
}
