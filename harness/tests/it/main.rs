//! The integration tests, one test binary (one link of the library and pyo3, one place to look):
//! one module per area. `cargo test --release -p pyramidbench --test it -- MODULE::` runs one.
#[path = "../common/mod.rs"]
mod common;

mod cache_entries;
mod cli_errors;
mod cli_mixture;
mod data_build_lock;
mod data_import;
mod input_guards;
mod layering;
mod mixture;
mod outside_eval;
mod own_mix;
mod policy_faults;
mod project_root;
mod quality_validate;
mod ray_cluster;
mod recording_verify;
mod report_regress;
mod run_resume;
mod stats_reference;
mod theory;
mod theory_online;
mod theory_scaling;
mod training;
mod trial_log_trust;
mod worker_orphan;
mod workers;
