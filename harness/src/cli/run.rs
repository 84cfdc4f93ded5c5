//! `bench run`: the main job — corpus, quality, mixtures, training, evaluation, results.
use super::common;
use crate::engine::{self, Context, EvalPlan, RunRequest, StopEarly};
use crate::errors::BenchError;
use crate::mixture::registry;
use crate::progress::Bars;
use crate::results::TrialRecord;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Strategy name(s), comma separated, or `all`.
    #[arg(long)]
    pub method: String,
    /// Baselines evaluated beside the method(s) for Table 1: `none` or a comma list (default:
    /// the preset's `baselines`). Ignored with --stop-early, which compares exactly two methods.
    #[arg(long)]
    pub baselines: Option<String>,
    /// smoke | default | paper, or a preset TOML file.
    #[arg(long, default_value = "default")]
    pub preset: String,
    /// Training seeds (overrides the preset).
    #[arg(long, value_parser = common::at_least_one::<u64>)]
    pub seeds: Option<u64>,
    /// Trials per task x embodiment (overrides the preset).
    #[arg(long, value_parser = common::at_least_one::<u64>)]
    pub trials: Option<u64>,
    /// Evaluation seed the episodes derive from (overrides the preset's `eval_seed`, 0): every
    /// method and training seed meets the same episodes; another value gives disjoint ones.
    #[arg(long)]
    pub eval_seed: Option<u64>,
    /// Comma list of tasks, or `all` (default: the preset's, else all).
    #[arg(long)]
    pub tasks: Option<String>,
    /// Comma list of robots to evaluate on (default: the split's, per the preset).
    #[arg(long)]
    pub embodiments: Option<String>,
    #[arg(long, value_parser = common::at_least_one::<usize>)]
    pub workers: Option<usize>,
    #[command(flatten)]
    pub exec: common::ExecArgs,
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
    /// Level of the --stop-early test, in (0, 1).
    #[arg(long, default_value_t = 0.05, value_parser = common::open_unit_interval)]
    pub stop_alpha: f64,
    /// Trial indices per cell in each --stop-early round.
    #[arg(long, default_value_t = 10, value_parser = common::at_least_one::<u64>)]
    pub stop_round: u64,
    /// Run a very large plan (over a million trials or a thousand trainings).
    #[arg(long)]
    pub yes: bool,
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

/// The baselines of a run: `--baselines none|a,b`, else the preset's.
pub fn parse_baselines(arg: Option<&str>, preset: &[String]) -> anyhow::Result<Vec<String>> {
    match arg.map(str::trim) {
        None => Ok(preset.to_vec()),
        Some("none") => Ok(Vec::new()),
        Some("all") => anyhow::bail!(BenchError::invalid(
            "--baselines",
            "'all' is not a baseline list; name them, or pass --method all"
        )),
        Some(list) => parse_methods(list).map_err(|e| {
            anyhow::anyhow!(crate::errors::one_line(&e).replace("--method", "--baselines"))
        }),
    }
}

/// Every method a run trains and evaluates: the baselines first (Table 1's order), then the
/// requested methods not among them.
pub fn with_baselines(requested: &[String], baselines: &[String]) -> Vec<String> {
    let mut out: Vec<String> = baselines.to_vec();
    for m in requested {
        if !out.contains(m) {
            out.push(m.clone());
        }
    }
    out
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let t_all = Instant::now();
    let requested = parse_methods(&args.method)?;
    let mut preset = crate::presets::load(&args.preset)?;
    let baselines = if args.stop_early {
        Vec::new()
    } else {
        parse_baselines(args.baselines.as_deref(), &preset.baselines)?
    };
    let methods = with_baselines(&requested, &baselines);
    if let Some(c) = args.controller {
        preset.controller = c;
    }
    let seeds = args.seeds.unwrap_or(preset.seeds);
    let trials = args.trials.unwrap_or(preset.trials);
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
        Some(StopEarly {
            alpha: args.stop_alpha,
            round: args.stop_round,
        })
    } else {
        None
    };
    let n_methods = methods.len() as u64;
    // Refused before anything starts or is written; again once the cells are known.
    common::check_plan_size(n_methods, seeds, trials, None, args.yes)?;
    let root = common::root_with_python()?;
    crate::presets::check_policy(&preset)?;
    let out = args.exec.place(
        args.out
            .clone()
            .unwrap_or_else(|| root.join("runs").join(&preset.name)),
    )?;
    // Before anything is printed or written: a cluster that does not answer is refused here.
    let exec = args.exec.executor(&root, args.workers, &[out.as_path()])?;
    let plan = eval_plan(&preset, args.tasks.as_deref(), args.embodiments.as_deref())?;
    let planned = common::check_plan_size(
        n_methods,
        seeds,
        trials,
        Some(plan.pairs.len() as u64),
        args.yes,
    )?;
    eprintln!("plan: {planned} trials");
    let req_preset_eval_seed = preset.eval_seed;
    let req = RunRequest {
        preset,
        methods,
        baselines,
        seeds,
        eval_seed: args.eval_seed.unwrap_or(req_preset_eval_seed),
        trials,
        out,
        record,
        stop_early,
        command: std::env::args().collect::<Vec<_>>().join(" "),
    };
    let bars = Bars::new();
    let outcome = engine::run(&Context::new(&root, exec.as_ref(), &bars), &req, &plan)?;
    drop(bars);
    print_table(
        &outcome.trials,
        &req.methods,
        &plan.tasks,
        &outcome.reused_methods(),
        outcome.beta_fallback.clone(),
    );
    println!("results in {}", req.out.display());
    eprintln!(
        "run finished in {:.0} s ({})",
        t_all.elapsed().as_secs_f64(),
        exec.describe()
    );
    super::eval::all_errored(&outcome.trials)
}

