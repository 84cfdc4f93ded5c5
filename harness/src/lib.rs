//! PyramidBench harness library: one concern per module, under the thin `bench` binary. The
//! modules form layers, lowest first; a module names only modules of its own layer or lower ones,
//! with no import circle (checked by `harness/tests/it/layering.rs`, which holds the table):
//!
//! - foundation: [`errors`] (the typed errors every module returns), [`paths`] (where the
//!   project, its Python environment and its caches live), [`seed`], [`progress`] (the events the
//!   stages emit and their reporters).
//! - runtime: [`python`] (the embedded interpreter, the project's venv python), [`recording`]
//!   (rerun recordings), [`cluster_share`] (`--shared-dir`, the folder units' files travel
//!   through on a cluster).
//! - domain: [`sim`] (the environment boundary: a Rust-owned episode loop over Python
//!   simulators), [`results`] (the run folder's files), [`stats`], [`theory`] (the paper's closed
//!   forms, the exact mixture loss, the scaling-law fit), [`mixture`] (the strategies, each
//!   registered by name).
//! - execution: [`executor`] (the job interface units of work are submitted through, and the
//!   job registry a worker dispatches on), [`workers`] (worker processes, `bench` re-executed,
//!   a typed protocol over stdio), [`ray`] (the same units on a Ray cluster).
//! - stages: [`jobs`], [`training`], [`presets`], [`corpus`], [`quality`], [`lerobot_export`],
//!   [`own_data`] (a user's own LeRobot datasets' features, `bench mix`).
//! - [`engine`]: the pipeline (`bench run`, `bench train`, the corpus build) as library calls;
//!   [`estimate`]: `bench plan`'s cost estimate.
//! - [`report`]: tables, figures and the report of a finished run.
//! - [`perf`]: `bench perf`'s measurements.
//! - [`cli`]: one file per subcommand (argument parsing and printing only; nothing else imports
//!   it).
pub mod cli;
pub mod cluster_share;
pub mod corpus;
pub mod engine;
pub mod errors;
pub mod estimate;
pub mod executor;
pub mod jobs;
pub mod lerobot_export;
pub mod mixture;
pub mod own_data;
pub mod paths;
pub mod perf;
pub mod presets;
pub mod progress;
pub mod python;
pub mod quality;
pub mod ray;
pub mod recording;
pub mod report;
pub mod results;
pub mod seed;
pub mod sim;
pub mod stats;
pub mod theory;
pub mod training;
pub mod workers;
