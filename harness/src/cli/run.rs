//! `bench run`: the main job — corpus, quality, mixtures, training, evaluation, results.
use super::common;
use crate::engine::{self, request, Context, RunRequest, StopEarly};
use crate::errors::BenchError;
use crate::progress::Bars;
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
    /// A tuning run: training seeds from the preset's `tuning.seed_base` (100) and the episodes
    /// of its `tuning.eval_seed` (1), disjoint from the reported run's; out: runs/<preset>-tuning.
    #[arg(long, conflicts_with = "eval_seed")]
    pub tuning: bool,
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
    /// Seconds a trial may take per control step: a trial still running after its step limit
    /// (plus the reset) times this ends as a fault (the simulator or the harness hung) and its
    /// worker is replaced (overrides the preset's `step_budget_s`, default 0.25).
    #[arg(long, value_parser = common::step_budget)]
    pub step_budget: Option<f64>,
    /// Run a very large plan (over a million trials or a thousand trainings).
    #[arg(long)]
    pub yes: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let t_all = Instant::now();
    let requested = request::parse_methods(&args.method)?;
    let mut preset = crate::presets::load(&args.preset)?;
    let baselines = if args.stop_early {
        Vec::new()
    } else {
        request::parse_baselines(args.baselines.as_deref(), &preset.baselines)?
    };
    let methods = request::with_baselines(&requested, &baselines);
    if let Some(c) = args.controller {
        preset.controller = c;
    }
    if let Some(b) = args.step_budget {
        preset.step_budget_s = b;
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
    request::check_run_size(n_methods, seeds, trials, None, args.yes)?;
    if !args.tuning && preset.seed_base.saturating_add(seeds) > preset.tuning.seed_base {
        anyhow::bail!(BenchError::invalid(
            "--seeds",
            format!(
                "{seeds} training seeds from {} reach the preset's tuning seeds (from {}); a reported run stays below them",
                preset.seed_base, preset.tuning.seed_base
            )
        ));
    }
    let root = common::root_with_python()?;
    crate::presets::check_policy(&preset)?;
    let out = args.exec.place(args.out.clone().unwrap_or_else(|| {
        let name = if args.tuning {
            format!("{}-tuning", preset.name)
        } else {
            preset.name.clone()
        };
        root.join("runs").join(name)
    }))?;
    // Before anything is printed or written: a cluster that does not answer is refused here.
    let exec = args.exec.executor(&root, args.workers, &[out.as_path()])?;
    let plan = request::eval_plan(&preset, args.tasks.as_deref(), args.embodiments.as_deref())?;
    let planned = request::check_run_size(
        n_methods,
        seeds,
        trials,
        Some(plan.pairs.len() as u64),
        args.yes,
    )?;
    eprintln!("plan: {planned} trials");
    let (seed_base, preset_eval_seed) = if args.tuning {
        (preset.tuning.seed_base, preset.tuning.eval_seed)
    } else {
        (preset.seed_base, preset.eval_seed)
    };
    // Where the report's downstream values (`bench quality --validate`) are looked up.
    let validation_grid = Some(engine::validate::full_grid(&preset)?);
    let req = RunRequest {
        preset,
        methods,
        baselines,
        seeds,
        seed_base,
        eval_seed: args.eval_seed.unwrap_or(preset_eval_seed),
        trials,
        out,
        record,
        stop_early,
        command: std::env::args().collect::<Vec<_>>().join(" "),
        validation_grid,
    };
    let bars = Bars::new();
    let outcome = engine::run(&Context::new(&root, exec.as_ref(), &bars), &req, &plan)?;
    drop(bars);
    common::print_table(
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
