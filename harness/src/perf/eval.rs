//! `bench perf eval`: evaluation trials/s of the engine against a bare Python loop, and the
//! speed-up of N workers over 1.
//!
//! The policy is the preset's, trained under `uniform` on the preset's corpus (both built if
//! missing and cached). Engine side: the trial units `bench run` makes ([`eval_units`]: an
//! [`EpisodeJob`] with a Policy controller each) through a warmed 1-worker pool. Bare side: the
//! same episodes (same environment, seeds, horizon and policy file) in this process with
//! `envs.loop.run_episode` and the loaded policy behind `policies.perf.PolicyController`.
use super::{alternate, median, paired_ratio, run_episodes, worker_scaling, Rate};
use crate::engine::scaling::{uniform_job, unscored_datasets};
use crate::engine::{eval_units, EvalGrid};
use crate::errors::BenchError;
use crate::jobs::EpisodeJob;
use crate::python::{import, py_err};
use crate::report::table::markdown_table;
use crate::sim::SimEnv;
use crate::workers::{Pool, PoolOptions};
use anyhow::Context;
use pyo3::prelude::*;
use std::collections::HashSet;
use std::fmt::Write as _;
use std::time::Instant;

/// What `bench perf eval` measures (see the command's flags).
#[derive(Debug, Clone)]
pub struct EvalSettings {
    pub preset: crate::presets::Preset,
    /// Task (default: the first of the preset's pairs).
    pub task: Option<String>,
    /// Robot (default: the first that runs the task).
    pub robot: Option<String>,
    /// Trials per repetition.
    pub episodes: u64,
    /// Repetitions of each loop (medians are reported).
    pub repeats: usize,
    /// Training steps of the policy (default: the preset's).
    pub train_steps: Option<u64>,
    /// Workers for the scaling measurement, as asked (`None`: cores) and resolved.
    pub workers_arg: Option<usize>,
    pub workers: usize,
    /// Trials per worker in the scaling measurement.
    pub scaling_episodes: u64,
    /// Compare these control paths instead.
    pub controller: Option<Vec<crate::sim::ControlPath>>,
    /// Measure the Ray executor beside the local pool instead, at this address (`None`: a
    /// loopback cluster started for the measurement).
    pub ray: Option<Option<String>>,
    /// `--shared-dir`, for Ray.
    pub shared: Option<crate::cluster_share::SharedDir>,
    pub json: bool,
}

/// The preset's policy for perf measurements: `uniform` on the preset's corpus (both built if
/// missing), cached under `cache/perf/` by the training job's contents.
fn perf_policy(
    pool: &Pool,
    root: &std::path::Path,
    preset: &crate::presets::Preset,
    vocab: &[String],
    train_steps: Option<u64>,
) -> anyhow::Result<String> {
    let bars = crate::progress::Bars::new();
    let cx = crate::engine::Context::new(root, pool, &bars);
    let prepared = crate::engine::prepare_corpus(&cx, preset).context("corpus")?;
    let steps = train_steps.unwrap_or(preset.train.steps);
    let mut job = uniform_job(
        preset,
        &unscored_datasets(&prepared),
        vocab,
        steps,
        0,
        std::path::Path::new(""),
    );
    let key = serde_json::to_string(&job)?;
    let hash = crate::seed::derive(&["perf-eval-policy".into(), key.as_str().into()]);
    job.out_dir = crate::paths::cache_dir(root)
        .join("perf")
        .join(format!("policy-{hash:016x}"))
        .to_string_lossy()
        .into_owned();
    let trained = crate::engine::train_all(&cx, &[job]).context("policy")?;
    Ok(trained
        .first()
        .context("the policy's training gave no output")?
        .policy_path
        .clone())
}

