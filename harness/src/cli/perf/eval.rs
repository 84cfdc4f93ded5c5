//! `bench perf eval`: evaluation trials/s of the engine against a bare Python loop, and the
//! speed-up of N workers over 1.
//!
//! The policy is the preset's, trained under `uniform` on the preset's corpus (both built if
//! missing and cached). Engine side: the trial units `bench run` makes ([`eval_units`]: an
//! [`EpisodeJob`] with a Policy controller each) through a warmed 1-worker pool. Bare side: the
//! same episodes (same environment, seeds, horizon and policy file) in this process with
//! `envs.loop.run_episode` and the loaded policy behind `policies.perf.PolicyController`.
use super::super::common::{self, markdown_table, median};
use super::{alternate, paired_ratio, run_episodes, worker_scaling, Rate};
use crate::engine::scaling::{uniform_job, unscored_datasets};
use crate::engine::{eval_units, EvalPlan};
use crate::errors::BenchError;
use crate::jobs::EpisodeJob;
use crate::python::{import, py_err};
use crate::sim::SimEnv;
use crate::workers::{Pool, PoolOptions};
use anyhow::Context;
use pyo3::prelude::*;
use std::collections::HashSet;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// Preset whose corpus, policy, suite and horizon are used.
    #[arg(long, default_value = "smoke")]
    pub preset: String,
    /// Task (default: the first of the preset's pairs).
    #[arg(long)]
    pub task: Option<String>,
    /// Robot (default: the first that runs the task).
    #[arg(long)]
    pub robot: Option<String>,
    /// Trials per repetition.
    #[arg(long, default_value_t = 4, value_parser = common::at_least_one::<u64>)]
    pub episodes: u64,
    /// Repetitions of each loop (medians are reported).
    #[arg(long, default_value_t = 3, value_parser = common::at_least_one::<usize>)]
    pub repeats: usize,
    /// Training steps of the policy (default: the preset's).
    #[arg(long, value_parser = common::at_least_one::<u64>)]
    pub train_steps: Option<u64>,
    /// Workers for the scaling measurement (default: cores).
    #[arg(long, value_parser = common::at_least_one::<usize>)]
    pub workers: Option<usize>,
    /// Trials per worker in the scaling measurement.
    #[arg(long, default_value_t = 4, value_parser = common::at_least_one::<u64>)]
    pub scaling_episodes: u64,
    #[arg(long)]
    pub json: bool,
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

pub fn run(a: EvalArgs) -> anyhow::Result<()> {
    let workers = common::workers(a.workers);
    let preset = crate::presets::load(&a.preset)?;
    let root = common::root_with_python()?;
    let preset_tasks = (!preset.tasks.is_empty()).then(|| preset.tasks.join(","));
    let pairs = common::filter_pairs(
        common::registry_pairs(None)?,
        Some(&preset.suite),
        a.task.as_deref().or(preset_tasks.as_deref()),
        a.robot.as_deref(),
    )?;
    let Some(pair) = pairs.into_iter().next() else {
        anyhow::bail!(BenchError::invalid(
            "--task/--robot",
            "no (task, robot) pair of the preset's suite matches"
        ));
    };
    let mut plan = EvalPlan::new(vec![pair], 0);
    plan.task_text = crate::engine::task_texts()?;
    let vocab: Vec<String> = plan.task_text.values().cloned().collect();

    let pool = Pool::new(PoolOptions::new(root.clone(), 1)?)?;
    let bars = crate::progress::Bars::new();
    let cx = crate::engine::Context::new(&root, &pool, &bars);
    let prepared = crate::engine::prepare_corpus(&cx, &preset).context("corpus")?;
    let steps = a.train_steps.unwrap_or(preset.train.steps);
    let mut job = uniform_job(
        &preset,
        &unscored_datasets(&prepared),
        &vocab,
        steps,
        0,
        std::path::Path::new(""),
    );
    let key = serde_json::to_string(&job)?;
    let hash = crate::seed::derive(&["perf-eval-policy".into(), key.as_str().into()]);
    job.out_dir = crate::paths::cache_dir(&root)
        .join("perf")
        .join(format!("policy-{hash:016x}"))
        .to_string_lossy()
        .into_owned();
    let trained = crate::engine::train_all(&cx, &[job]).context("policy")?;
    let policy = &trained
        .first()
        .context("the policy's training gave no output")?
        .policy_path;

    let max_steps = (preset.max_steps > 0).then_some(preset.max_steps);
    let units: Vec<EpisodeJob> = eval_units(
        &plan,
        "uniform",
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
        seed: crate::seed::trial_seed(0, "perf-eval", &task, &robot, i),
        ..template.clone()
    };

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
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "evaluation: {} under the preset {} policy ({} trials = {} steps per repetition, {} \
         repetitions)",
        template.env.label(),
        preset.name,
        a.episodes,
        steps_per_rep,
        a.repeats
    );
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
    println!(
        "{}",
        markdown_table(&["measure", "trials/s (median)"], &rows)
    );
    Ok(())
}
