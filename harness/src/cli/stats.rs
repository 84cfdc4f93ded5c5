//! `bench stats aa`: the A/A false-positive rates at level α of the seed-level marks (Table 1's
//! verdict) and of the old pooled-trial paired test, on synthetic run data (default) or on a real
//! run folder's seeds of one method split in two (`--run DIR`). The logic is
//! [`crate::stats::calibration`]; this file parses and prints.
use crate::errors::BenchError;
use crate::results::RunFolder;
use crate::stats::calibration::{self, AaResult, Rate, SplitSeeds, Synthetic};
use anyhow::Context;
use std::path::PathBuf;

#[derive(Debug, clap::Subcommand)]
pub enum StatsCommand {
    /// A/A calibration: how often two samples of one recipe are marked different.
    Aa(AaArgs),
}

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: StatsCommand,
}

#[derive(Debug, clap::Args)]
pub struct AaArgs {
    /// A real run folder: split its seeds of --method into two random groups (A and B).
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// With --run: the method whose seeds are split.
    #[arg(long, default_value = "uniform", requires = "run")]
    pub method: String,
    /// With --run: seeds per group (default: half the method's seeds).
    #[arg(long, requires = "run")]
    pub group: Option<usize>,
    /// Synthetic: training seeds per method.
    #[arg(long, default_value_t = 5, conflicts_with = "run")]
    pub seeds: usize,
    /// Synthetic: trials per seed and cell.
    #[arg(long, default_value_t = 50, conflicts_with = "run")]
    pub trials: u64,
    /// Synthetic: SD of a training run's success probability (between-run spread).
    #[arg(long, default_value_t = 0.1, conflicts_with = "run")]
    pub between_sd: f64,
    /// Synthetic: mean success probability.
    #[arg(long, default_value_t = 0.5, conflicts_with = "run")]
    pub p: f64,
    /// Synthetic: independent cells per repetition (Table 1: 12).
    #[arg(long, default_value_t = 12, conflicts_with = "run")]
    pub cells: usize,
    /// Repetitions (synthetic: of all cells; --run: of the random split).
    #[arg(long, default_value_t = 500)]
    pub reps: usize,
    /// RNG seed (same seed, same numbers).
    #[arg(long, default_value_t = 2026)]
    pub seed: u64,
    /// Level of both tests.
    #[arg(long, default_value_t = 0.05)]
    pub alpha: f64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        StatsCommand::Aa(a) => aa(a),
    }
}

fn show(r: &Rate) -> String {
    let ci = r.wilson95().map_or("—".into(), |i| {
        format!("[{:.1}, {:.1}]", 100.0 * i.lo, 100.0 * i.hi)
    });
    format!(
        "{}/{} = {:.1}% (95% Wilson {ci})",
        r.hits,
        r.n,
        100.0 * r.rate()
    )
}

fn print(r: &AaResult, alpha: f64) {
    println!(
        "  seed-level marks (Welch over per-seed rates, the verdict): {}{}",
        show(&r.seed_level),
        if r.seed_level_na > 0 {
            format!("; {} comparisons n/a (not tested)", r.seed_level_na)
        } else {
            String::new()
        }
    );
    println!(
        "  pooled-trial exact paired test (these trained policies): {}",
        show(&r.pooled)
    );
    println!("  nominal: {:.1}%", 100.0 * alpha);
}

fn aa(a: AaArgs) -> anyhow::Result<()> {
    if !(a.alpha > 0.0 && a.alpha < 1.0) {
        return Err(BenchError::invalid("--alpha", format!("{} not in (0, 1)", a.alpha)).into());
    }
    if a.reps == 0 {
        return Err(BenchError::invalid("--reps", "must be at least 1").into());
    }
    if let Some(dir) = &a.run {
        let run = RunFolder::load(dir).with_context(|| format!("reading run {}", dir.display()))?;
        let seeds: std::collections::BTreeSet<u64> = run
            .trials
            .iter()
            .filter(|t| t.method == a.method)
            .map(|t| t.seed)
            .collect();
        let cfg = SplitSeeds {
            method: a.method.clone(),
            group: a.group.unwrap_or(seeds.len() / 2),
            reps: a.reps,
            seed: a.seed,
            alpha: a.alpha,
        };
        let r = calibration::split_seeds(&run.trials, &cfg)
            .map_err(|e| BenchError::invalid("--run", format!("{}: {e}", dir.display())))?;
        println!(
            "A/A on {}: {} seeds of {} split into two random groups of {} ({} draws, {} distinct splits), every task × split cell and split average tested, alpha {}",
            dir.display(),
            seeds.len(),
            a.method,
            cfg.group,
            a.reps,
            r.distinct_splits,
            a.alpha
        );
        print(&r, a.alpha);
        println!("  (draws that reuse a split repeat its tests, and cells of one split share seeds: the Wilson interval is optimistic)");
        return Ok(());
    }
    if a.seeds == 0 || a.trials == 0 || a.cells == 0 {
        return Err(
            BenchError::invalid("--seeds/--trials/--cells", "each must be at least 1").into(),
        );
    }
    if !(0.0..=1.0).contains(&a.p) || a.between_sd.is_nan() || a.between_sd < 0.0 {
        return Err(BenchError::invalid(
            "--p/--between-sd",
            format!(
                "p {} must be in [0, 1], between-sd {} at least 0",
                a.p, a.between_sd
            ),
        )
        .into());
    }
    let cfg = Synthetic {
        p: a.p,
        between_sd: a.between_sd,
        seeds: a.seeds,
        trials: a.trials,
        cells: a.cells,
        reps: a.reps,
        seed: a.seed,
        alpha: a.alpha,
    };
    let r = calibration::synthetic(&cfg);
    println!(
        "A/A on synthetic run data: p = {}, between-run SD {}, {} seeds per method, {} trials per seed, {} cells x {} repetitions, RNG seed {}, alpha {}",
        a.p, a.between_sd, a.seeds, a.trials, a.cells, a.reps, a.seed, a.alpha
    );
    print(&r, a.alpha);
    Ok(())
}
