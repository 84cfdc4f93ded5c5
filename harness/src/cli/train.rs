//! `bench train`: one policy under one mixture strategy, on the preset's corpus.
use super::common;
use crate::engine;
use crate::errors::BenchError;
use crate::workers::{Pool, PoolOptions};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long)]
    pub method: String,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value = "default")]
    pub preset: String,
    /// Training steps (overrides the preset).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Output folder (default runs/<preset>/policies/<method>-seed<S>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub workers: Option<usize>,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let methods = super::run::parse_methods(&args.method)?;
    if methods.len() != 1 {
        anyhow::bail!(BenchError::invalid(
            "--method",
            "bench train takes one method"
        ));
    }
    let mut preset = crate::presets::load(&args.preset)?;
    if let Some(s) = args.steps {
        if s == 0 {
            anyhow::bail!(BenchError::invalid("--steps", "must be at least 1"));
        }
        preset.train.steps = s;
    }
    let workers = common::workers(args.workers)?;
    let root = common::root_with_python()?;
    let pool = Pool::new(PoolOptions::new(root.clone(), workers)?)?;
    let prepared = engine::prepare_corpus(&pool, &root, &preset)?;
    let (table, rows) = engine::quality_table(&pool, &root, &preset, &prepared)?;
    let (beta, beta_src) = engine::beta_for(&root, &preset);
    let strategy = engine::strategy_config(&preset, beta);
    let vocab: Vec<String> = engine::task_texts()?.into_values().collect();
    let paths: Vec<String> = table.datasets.iter().map(|d| d.path.clone()).collect();
    let out = args.out.clone().unwrap_or_else(|| {
        root.join("runs")
            .join(&preset.name)
            .join("policies")
            .join(format!("{}-seed{}", methods[0], args.seed))
    });
    let job = engine::train_job(
        &preset,
        &methods[0],
        args.seed,
        &strategy,
        &rows,
        &paths,
        &vocab,
        &out,
    );
    let pb = common::bar(1, "training");
    let outs = engine::train_all(&pool, vec![job], |_, _| pb.inc(1))?;
    pb.finish_and_clear();
    let o = &outs[0];
    if args.json {
        println!("{}", serde_json::to_string_pretty(o)?);
        return Ok(());
    }
    println!(
        "{} seed {}: {} steps (resumed from {}), {:.0} steps/s, {} online updates",
        o.method, o.seed, o.steps, o.resumed_from, o.steps_per_s, o.updates
    );
    println!(
        "beta-hat {beta:.3} ({beta_src}); alpha {:?}; mu {:?}",
        o.alpha, o.mu
    );
    let fmt = |w: &[f64]| {
        w.iter()
            .map(|x| format!("{x:.3}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    println!(
        "tier weights: start {} -> end {}",
        fmt(&o.initial_tier_weights),
        fmt(&o.final_tier_weights)
    );
    println!(
        "final training loss {:.4}; held-out loss {}",
        o.final_loss,
        o.heldout_loss
            .map(|h| format!("{h:.4}"))
            .unwrap_or_else(|| "n/a (heldout_fraction = 0)".into())
    );
    println!("policy: {}\nweights: {}", o.policy_path, o.weights_csv);
    Ok(())
}
