//! `bench perf env`: the Rust episode loop against the pure-Python loop, and worker scaling.
//!
//! Both loops drive the same live environment and the same expert with the same seeds,
//! alternating repetition by repetition so that machine noise hits both alike; medians of the
//! repetitions are compared.
use super::common::{self, markdown_table, median};
use crate::jobs::{ControllerSpec, EpisodeJob};
use crate::python::{import, py_err};
use crate::sim::{run_episode, EnvSpec, EpisodeOptions, ExpertController, SimEnv};
use crate::workers::{Pool, PoolOptions};
use anyhow::Context;
use pyo3::prelude::*;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: PerfCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum PerfCommand {
    /// Rust loop vs pure-Python loop (steps/s), and the speed-up of N workers over 1.
    Env {
        #[arg(long, default_value = "metaworld")]
        suite: String,
        #[arg(long, default_value = "drawer-open-v3")]
        task: String,
        #[arg(long, default_value = "Sawyer")]
        robot: String,
        /// Episodes per repetition.
        #[arg(long, default_value_t = 4)]
        episodes: u64,
        /// Repetitions of each loop (medians are reported).
        #[arg(long, default_value_t = 5)]
        repeats: usize,
        /// Workers for the scaling measurement (default: cores).
        #[arg(long)]
        workers: Option<usize>,
        /// Episodes per worker in the scaling measurement.
        #[arg(long, default_value_t = 8)]
        scaling_episodes: u64,
        #[arg(long)]
        json: bool,
    },
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        PerfCommand::Env {
            suite,
            task,
            robot,
            episodes,
            repeats,
            workers,
            scaling_episodes,
            json,
        } => {
            let workers = common::workers(workers)?;
            if episodes == 0 || repeats == 0 || scaling_episodes == 0 {
                anyhow::bail!(crate::errors::BenchError::invalid(
                    "--episodes/--repeats/--scaling-episodes",
                    "must be at least 1"
                ));
            }
            let root = common::root_with_python()?;
            let pairs = common::filter_pairs(
                common::registry_pairs(None)?,
                Some(&suite),
                Some(&task),
                Some(&robot),
            )?;
            if pairs.is_empty() {
                anyhow::bail!(crate::errors::BenchError::invalid(
                    "--robot",
                    format!("{robot} does not run {suite}/{task}")
                ));
            }
            let spec = EnvSpec::new(&suite, &task, &robot);
            let loops = compare_loops(&spec, episodes, repeats)?;
            let scaling = worker_scaling(root, &spec, workers, scaling_episodes)?;
            report(&spec, &loops, &scaling, json)
        }
    }
}

struct LoopTimes {
    rust: Vec<f64>,
    python: Vec<f64>,
    steps: u64,
}

fn compare_loops(spec: &EnvSpec, episodes: u64, repeats: usize) -> anyhow::Result<LoopTimes> {
    Python::attach(|py| -> anyhow::Result<LoopTimes> {
        let env = SimEnv::make(py, spec)?;
        let pyloop = import(py, "envs.loop")?;
        let seeds: Vec<u64> = (0..episodes).map(|e| 1000 + e).collect();
        let opts = EpisodeOptions {
            max_steps: None,
            check_actions: true,
        };
        let rust_once = |py: Python<'_>| -> anyhow::Result<(u64, f64)> {
            let t = Instant::now();
            let mut steps = 0;
            for &s in &seeds {
                let mut c = ExpertController::new(env.expert(py, &serde_json::Value::Null)?);
                let o = run_episode(py, &env, &mut c, s, &opts, None);
                if let Some(e) = o.error {
                    anyhow::bail!("episode failed in the Rust loop: {e}");
                }
                steps += o.steps;
            }
            Ok((steps, t.elapsed().as_secs_f64()))
        };
        let python_once = |py: Python<'_>| -> anyhow::Result<(u64, f64)> {
            let t = Instant::now();
            let mut steps = 0;
            for &s in &seeds {
                let c = env.expert(py, &serde_json::Value::Null)?;
                let o = pyloop
                    .call_method1("run_episode", (env.py_object(py), c, s))
                    .map_err(|e| py_err(py, "envs.loop.run_episode", e))?;
                let n: u64 = o
                    .get_item("steps")
                    .and_then(|v| v.extract())
                    .map_err(|e| py_err(py, "envs.loop.run_episode", e))?;
                steps += n;
            }
            Ok((steps, t.elapsed().as_secs_f64()))
        };
        // Warm-up of both paths.
        rust_once(py)?;
        python_once(py)?;
        let (mut rust, mut python) = (Vec::new(), Vec::new());
        let mut steps = 0;
        for r in 0..repeats {
            // Alternate which loop goes first.
            let (a, b) = if r % 2 == 0 {
                let a = rust_once(py)?;
                (a, python_once(py)?)
            } else {
                let b = python_once(py)?;
                (rust_once(py)?, b)
            };
            if a.0 != b.0 {
                eprintln!(
                    "warning: the loops ran different step counts on the same seeds (Rust {}, \
                     Python {}): the environment is not deterministic",
                    a.0, b.0
                );
            }
            steps = a.0;
            rust.push(a.0 as f64 / a.1);
            python.push(b.0 as f64 / b.1);
        }
        env.close(py);
        Ok(LoopTimes {
            rust,
            python,
            steps,
        })
    })
}

