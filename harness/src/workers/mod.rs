//! Worker processes: `bench` re-executes itself (`bench worker`), one interpreter each, because
//! the GIL makes threads useless for simulation. Units of work are typed [`Job`]s sent as one
//! JSON line each over stdin; replies come back over a private pipe (the worker's original
//! stdout; Python's own prints are sent to stderr so they cannot corrupt the protocol).
//!
//! A worker that dies is replaced and its unit retried once; a unit that fails twice is recorded
//! as an error with the reason. Python is never forked.
mod context;
mod pool;
mod protocol;
pub mod registry;
pub mod watchdog;
mod worker;

pub use crate::executor::UnitResult;
pub use context::WorkerContext;
pub use pool::{default_workers, Pool, PoolOptions};
pub(crate) use pool::{log_tail, read_json_line};
pub use protocol::{Reply, Request};
pub use worker::worker_main;

use serde::{de::DeserializeOwned, Serialize};

/// A self-contained unit of work that a worker process can run.
///
/// Units carry everything they need (paths, seeds, parameters), so they can as well be shipped
/// to another machine by a distributed engine.
pub trait Job: Serialize + DeserializeOwned + Send + 'static {
    /// The name under which the worker's registry dispatches this job.
    const KIND: &'static str;
    type Output: Serialize + DeserializeOwned + Send + 'static;
    fn run(self, ctx: &mut WorkerContext) -> anyhow::Result<Self::Output>;
}
