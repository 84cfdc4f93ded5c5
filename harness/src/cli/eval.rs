//! `bench eval --policy module:factory`: an outside policy on a `bench run`'s trials
//! (`engine::outside`).
use super::common;
use crate::engine::outside::{self, OutsideRequest};
use crate::engine::Context;
use crate::errors::BenchError;
use crate::jobs::OutsidePolicy;
use crate::progress::Bars;
use anyhow::Context as _;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// `module:factory` or `path/to/file.py:factory` returning an object with reset() and
    /// act(obs) (protocol: policies/outside.py).
    #[arg(long)]
    pub policy: String,
    /// Passed to the factory as `checkpoint=PATH`.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Method label of the trials (default outside-<factory>).
    #[arg(long)]
    pub name: Option<String>,
    /// smoke | default | paper, or a preset TOML file: the cells, trials, step limit, recordings.
    #[arg(long, default_value = "default")]
    pub preset: String,
    /// Training-seed label of the trials (a `bench run` has seeds `seed_base..seed_base + seeds`); it does not change the
    /// episodes.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Evaluation seed the episodes derive from (default: the preset's `eval_seed`, 0); every
    /// method of a run with the same evaluation seed meets the same episodes.
    #[arg(long)]
    pub eval_seed: Option<u64>,
    /// Trials per task x embodiment (overrides the preset).
    #[arg(long, value_parser = common::at_least_one::<u64>)]
    pub trials: Option<u64>,
    /// Comma list of tasks, or `all` (default: the preset's, else all).
    #[arg(long)]
    pub tasks: Option<String>,
    /// Comma list of robots (default: the split's, per the preset).
    #[arg(long)]
    pub embodiments: Option<String>,
    /// Control path of the robosuite tasks: native (default) | robosuite.
    #[arg(long)]
    pub controller: Option<crate::sim::ControlPath>,
    #[arg(long, value_parser = common::at_least_one::<usize>)]
    pub workers: Option<usize>,
    #[command(flatten)]
    pub exec: common::ExecArgs,
    /// Run folder (default runs/eval-<name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Rerun recordings of the first N trials per cell, or `all` (default: the preset's).
    #[arg(long)]
    pub record: Option<String>,
    /// Seconds a trial may take per control step: a trial still running after its step limit
    /// (plus the reset) times this ends as the policy's failed trial, or as a fault when the
    /// simulator hung (overrides the preset's `step_budget_s`, default 0.25).
    #[arg(long, value_parser = common::step_budget)]
    pub step_budget: Option<f64>,
    /// Run a very large plan (over a million trials).
    #[arg(long)]
    pub yes: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let mut preset = crate::presets::load(&args.preset)?;
    if let Some(c) = args.controller {
        preset.controller = c;
    }
    let trials = args.trials.unwrap_or(preset.trials);
    crate::engine::request::check_run_size(1, 1, trials, None, args.yes)?;
    let record = match args.record.as_deref() {
        None => preset.record,
        Some("all") => u64::MAX,
        Some(n) => n.parse().map_err(|_| {
            BenchError::invalid("--record", format!("'{n}' is not a number or 'all'"))
        })?,
    };
    let name = args
        .name
        .clone()
        .unwrap_or_else(|| outside::default_name(&args.policy));
    outside::check_name(&name)?;
    let cwd = std::env::current_dir().context("current directory")?;
    let checkpoint = match &args.checkpoint {
        Some(p) => {
            let abs = cwd.join(p);
            if !abs.exists() {
                anyhow::bail!(BenchError::invalid(
                    "--checkpoint",
                    format!("{} does not exist", p.display())
                ));
            }
            Some(abs.to_string_lossy().into_owned())
        }
        None => None,
    };
    // A file spec is made absolute here: workers run elsewhere.
    let spec = match args.policy.rsplit_once(':') {
        Some((file, f)) if file.ends_with(".py") => {
            format!("{}:{f}", cwd.join(file).to_string_lossy())
        }
        _ => args.policy.clone(),
    };
    let policy = OutsidePolicy {
        spec,
        checkpoint,
        search_path: vec![cwd.to_string_lossy().into_owned()],
    };
    let root = common::root_with_python()?;
    outside::check_policy(&policy)?;
    let plan = crate::engine::request::eval_plan(
        &preset,
        args.tasks.as_deref(),
        args.embodiments.as_deref(),
    )?;
    crate::engine::request::check_run_size(1, 1, trials, Some(plan.pairs.len() as u64), args.yes)?;
    let out = args.exec.place(
        args.out
            .clone()
            .unwrap_or_else(|| root.join("runs").join(format!("eval-{name}"))),
    )?;
    let req = OutsideRequest {
        preset: preset.name.clone(),
        policy,
        name: name.clone(),
        seed: args.seed,
        eval_seed: args.eval_seed.unwrap_or(preset.eval_seed),
        trials,
        max_steps: (preset.max_steps > 0).then_some(preset.max_steps),
        step_budget_s: Some(args.step_budget.unwrap_or(preset.step_budget_s)),
        record,
        out: out.clone(),
        command: std::env::args().collect::<Vec<_>>().join(" "),
    };
    let checkpoint = req.policy.checkpoint.as_ref().map(std::path::PathBuf::from);
    let mut travel: Vec<&std::path::Path> = vec![req.out.as_path()];
    travel.extend(checkpoint.as_deref());
    let exec = args.exec.executor(&root, args.workers, &travel)?;
    let bars = Bars::new();
    let rep = outside::evaluate_outside(&Context::new(&root, exec.as_ref(), &bars), &req, &plan)
        .context("evaluation")?;
    drop(bars);
    eprintln!(
        "evaluation: {} new trials of {} planned, {} already logged ({:.0} s, {})",
        rep.ran,
        rep.planned,
        rep.already,
        t0.elapsed().as_secs_f64(),
        exec.describe()
    );
    if let Some(first) = &rep.first_error {
        eprintln!(
            "warning: {} trials ended with an error (counted as failures); first: {first}",
            rep.errors
        );
    }
    common::print_table(
        &rep.trials,
        std::slice::from_ref(&name),
        &plan.tasks,
        &Default::default(),
        None,
    );
    println!("results in {}", out.display());
    crate::engine::fault_summary(&rep.trials)?;
    all_errored(&rep.trials)
}

/// An evaluation whose every trial ended with an error measured nothing: an error of the run.
pub fn all_errored(trials: &[crate::results::TrialRecord]) -> anyhow::Result<()> {
    let errored = trials.iter().filter(|t| t.error.is_some()).count();
    if errored > 0 && errored == trials.len() {
        let first = trials.iter().find_map(|t| t.error.as_deref()).unwrap_or("");
        anyhow::bail!(
            "every trial ({errored}) ended with an error, nothing was measured; first: {first}"
        );
    }
    Ok(())
}