struct Scaling {
    workers: usize,
    one: f64,
    many: f64,
}

fn worker_scaling(
    root: std::path::PathBuf,
    spec: &EnvSpec,
    workers: usize,
    per_worker: u64,
) -> anyhow::Result<Scaling> {
    let measure = |n: usize| -> anyhow::Result<f64> {
        let pool = Pool::new(PoolOptions::new(root.clone(), n)?)?;
        pool.warm()?;
        // A warm-up episode per worker so every worker has built its simulator.
        let warm: Vec<EpisodeJob> = (0..n as u64).map(|i| unit(spec, 10_000 + i)).collect();
        pool.run(warm, |_, _| {})?;
        let units: Vec<EpisodeJob> = (0..per_worker * n as u64).map(|i| unit(spec, i)).collect();
        let t = Instant::now();
        let mut steps = 0u64;
        let mut err = None;
        pool.run(units, |_, r| match r {
            Ok(o) => steps += o.steps,
            Err(e) => {
                err.get_or_insert(e);
            }
        })?;
        if let Some(e) = err {
            anyhow::bail!("scaling episode failed: {e}");
        }
        Ok(steps as f64 / t.elapsed().as_secs_f64())
    };
    let one = measure(1).context("1 worker")?;
    let many = if workers > 1 {
        measure(workers).with_context(|| format!("{workers} workers"))?
    } else {
        one
    };
    Ok(Scaling { workers, one, many })
}

fn unit(spec: &EnvSpec, seed: u64) -> EpisodeJob {
    EpisodeJob {
        env: spec.clone(),
        seed,
        controller: ControllerSpec::Expert {
            params: serde_json::Value::Null,
        },
        max_steps: None,
        record: None,
    }
}

fn report(spec: &EnvSpec, l: &LoopTimes, s: &Scaling, json: bool) -> anyhow::Result<()> {
    let (rust, python) = (median(&l.rust), median(&l.python));
    let ratio = rust / python;
    let speedup = s.many / s.one;
    if json {
        let v = serde_json::json!({
            "env": spec.label(),
            "steps_per_repeat": l.steps,
            "rust_steps_per_s": l.rust,
            "python_steps_per_s": l.python,
            "rust_median": rust,
            "python_median": python,
            "ratio": ratio,
            "workers": s.workers,
            "one_worker_steps_per_s": s.one,
            "n_workers_steps_per_s": s.many,
            "speedup": speedup,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "env {} ({} steps per repetition, {} repetitions)",
        spec.label(),
        l.steps,
        l.rust.len()
    );
    let rows = vec![
        vec!["Rust loop (embedded)".into(), format!("{rust:.0}")],
        vec!["pure-Python loop".into(), format!("{python:.0}")],
        vec!["ratio Rust / Python".into(), format!("{ratio:.3}")],
        vec!["1 worker".into(), format!("{:.0}", s.one)],
        vec![format!("{} workers", s.workers), format!("{:.0}", s.many)],
        vec![
            format!("speed-up {}x / 1x", s.workers),
            format!("{speedup:.2}"),
        ],
    ];
    println!(
        "{}",
        markdown_table(&["measure", "steps/s (median)"], &rows)
    );
    Ok(())
}
