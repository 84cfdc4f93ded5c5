//! `bench run`: the main job — corpus, quality, mixtures, training, evaluation, results.
use super::common;
use crate::engine::{self, early_stop, EvalPlan, RunRequest};
use crate::errors::BenchError;
use crate::mixture::registry;
use crate::results::{self, RunMeta, TrialRecord};
use crate::workers::{Pool, PoolOptions};
use anyhow::Context;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Strategy name(s), comma separated, or `all`.
    #[arg(long)]
    pub method: String,
    /// smoke | default | paper, or a preset TOML file.
    #[arg(long, default_value = "default")]
    pub preset: String,
    /// Training seeds (overrides the preset).
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Trials per task x embodiment (overrides the preset).
    #[arg(long)]
    pub trials: Option<u64>,
    /// Comma list of tasks (default: the preset's, else all).
    #[arg(long)]
    pub tasks: Option<String>,
    /// Comma list of robots to evaluate on (default: the split's, per the preset).
    #[arg(long)]
    pub embodiments: Option<String>,
    #[arg(long)]
    pub workers: Option<usize>,
    /// Run folder (default runs/<preset>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Rerun recordings of the first N trials per cell, or `all`.
    #[arg(long)]
    pub record: Option<String>,
    /// With exactly two methods: evaluate them in rounds of paired trials and stop once an
    /// anytime-valid sequential test (level --stop-alpha) says which has the higher success rate.
    #[arg(long)]
    pub stop_early: bool,
    /// Control path of the robosuite tasks (collection, held-out data, evaluation): native
    /// (Rust control step, default) | robosuite (robosuite's Python controller).
    #[arg(long)]
    pub controller: Option<crate::sim::ControlPath>,
    /// Level of the --stop-early test.
    #[arg(long, default_value_t = 0.05)]
    pub stop_alpha: f64,
    /// Trial indices per cell in each --stop-early round.
    #[arg(long, default_value_t = 10)]
    pub stop_round: u64,
}

