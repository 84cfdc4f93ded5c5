//! `bench perf train`: training steps/s of the scheduler-driven loop against a bare torch loop.
//!
//! Scheduler side: a real `uniform` [`TrainJob`] run in this process (its own Trainer, per-step
//! batch counts by stochastic rounding, index drawing in Rust, `Trainer.step`, loss logging); the
//! figure is the job's own `steps_per_s`, which times its step loop only. Bare side:
//! `policies.perf.bare_loop` on the same datasets, model config, seed, schedule length, batch size
//! and batch composition (B/K rows of each of the K datasets, drawn with `torch.randint` inside
//! each dataset's row range; the job's stochastic rounding moves at most one row per dataset).
//! A third loop, `policies.perf.trainer_loop` (`Trainer.step` driven from Python with numpy index
//! arrays), splits the gap: scheduler / Python-driven = the Rust scheduler's own cost,
//! Python-driven / bare = the cost of `Trainer.step`'s per-dataset index API.
//! All three time a freshly built Trainer
//! from its first step (no untimed warm-up inside a repetition; the process is warmed once for
//! both before the timed repetitions). The job checkpoints only at its end, which is outside the
//! timed loop, as the bare loop has no checkpoints.
use super::{median, paired_ratio, rotate};
use crate::engine::scaling::{uniform_job, unscored_datasets};
use crate::executor::{Job, WorkerContext};
use crate::python::{import, py_err};
use crate::report::table::markdown_table;
use crate::training::TrainJob;
use crate::workers::{Pool, PoolOptions};
use anyhow::Context;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::fmt::Write as _;
use std::path::Path;

/// What `bench perf train` measures: the preset whose corpus (built if missing), policy and
/// batch size are used, timed steps per repetition, repetitions of each loop.
#[derive(Debug, Clone)]
pub struct TrainSettings {
    pub preset: String,
    pub steps: u64,
    pub repeats: usize,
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

/// `batch` rows split over `k` datasets as evenly as integers allow (the first ones get the
/// remainder): the uniform mixture's batch without its stochastic rounding.
pub(crate) fn even_split(batch: usize, k: usize) -> Vec<usize> {
    (0..k)
        .map(|i| batch / k.max(1) + usize::from(i < batch % k.max(1)))
        .collect()
}

/// Steps/s of `policies.perf.<function>(config, paths, steps, warmup=0, **extra)`.
fn python_loop(
    job: &TrainJob,
    function: &str,
    steps: u64,
    extra: Option<(&str, Vec<usize>)>,
) -> anyhow::Result<f64> {
    let cfg = bare_config(job).to_string();
    let paths: Vec<String> = job.datasets.iter().map(|d| d.path.clone()).collect();
    let what = format!("policies.perf.{function}");
    Ok(Python::attach(|py| -> crate::errors::Result<f64> {
        let cfg = import(py, "json")?
            .call_method1("loads", (cfg,))
            .map_err(|e| py_err(py, &what, e))?;
        let kw = PyDict::new(py);
        kw.set_item("warmup", 0).map_err(|e| py_err(py, &what, e))?;
        if let Some((k, v)) = extra {
            kw.set_item(k, v).map_err(|e| py_err(py, &what, e))?;
        }
        import(py, "policies.perf")?
            .call_method(function, (cfg, paths, steps), Some(&kw))
            .and_then(|v| v.extract::<f64>())
            .map_err(|e| py_err(py, &what, e))
    })?)
}

fn bare_loop(job: &TrainJob, steps: u64) -> anyhow::Result<f64> {
    let counts = even_split(job.batch, job.datasets.len());
    python_loop(job, "bare_loop", steps, Some(("counts", counts)))
}

fn trainer_loop(job: &TrainJob, steps: u64) -> anyhow::Result<f64> {
    python_loop(job, "trainer_loop", steps, None)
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

/// Steps/s of the scheduler, the bare loop and the Python-driven loop, rendered; the
/// interpreter must be started (at `root`).
pub fn run(root: &Path, a: &TrainSettings) -> anyhow::Result<String> {
    let mut out = String::new();
    let preset = crate::presets::load(&a.preset)?;
    let root = root.to_path_buf();
    let prepared = {
        let pool = Pool::new(PoolOptions::new(root.clone(), 1)?)?;
        let bars = crate::progress::Bars::new();
        let cx = crate::engine::Context::new(&root, &pool, &bars);
        crate::engine::prepare_corpus(&cx, &preset).context("corpus")?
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
                                    // Warm the process for every path (imports, allocator, first torch calls).
    let mut warm = job.clone();
    warm.steps = 20.min(a.steps);
    scheduled_loop(&root, &warm, &dir).context("warm-up of the scheduled loop")?;
    bare_loop(&warm, warm.steps).context("warm-up of the bare loop")?;
    trainer_loop(&warm, warm.steps).context("warm-up of the Python-driven loop")?;
    let mut l_sched = || scheduled_loop(&root, &job, &dir);
    let mut l_bare = || bare_loop(&job, a.steps);
    let mut l_py = || trainer_loop(&job, a.steps);
    let runs = rotate(a.repeats, &mut [&mut l_sched, &mut l_bare, &mut l_py])?;
    let _ = std::fs::remove_dir_all(&dir);
    let (sched, bare, pyd) = (&runs[0], &runs[1], &runs[2]);
    let pair = |x: &[f64], y: &[f64]| -> f64 {
        paired_ratio(&x.iter().copied().zip(y.iter().copied()).collect::<Vec<_>>())
    };
    let (ms, mb, mp) = (median(sched), median(bare), median(pyd));
    let ratio = ms / mb;
    let paired = pair(sched, bare);
    let (rust_cost, api_cost) = (pair(sched, pyd), pair(pyd, bare));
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
            "python_driven_steps_per_s": pyd,
            "scheduler_median": ms,
            "bare_median": mb,
            "python_driven_median": mp,
            "ratio": ratio,
            "paired_ratio_median": paired,
            "scheduler_over_python_driven": rust_cost,
            "python_driven_over_bare": api_cost,
            "goal": 0.95,
        });
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(out);
    }
    writeln!(
        out,
        "training: preset {} corpus ({} datasets), {model} policy, batch {}, {} steps per \
         repetition, {} repetitions, one process",
        preset.name,
        job.datasets.len(),
        job.batch,
        a.steps,
        a.repeats
    )?;
    let rows = vec![
        vec!["scheduler (TrainJob loop)".into(), format!("{ms:.1}")],
        vec!["bare torch loop".into(), format!("{mb:.1}")],
        vec!["Trainer.step driven from Python".into(), format!("{mp:.1}")],
        vec![
            "ratio of the medians (goal >= 0.95)".into(),
            format!("{ratio:.3}"),
        ],
        vec![
            "median of the per-repetition ratios".into(),
            format!("{paired:.3}"),
        ],
        vec![
            "  of which scheduler / Python-driven".into(),
            format!("{rust_cost:.3}"),
        ],
        vec![
            "  and Python-driven / bare".into(),
            format!("{api_cost:.3}"),
        ],
    ];
    writeln!(
        out,
        "{}",
        markdown_table(&["measure", "steps/s (median)"], &rows)
    )?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    #[test]
    fn even_split_sums_to_the_batch() {
        assert_eq!(super::even_split(256, 3), vec![86, 85, 85]);
        assert_eq!(super::even_split(256, 4), vec![64; 4]);
        assert_eq!(super::even_split(2, 3), vec![1, 1, 0]);
    }
}