/// `--controller`: the evaluation stage's trials on each control path, side by side.
fn compare_control(
    a: &EvalSettings,
    preset: &crate::presets::Preset,
    root: &std::path::Path,
    workers: usize,
    paths: &[crate::sim::ControlPath],
) -> anyhow::Result<String> {
    let mut out = String::new();
    let mut uniq: Vec<crate::sim::ControlPath> = Vec::new();
    for p in paths {
        if !uniq.contains(p) {
            uniq.push(*p);
        }
    }
    let preset_tasks = (!preset.tasks.is_empty()).then(|| preset.tasks.join(","));
    let (robots, per_split) = preset.robot_selection(a.robot.as_deref());
    let pairs = crate::sim::filter_pairs(
        crate::sim::registry_pairs(None)?,
        Some(&preset.suite),
        a.task.as_deref().or(preset_tasks.as_deref()),
        robots.as_deref(),
    )?;
    let mut plan = EvalGrid::new(pairs, per_split);
    if plan.pairs.is_empty() {
        anyhow::bail!(BenchError::invalid(
            "--task/--robot",
            "no (task, robot) pair of the preset's suite matches"
        ));
    }
    plan.task_text = crate::engine::task_texts()?;
    let vocab: Vec<String> = plan.task_text.values().cloned().collect();
    let pool = Pool::new(PoolOptions::new(root.to_path_buf(), workers)?)?;
    let policy = perf_policy(&pool, root, preset, &vocab, a.train_steps)?;
    let max_steps = (preset.max_steps > 0).then_some(preset.max_steps);
    let units_for = |c: crate::sim::ControlPath, trials: u64| -> Vec<EpisodeJob> {
        let mut p = plan.clone();
        p.control = c;
        eval_units(
            &p,
            "uniform",
            0,
            preset.eval_seed,
            &policy,
            trials,
            max_steps,
            &HashSet::new(),
            0,
            std::path::Path::new(""),
        )
        .into_iter()
        .map(|u| u.job)
        .collect()
    };
    // Warm-up: every worker loads the policy and builds each cell's simulator on each path.
    for &c in &uniq {
        let mut warm = units_for(c, 1);
        let again = warm.clone();
        warm.extend(again);
        run_episodes(&pool, warm).with_context(|| format!("{c} warm-up"))?;
    }
    let mut loops: Vec<Box<dyn FnMut() -> anyhow::Result<Rate> + '_>> = Vec::new();
    for &c in &uniq {
        let units = units_for(c, a.episodes);
        let pool = &pool;
        loops.push(Box::new(move || run_episodes(pool, units.clone())));
    }
    let mut refs: Vec<&mut dyn FnMut() -> anyhow::Result<Rate>> =
        loops.iter_mut().map(|b| b.as_mut() as _).collect();
    let results = super::rotate(a.repeats, &mut refs)?;
    drop(refs);
    drop(loops);
    let cells = plan.pairs.len() as u64;
    let stage_trials = cells * preset.trials;
    let mut rows = Vec::new();
    let mut js = Vec::new();
    let mut native_stage = None;
    let mut robosuite_stage = None;
    for (i, c) in uniq.iter().enumerate() {
        let r = &results[i];
        let tps = median(&r.iter().map(Rate::trials_per_s).collect::<Vec<_>>());
        let sps = median(&r.iter().map(Rate::steps_per_s).collect::<Vec<_>>());
        let cores = median(&r.iter().map(|x| x.cpu_secs / x.secs).collect::<Vec<_>>());
        let steps = r.first().map(|x| x.steps).unwrap_or(0);
        let stage = stage_trials as f64 / tps;
        match c {
            crate::sim::ControlPath::Native => native_stage = Some(stage),
            crate::sim::ControlPath::Robosuite => robosuite_stage = Some(stage),
        }
        rows.push(vec![
            c.to_string(),
            steps.to_string(),
            format!("{tps:.3}"),
            format!("{sps:.0}"),
            format!("{:.0}", sps / workers as f64),
            format!("{cores:.2}"),
            format!("{:.0} s", stage),
        ]);
        js.push(serde_json::json!({
            "controller": c, "steps_per_repeat": steps, "trials_per_s": tps,
            "steps_per_s": sps, "cores_used": cores, "projected_stage_s": stage,
            "trials_per_s_all": r.iter().map(Rate::trials_per_s).collect::<Vec<_>>(),
        }));
    }
    let speedup = match (native_stage, robosuite_stage) {
        (Some(n), Some(r)) => Some(r / n),
        _ => None,
    };
    if a.json {
        let v = serde_json::json!({
            "preset": preset.name, "cells": cells, "trials_per_cell": a.episodes,
            "repeats": a.repeats, "workers": workers, "stage_trials": stage_trials,
            "paths": js, "stage_speedup": speedup,
        });
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(out);
    }
    writeln!(
        out,
        "evaluation stage of preset {}: {cells} cells x {} trials per repetition, {}          repetitions, {workers} workers, the preset's uniform policy",
        preset.name, a.episodes, a.repeats
    )?;
    writeln!(
        out,
        "{}",
        markdown_table(
            &[
                "controller",
                "steps/rep",
                "trials/s",
                "steps/s",
                "steps/s per worker",
                "cores used",
                &format!("projected stage ({stage_trials} trials)"),
            ],
            &rows
        )
    )?;
    if let Some(x) = speedup {
        writeln!(
            out,
            "evaluation stage: native {x:.2}x shorter than robosuite (median trials/s)"
        )?;
    }
    Ok(out)
}