pub fn parse_methods(arg: &str) -> anyhow::Result<Vec<String>> {
    let known = registry::names();
    if arg.trim() == "all" {
        return Ok(known.iter().map(|s| s.to_string()).collect());
    }
    let mut out = Vec::new();
    for m in arg.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        if !known.contains(&m) {
            anyhow::bail!(BenchError::unknown("method", m, &known));
        }
        if !out.iter().any(|o: &String| o == m) {
            out.push(m.to_string());
        }
    }
    if out.is_empty() {
        anyhow::bail!(BenchError::invalid("--method", "no method given"));
    }
    Ok(out)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let t_all = Instant::now();
    let methods = parse_methods(&args.method)?;
    let workers = common::workers(args.workers)?;
    let mut preset = crate::presets::load(&args.preset)?;
    if let Some(c) = args.controller {
        preset.controller = c;
    }
    let seeds = args.seeds.unwrap_or(preset.seeds);
    let trials = args.trials.unwrap_or(preset.trials);
    if seeds == 0 || trials == 0 {
        anyhow::bail!(BenchError::invalid(
            "--seeds/--trials",
            "must be at least 1"
        ));
    }
    let record = match args.record.as_deref() {
        None => preset.record,
        Some("all") => u64::MAX,
        Some(n) => n.parse().map_err(|_| {
            BenchError::invalid("--record", format!("'{n}' is not a number or 'all'"))
        })?,
    };
    let stop_early = if args.stop_early {
        if methods.len() != 2 {
            anyhow::bail!(BenchError::invalid(
                "--stop-early",
                format!("compares exactly two methods, got {}", methods.len())
            ));
        }
        if !(args.stop_alpha > 0.0 && args.stop_alpha < 1.0) {
            anyhow::bail!(BenchError::invalid(
                "--stop-alpha",
                format!("{} not in (0, 1)", args.stop_alpha)
            ));
        }
        if args.stop_round == 0 {
            anyhow::bail!(BenchError::invalid("--stop-round", "must be at least 1"));
        }
        Some((args.stop_alpha, args.stop_round))
    } else {
        None
    };
    let root = common::root_with_python()?;
    let plan = eval_plan(&preset, args.tasks.as_deref(), args.embodiments.as_deref())?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| root.join("runs").join(&preset.name));
    let req = RunRequest {
        preset,
        methods,
        seeds,
        trials,
        tasks: None,
        robots: None,
        out,
        record,
        stop_early,
        command: std::env::args().collect::<Vec<_>>().join(" "),
    };
    let pool = Pool::new(PoolOptions::new(root.clone(), workers)?)?;
    execute(&pool, &root, &req, &plan)?;
    eprintln!(
        "run finished in {:.0} s ({workers} workers)",
        t_all.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The (task, robot) cells a run of `preset` evaluates (`--tasks`, `--embodiments` override the
/// preset's), with the task strings; the interpreter must be started.
pub fn eval_plan(
    preset: &crate::presets::Preset,
    tasks: Option<&str>,
    embodiments: Option<&str>,
) -> anyhow::Result<EvalPlan> {
    let tasks_arg = tasks
        .map(str::to_string)
        .or_else(|| (!preset.tasks.is_empty()).then(|| preset.tasks.join(",")));
    let (robots_arg, per_split) = preset.robot_selection(embodiments);
    let pairs = common::filter_pairs(
        common::registry_pairs(None)?,
        Some(&preset.suite),
        tasks_arg.as_deref(),
        robots_arg.as_deref(),
    )?;
    let mut plan = EvalPlan::new(pairs, per_split);
    plan.task_text = engine::task_texts()?;
    plan.control = preset.controller;
    if plan.pairs.is_empty() {
        anyhow::bail!(BenchError::invalid(
            "--tasks/--embodiments",
            "no (task, robot) pair left to evaluate"
        ));
    }
    Ok(plan)
}

/// The stages; every one resumable.
pub fn execute(
    pool: &Pool,
    root: &std::path::Path,
    req: &RunRequest,
    plan: &EvalPlan,
) -> anyhow::Result<()> {
    let preset = &req.preset;
    std::fs::create_dir_all(&req.out).map_err(|e| BenchError::io(&req.out, e))?;
    let meta = RunMeta {
        preset: preset.name.clone(),
        methods: req.methods.clone(),
        seeds: (0..req.seeds).collect(),
        trials: req.trials,
        tasks: plan.tasks.clone(),
        embodiments: engine::embodiments_of(plan),
        suite: plan.suite.clone(),
        started: engine::now_rfc3339(),
        command: req.command.clone(),
        git_rev: engine::git_rev(root),
        controller: preset.controller,
        n_datasets: None,
    };
    engine::write_meta(&req.out, &meta)?;

    let t = Instant::now();
    let prepared = engine::prepare_corpus(pool, root, preset).context("corpus")?;
    eprintln!(
        "corpus: {} datasets + {} held-out ready ({:.0} s)",
        prepared.datasets.len(),
        prepared.heldout.len(),
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let (table, rows) = engine::quality_table(pool, root, preset, &prepared).context("quality")?;
    results::write_json(&req.out.join(results::QUALITY_FILE), &rows)?;
    eprintln!(
        "quality: {} datasets x {} seeds, Kendall tau {} ({:.0} s)",
        rows.len(),
        preset.quality.seeds,
        table
            .kendall_tau
            .map(|t| format!("{t:.3}"))
            .unwrap_or_else(|| "n/a".into()),
        t.elapsed().as_secs_f64()
    );

    let (beta, beta_src) = engine::beta_for(root, preset);
    eprintln!("beta-hat = {beta:.3} ({beta_src})");
    // The fit behind a measured β̂ travels with the run, for the report's Fig. 2.
    if preset.strategy.beta.is_none() {
        if let Some(fit) = engine::measured_scaling(root, preset) {
            results::write_json(&req.out.join(results::SCALING_FILE), &fit)?;
        }
    }
    let strategy = engine::strategy_config(preset, beta);
    let paths: Vec<String> = table.datasets.iter().map(|d| d.path.clone()).collect();
    let vocab: Vec<String> = plan.task_text.values().cloned().collect();
    let mut jobs = Vec::new();
    for m in &req.methods {
        for s in 0..req.seeds {
            let dir = req.out.join("policies").join(format!("{m}-seed{s}"));
            jobs.push(engine::train_job(
                preset, m, s, &strategy, &rows, &paths, &vocab, &dir,
            ));
        }
    }
    let t = Instant::now();
    let pb = common::bar(jobs.len() as u64, "training");
    let outs = engine::train_all(pool, jobs.clone(), |j, r| {
        pb.inc(1);
        match r {
            Ok(o) => common::say(
                &pb,
                format!(
                    "trained {} seed {}: loss {:.4}{}, {:.0} steps/s",
                    j.method,
                    j.seed,
                    o.final_loss,
                    o.heldout_loss
                        .map(|h| format!(", held-out {h:.4}"))
                        .unwrap_or_default(),
                    o.steps_per_s
                ),
            ),
            Err(e) => common::say(
                &pb,
                format!("training {} seed {} failed: {e}", j.method, j.seed),
            ),
        }
    })
    .context("training")?;
    pb.finish_and_clear();
    eprintln!(
        "training: {} policies ({:.0} s)",
        outs.len(),
        t.elapsed().as_secs_f64()
    );
    for o in &outs {
        let dst = results::weights_path(&req.out, &o.method, o.seed);
        let rows = results::read_weights(std::path::Path::new(&o.weights_csv))?;
        results::write_weights(&dst, &rows)?;
        if req.record > 0 {
            let rrd = req
                .out
                .join("recordings")
                .join(format!("train-{}-seed{}.rrd", o.method, o.seed));
            engine::record_training(&rows, &o.method, o.seed, &preset.name, &rrd)?;
        }
    }

    let done = results::done_keys(&results::read_trials(&req.out)?);
    let max_steps = (preset.max_steps > 0).then_some(preset.max_steps);
    let mut units = Vec::new();
    for o in &outs {
        units.extend(engine::eval_units(
            plan,
            &o.method,
            o.seed,
            &o.policy_path,
            req.trials,
            max_steps,
            &done,
            req.record,
            &req.out.join("recordings"),
        ));
    }
    if req.record > 0 && !units.is_empty() {
        engine::write_episode_blueprint(&req.out.join("recordings"))?;
    }
    let t = Instant::now();
    let total = units.len();
    let pb = common::bar(total as u64, "trials");
    let mut ran = 0;
    match req.stop_early {
        None => {
            ran += run_trials(pool, req, units, &pb)?;
            pb.finish_and_clear();
        }
        Some((alpha, round)) => {
            let (a, b) = (&req.methods[0], &req.methods[1]);
            let max_pairs = req.trials * req.seeds * plan.pairs.len() as u64;
            let mut rest = units;
            let state = loop {
                let state =
                    early_stop::replay(&results::read_trials(&req.out)?, a, b, alpha, max_pairs)?;
                if state.stopped() || rest.is_empty() {
                    break state;
                }
                let next = rest.iter().map(|u| u.key.trial).min().unwrap_or(0);
                let end = (next / round + 1) * round;
                let (now, later): (Vec<_>, Vec<_>) =
                    rest.into_iter().partition(|u| u.key.trial < end);
                rest = later;
                ran += run_trials(pool, req, now, &pb)?;
                common::say(&pb, format!("round up to trial {end}: {ran} trials run"));
            };
            results::write_json(&req.out.join(early_stop::FILE), &state)?;
            pb.finish_and_clear();
            eprintln!("{}", state.line());
        }
    }
    eprintln!(
        "evaluation: {ran} new trials of {total} planned ({:.0} s), {} already logged",
        t.elapsed().as_secs_f64(),
        done.len()
    );
    let all = results::read_trials(&req.out)?;
    let errored: Vec<&TrialRecord> = all.iter().filter(|t| t.error.is_some()).collect();
    if let Some(first) = errored.first() {
        eprintln!(
            "warning: {} of {} trials ended with an error (counted as failures); first: {}",
            errored.len(),
            all.len(),
            first.error.as_deref().unwrap_or("")
        );
    }
    results::write_summary(&req.out)?;
    print_table(&req.out, &req.methods, &plan.tasks)?;
    println!("results in {}", req.out.display());
    Ok(())
}

/// Runs `units` on the pool (appending to the run's `trials.jsonl`), ticking the bar.
fn run_trials(
    pool: &Pool,
    req: &RunRequest,
    units: Vec<engine::EvalUnit>,
    pb: &indicatif::ProgressBar,
) -> anyhow::Result<usize> {
    engine::run_trials(pool, &req.out, units, || pb.inc(1)).context("evaluation")
}

/// Table 1 (seen / unseen) for what ran.
pub fn print_table(
    out: &std::path::Path,
    methods: &[String],
    tasks: &[String],
) -> anyhow::Result<()> {
    let trials = results::read_trials(out)?;
    let a = crate::stats::aggregate::Analysis::new(&trials, methods, tasks, "uniform");
    let (seen, unseen, note) = crate::report::sections::table1(&a);
    println!("{}\n{}\n{}", seen.md, unseen.md, note.md);
    Ok(())
}