/// The (task, robot) cells a run of `preset` evaluates (`--tasks`, `--embodiments` override the
/// preset's), with the task strings and control path; the interpreter must be started.
pub fn eval_plan(
    preset: &crate::presets::Preset,
    tasks: Option<&str>,
    embodiments: Option<&str>,
) -> anyhow::Result<EvalPlan> {
    let tasks_arg = task_filter(&preset.tasks, tasks);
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

/// The task filter of a run: `--tasks` (`all`: every task of the suite, whatever the preset
/// lists), else the preset's list, else none (all tasks).
fn task_filter(preset_tasks: &[String], arg: Option<&str>) -> Option<String> {
    match arg.map(str::trim) {
        Some("all") => None,
        Some(t) => Some(t.to_string()),
        None => (!preset_tasks.is_empty()).then(|| preset_tasks.join(",")),
    }
}

/// Table 1 (seen / unseen) for what ran; `reused` rows were taken from the baseline cache.
pub fn print_table(
    trials: &[TrialRecord],
    methods: &[String],
    tasks: &[String],
    reused: &std::collections::BTreeSet<String>,
    beta_fallback: Option<String>,
) {
    let mut a = crate::stats::aggregate::Analysis::new(trials, methods, tasks, "uniform");
    a.reused = reused.clone();
    a.beta_fallback = beta_fallback;
    let (seen, unseen, note) = crate::report::sections::table1(&a);
    println!("{}\n{}\n{}", seen.md, unseen.md, note.md);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(xs: &[&str]) -> Vec<String> {
        xs.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn baselines_come_first_and_the_flag_overrides_the_preset() {
        let preset = v(&[
            "uniform",
            "quality-filter",
            "temperature",
            "pyramidmix-static",
        ]);
        let b = parse_baselines(None, &preset).unwrap();
        assert_eq!(b, preset);
        assert_eq!(
            with_baselines(&v(&["pyramidmix"]), &b),
            v(&[
                "uniform",
                "quality-filter",
                "temperature",
                "pyramidmix-static",
                "pyramidmix"
            ])
        );
        // A requested baseline is not run twice.
        assert_eq!(
            with_baselines(&v(&["temperature", "uniform"]), &v(&["uniform"])),
            v(&["uniform", "temperature"])
        );
        assert!(parse_baselines(Some("none"), &preset).unwrap().is_empty());
        assert_eq!(
            parse_baselines(Some("uniform,temperature"), &preset).unwrap(),
            v(&["uniform", "temperature"])
        );
        let e = parse_baselines(Some("uniform,unifrom"), &preset)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unifrom"), "{e}");
        assert!(parse_baselines(Some("all"), &preset).is_err());
    }

    #[test]
    fn task_filter_takes_the_flag_then_the_preset_and_all_lifts_it() {
        let preset = vec!["drawer".to_string(), "stack".to_string()];
        assert_eq!(task_filter(&preset, None).as_deref(), Some("drawer,stack"));
        assert_eq!(task_filter(&preset, Some("pour")).as_deref(), Some("pour"));
        assert_eq!(task_filter(&preset, Some(" all ")), None);
        assert_eq!(task_filter(&[], None), None);
    }
}