/// The bare loop's objects, kept across repetitions.
struct Bare {
    env: SimEnv,
    controller: Py<PyAny>,
}

impl Bare {
    fn new(unit: &EpisodeJob) -> anyhow::Result<Bare> {
        let crate::jobs::ControllerSpec::Policy { path, task_text } = &unit.controller else {
            anyhow::bail!("perf eval: the unit has no policy controller");
        };
        Ok(Python::attach(|py| -> crate::errors::Result<Bare> {
            let env = SimEnv::make(py, &unit.env)?;
            let policy = import(py, "policies.export")?
                .call_method1("load_policy", (path.as_str(),))
                .map_err(|e| py_err(py, &format!("load policy {path}"), e))?;
            let task = task_text.as_deref().unwrap_or(&unit.env.task);
            let controller = import(py, "policies.perf")?
                .call_method1("PolicyController", (policy, task, unit.env.robot.as_str()))
                .map_err(|e| py_err(py, "policies.perf.PolicyController", e))?
                .unbind();
            Ok(Bare { env, controller })
        })?)
    }

    /// The units' episodes in `envs.loop.run_episode`, timed.
    fn run(&self, units: &[EpisodeJob]) -> anyhow::Result<Rate> {
        Ok(Python::attach(|py| -> crate::errors::Result<Rate> {
            let pyloop = import(py, "envs.loop")?;
            let me = std::process::id();
            let cpu0 = super::cpu_secs(me).unwrap_or(f64::NAN);
            let t = Instant::now();
            let mut steps = 0u64;
            for u in units {
                let o = pyloop
                    .call_method1(
                        "run_episode",
                        (
                            self.env.py_object(py),
                            self.controller.bind(py),
                            u.seed,
                            u.max_steps,
                        ),
                    )
                    .map_err(|e| py_err(py, "envs.loop.run_episode", e))?;
                let get = |k: &str| o.get_item(k).map_err(|e| py_err(py, "run_episode", e));
                if let Some(e) = get("error")?
                    .extract::<Option<String>>()
                    .map_err(|e| py_err(py, "run_episode", e))?
                {
                    return Err(BenchError::Python {
                        context: "bare evaluation loop".into(),
                        message: e,
                    });
                }
                steps += get("steps")?
                    .extract::<u64>()
                    .map_err(|e| py_err(py, "run_episode", e))?;
            }
            let secs = t.elapsed().as_secs_f64();
            Ok(Rate {
                trials: units.len() as u64,
                steps,
                secs,
                cpu_secs: super::cpu_secs(me).unwrap_or(f64::NAN) - cpu0,
            })
        })?)
    }

