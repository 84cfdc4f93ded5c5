//! `bench perf train`: training steps/s of the scheduler-driven loop against a bare torch loop.
//!
//! Scheduler side: a real `uniform` [`TrainJob`] run in this process (its own Trainer, per-step
//! batch counts by stochastic rounding, index drawing in Rust, `Trainer.step`, loss logging); the
//! figure is the job's own `steps_per_s`, which times its step loop only. Bare side:
//! `policies.perf.bare_loop` on the same datasets, model config, seed, schedule length and batch
//! size (uniform random rows, no per-dataset index arrays). Both time a freshly built Trainer
//! from its first step (no untimed warm-up inside a repetition; the process is warmed once for
//! both before the timed repetitions). The job checkpoints only at its end, which is outside the
//! timed loop, as the bare loop has no checkpoints.
use super::super::common::{self, markdown_table, median};
use super::{alternate, at_least_one};
use crate::engine::scaling::{uniform_job, unscored_datasets};
use crate::python::{import, py_err};
use crate::training::TrainJob;
use crate::workers::{Job, Pool, PoolOptions, WorkerContext};
use anyhow::Context;
use pyo3::prelude::*;
use pyo3::types::PyDict;

#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Preset whose corpus (built if missing), policy and batch size are used.
    #[arg(long, default_value = "smoke")]
    pub preset: String,
    /// Timed steps per repetition.
    #[arg(long, default_value_t = 300)]
    pub steps: u64,
    /// Repetitions of each loop (medians are reported).
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    #[arg(long)]
    pub json: bool,
}

/// The trainer config the job hands `policies.trainer.Trainer` (as `training::job` builds it),
/// with the job's batch size for the bare loop.
fn bare_config(job: &TrainJob) -> serde_json::Value {
    let mut cfg = job.trainer.clone();
    if !cfg.is_object() {
        cfg = serde_json::json!({});
    }
    cfg["seed"] = serde_json::json!(job.seed);
    cfg["total_steps"] = serde_json::json!(job.steps);
    cfg["batch_size"] = serde_json::json!(job.batch);
    cfg
}

fn bare_loop(job: &TrainJob, steps: u64) -> anyhow::Result<f64> {
    let cfg = bare_config(job).to_string();
    let paths: Vec<String> = job.datasets.iter().map(|d| d.path.clone()).collect();
    Ok(Python::attach(|py| -> crate::errors::Result<f64> {
        let cfg = import(py, "json")?
            .call_method1("loads", (cfg,))
            .map_err(|e| py_err(py, "bare loop config", e))?;
        let kw = PyDict::new(py);
        kw.set_item("warmup", 0)
            .map_err(|e| py_err(py, "bare loop", e))?;
        import(py, "policies.perf")?
            .call_method("bare_loop", (cfg, paths, steps), Some(&kw))
            .and_then(|v| v.extract::<f64>())
            .map_err(|e| py_err(py, "policies.perf.bare_loop", e))
    })?)
}

fn scheduled_loop(
    root: &std::path::Path,
    job: &TrainJob,
    dir: &std::path::Path,
) -> anyhow::Result<f64> {
    // A fresh folder: no finished output or checkpoint to resume from.
    let _ = std::fs::remove_dir_all(dir);
    let mut j = job.clone();
    j.out_dir = dir.to_string_lossy().into_owned();
    let out = j.run(&mut WorkerContext::new(root.to_path_buf(), 0))?;
    Ok(out.steps_per_s)
}

pub fn run(a: TrainArgs) -> anyhow::Result<()> {
    at_least_one("--steps/--repeats", &[a.steps, a.repeats as u64])?;
    let preset = crate::presets::load(&a.preset)?;
    let root = common::root_with_python()?;
    let prepared = {
        let pool = Pool::new(PoolOptions::new(root.clone(), 1)?)?;
        crate::engine::prepare_corpus(&pool, &root, &preset).context("corpus")?
    };
    let vocab: Vec<String> = crate::engine::task_texts()?.into_values().collect();
    let dir = crate::paths::cache_dir(&root).join("perf").join("train");
    let mut job = uniform_job(
        &preset,
        &unscored_datasets(&prepared),
        &vocab,
        a.steps,
        0,
        &dir,
    );
    job.checkpoint_every = a.steps; // only at the end, outside the timed loop
                                    // Warm the process for both paths (imports, allocator, first torch calls).
    let mut warm = job.clone();
    warm.steps = 20.min(a.steps);
    scheduled_loop(&root, &warm, &dir).context("warm-up of the scheduled loop")?;
    bare_loop(&warm, warm.steps).context("warm-up of the bare loop")?;
    let pairs = alternate(
        a.repeats,
        || scheduled_loop(&root, &job, &dir),
        || bare_loop(&job, a.steps),
    )?;
    let _ = std::fs::remove_dir_all(&dir);
    let sched: Vec<f64> = pairs.iter().map(|p| p.0).collect();
    let bare: Vec<f64> = pairs.iter().map(|p| p.1).collect();
    let (ms, mb) = (median(&sched), median(&bare));
    let ratio = ms / mb;
    let model = job
        .trainer
        .get("model")
        .and_then(|m| m.as_str())
        .unwrap_or("mlp")
        .to_string();
    if a.json {
        let v = serde_json::json!({
            "preset": preset.name,
            "datasets": job.datasets.len(),
            "model": model,
            "batch": job.batch,
            "steps_per_repeat": a.steps,
            "scheduler_steps_per_s": sched,
            "bare_steps_per_s": bare,
            "scheduler_median": ms,
            "bare_median": mb,
            "ratio": ratio,
            "goal": 0.95,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "training: preset {} corpus ({} datasets), {model} policy, batch {}, {} steps per \
         repetition, {} repetitions, one process",
        preset.name,
        job.datasets.len(),
        job.batch,
        a.steps,
        a.repeats
    );
    let rows = vec![
        vec!["scheduler (TrainJob loop)".into(), format!("{ms:.1}")],
        vec!["bare torch loop".into(), format!("{mb:.1}")],
        vec![
            "ratio scheduler / bare (goal >= 0.95)".into(),
            format!("{ratio:.3}"),
        ],
    ];
    println!(
        "{}",
        markdown_table(&["measure", "steps/s (median)"], &rows)
    );
    Ok(())
}
