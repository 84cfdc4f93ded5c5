//! Worker processes: `bench` re-executes itself (`bench worker`), one interpreter each, because
//! the GIL makes threads useless for simulation. Units of work are typed [`Job`]s sent as one
//! JSON line each over stdin; replies come back over a private pipe (the worker's original
//! stdout; Python's own prints are sent to stderr so they cannot corrupt the protocol).
//!
//! A worker that dies is replaced and its unit retried once; a unit that fails twice is recorded
//! as an error with the reason. Python is never forked.
mod pool;
mod probe;
mod protocol;
pub mod watchdog;
mod worker;

pub use crate::executor::{Job, UnitResult, WorkerContext};
pub use pool::{default_workers, Pool, PoolOptions};
pub(crate) use pool::{log_tail, read_json_line};
pub use probe::{ProbeJob, ProbeReport};
pub use protocol::{Reply, Request};
pub use worker::worker_main;
