//! PyramidBench harness library: one concern per module, under the thin `bench` binary.
//!
//! - [`cli`]: one file per subcommand (argument parsing and printing only; nothing else imports
//!   it).
//! - [`engine`]: the pipeline's stages (corpus, quality, training, evaluation) and `bench run`.
//! - [`executor`]: the one interface units of work are submitted through.
//! - [`progress`]: the events the stages emit and their reporters (terminal bars, a recorder).
//! - [`errors`]: the typed errors every module returns.
//! - [`paths`]: where the project, its Python environment and its caches live.
//! - [`python`]: the embedded interpreter (initialised as the project's venv python).
//! - [`sim`]: the environment boundary: a Rust-owned episode loop over Python simulators.
//! - [`workers`]: worker processes (`bench` re-executed), a typed protocol over stdio.
//! - [`ray`]: the same units on a Ray cluster (one `bench worker` per Ray actor).
//! - [`shared`]: `--shared-dir`, the folder units' files travel through on a cluster.
//! - [`lerobot_export`]: built datasets copied out for LeRobot's own loader (`bench data export`).
//! - [`mixture`]: mixture strategies, each registered by name.
//! - [`theory`]: the paper's closed forms, the exact mixture loss and the scaling-law fit.
//! - [`stats`]: Welch's t-test, Wilson intervals, detectable effects, sequential tests.
pub mod cli;
pub mod corpus;
pub mod engine;
pub mod errors;
pub mod executor;
pub mod jobs;
pub mod lerobot_export;
pub mod mixture;
pub mod paths;
pub mod plan;
pub mod presets;
pub mod progress;
pub mod python;
pub mod quality;
pub mod ray;
pub mod recording;
pub mod report;
pub mod results;
pub mod seed;
pub mod shared;
pub mod sim;
pub mod stats;
pub mod theory;
pub mod training;
pub mod workers;