    fn close(self) {
        Python::attach(|py| self.env.close(py));
    }
}

/// Trials/s of the engine against the bare loop and the worker scaling (or, with `controller`,
/// the control paths side by side; with `ray`, the Ray executor beside the local pool),
/// rendered; the interpreter must be started (at `root`).
pub fn run(root: &std::path::Path, a: EvalSettings) -> anyhow::Result<String> {
    let mut out = String::new();
    let workers = a.workers;
    let preset = a.preset.clone();
    let root = root.to_path_buf();
    let shared = a.shared.clone();
    let preset_tasks = (!preset.tasks.is_empty()).then(|| preset.tasks.join(","));
    let pairs = crate::sim::filter_pairs(
        crate::sim::registry_pairs(None)?,
        Some(&preset.suite),
        a.task.as_deref().or(preset_tasks.as_deref()),
        a.robot.as_deref(),
    )?;
    if let Some(paths) = a.controller.clone() {
        return compare_control(&a, &preset, &root, workers, &paths);
    }
    let Some(pair) = pairs.into_iter().next() else {
        anyhow::bail!(BenchError::invalid(
            "--task/--robot",
            "no (task, robot) pair of the preset's suite matches"
        ));
    };
    let mut plan = EvalGrid::new(vec![pair], 0);
    plan.task_text = crate::engine::task_texts()?;
    let vocab: Vec<String> = plan.task_text.values().cloned().collect();

    let pool = Pool::new(PoolOptions::new(root.clone(), 1)?)?;
    let policy = perf_policy(&pool, &root, &preset, &vocab, a.train_steps)?;
    let policy = &policy;

    let max_steps = (preset.max_steps > 0).then_some(preset.max_steps);
    let units: Vec<EpisodeJob> = eval_units(
        &plan,
        "uniform",
        0,
        0,
        policy,
        a.episodes,
        max_steps,
        &HashSet::new(),
        0, // no recordings: the bare loop records nothing either
        std::path::Path::new(""),
    )
    .into_iter()
    .map(|u| u.job)
    .collect();
    let template = units[0].clone();
    let task = template.env.task.clone();
    let robot = template.env.robot.clone();
    let extra = |i: u64| EpisodeJob {
        // Warm-up episodes apart from any trial's.
        seed: crate::seed::derive(&[
            "perf-eval".into(),
            task.as_str().into(),
            robot.as_str().into(),
            i.into(),
        ]),
        ..template.clone()
    };

    if let Some(address) = a.ray.clone() {
        drop(pool);
        return super::ray::compare(
            super::ray::Setup {
                root: &root,
                address,
                workers: a.workers_arg,
                shared,
                per_slot: a.scaling_episodes,
                repeats: a.repeats,
                json: a.json,
                label: format!(
                    "{} under the preset {} policy",
                    template.env.label(),
                    preset.name
                ),
            },
            extra,
        );
    }
    // Warm both paths: the worker loads the policy and builds the simulator, so does this process.
    run_episodes(&pool, vec![extra(10_000)]).context("engine warm-up")?;
    let bare = Bare::new(&template)?;
    bare.run(&[extra(10_001)]).context("bare warm-up")?;
    let pairs = alternate(
        a.repeats,
        || run_episodes(&pool, units.clone()),
        || bare.run(&units),
    )?;
    bare.close();
    drop(pool);
    for (e, b) in &pairs {
        if e.steps != b.steps {
            eprintln!(
                "warning: the loops ran different step counts on the same episodes (engine {}, \
                 bare {}): the rollouts are not deterministic",
                e.steps, b.steps
            );
        }
    }
    let scaling = worker_scaling(&root, workers, a.scaling_episodes, a.repeats, extra)?;

    let engine: Vec<f64> = pairs.iter().map(|p| p.0.trials_per_s()).collect();
    let bare_: Vec<f64> = pairs.iter().map(|p| p.1.trials_per_s()).collect();
    let (me, mb) = (median(&engine), median(&bare_));
    let ratio = me / mb;
    let paired = paired_ratio(
        &engine
            .iter()
            .zip(&bare_)
            .map(|(e, b)| (*e, *b))
            .collect::<Vec<_>>(),
    );
    let (one, many) = scaling.trials_per_s();
    let (one_steps, many_steps) = scaling.steps_per_s();
    let (one_cores, many_cores) = scaling.cores_used();
    let speedup = many / one;
    let steps_per_rep = pairs.first().map(|p| p.0.steps).unwrap_or(0);
    let (engine_cpu, bare_cpu) = (
        median(
            &pairs
                .iter()
                .map(|p| p.0.trials_per_cpu_s())
                .collect::<Vec<_>>(),
        ),
        median(
            &pairs
                .iter()
                .map(|p| p.1.trials_per_cpu_s())
                .collect::<Vec<_>>(),
        ),
    );
    let (engine_steps, bare_steps) = (
        median(&pairs.iter().map(|p| p.0.steps_per_s()).collect::<Vec<_>>()),
        median(&pairs.iter().map(|p| p.1.steps_per_s()).collect::<Vec<_>>()),
    );
    if a.json {
        let v = serde_json::json!({
            "preset": preset.name,
            "env": template.env.label(),
            "policy": policy,
            "trials_per_repeat": a.episodes,
            "steps_per_repeat": steps_per_rep,
            "engine_trials_per_s": engine,
            "bare_trials_per_s": bare_,
            "engine_median": me,
            "bare_median": mb,
            "ratio": ratio,
            "paired_ratio_median": paired,
            "engine_trials_per_cpu_s": engine_cpu,
            "bare_trials_per_cpu_s": bare_cpu,
            "cpu_ratio": engine_cpu / bare_cpu,
            "workers": scaling.workers,
            "one_worker_trials_per_s": one,
            "n_workers_trials_per_s": many,
            "one_worker_steps_per_s": one_steps,
            "n_workers_steps_per_s": many_steps,
            "scaling_trials_per_worker": a.scaling_episodes,
            "one_worker_cores_used": one_cores,
            "n_workers_cores_used": many_cores,
            "speedup": speedup,
            "goals": {"ratio": 0.95, "speedup_on_2": 1.8},
        });
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(out);
    }
    writeln!(
        out,
        "evaluation: {} under the preset {} policy ({} trials = {} steps per repetition, {} \
         repetitions)",
        template.env.label(),
        preset.name,
        a.episodes,
        steps_per_rep,
        a.repeats
    )?;
    let rows = vec![
        vec![
            format!("engine, 1 worker ({engine_steps:.0} steps/s)"),
            format!("{me:.3}"),
        ],
        vec![
            format!("bare Python loop ({bare_steps:.0} steps/s)"),
            format!("{mb:.3}"),
        ],
        vec![
            "ratio of the medians (goal >= 0.95)".into(),
            format!("{ratio:.3}"),
        ],
        vec![
            "median of the per-repetition ratios".into(),
            format!("{paired:.3}"),
        ],
        vec![
            format!("per CPU second: engine {engine_cpu:.3}, bare {bare_cpu:.3}; ratio"),
            format!("{:.3}", engine_cpu / bare_cpu),
        ],
        vec![
            format!(
                "1 worker ({} trials, {one_steps:.0} steps/s, {one_cores:.2} cores used)",
                a.scaling_episodes
            ),
            format!("{one:.3}"),
        ],
        vec![
            format!(
                "{} workers ({} trials, {many_steps:.0} steps/s, {many_cores:.2} cores used)",
                scaling.workers,
                a.scaling_episodes * scaling.workers as u64
            ),
            format!("{many:.3}"),
        ],
        vec![
            format!("speed-up {}x / 1x (goal >= 1.8 on 2)", scaling.workers),
            format!("{speedup:.2}"),
        ],
    ];
    writeln!(
        out,
        "{}",
        markdown_table(&["measure", "trials/s (median)"], &rows)
    )?;
    Ok(out)
}
