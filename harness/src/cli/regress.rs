//! `bench regress --baseline reports/baselines/smoke.json RUN_DIR [--update] [--alpha 0.05]`:
//! fails (exit ≠ 0) when a method's success rate on a split dropped significantly against the
//! committed baseline; `--update` writes the baseline from RUN_DIR instead.
use crate::errors::BenchError;
use crate::results::reference::{group_counts, Reference, ReferenceSource, REFERENCE_FORMAT};
use crate::results::RunFolder;
use crate::stats::regression::check;
use anyhow::{bail, Context};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The baseline file (read, or written with --update).
    #[arg(long)]
    pub baseline: PathBuf,
    /// The run folder to check (or to make the baseline from).
    pub run_dir: PathBuf,
    /// Write the baseline from RUN_DIR (atomically) instead of checking against it.
    #[arg(long)]
    pub update: bool,
    /// Level of the one-sided test (Holm-adjusted over methods × splits).
    #[arg(long, default_value_t = 0.05)]
    pub alpha: f64,
}

/// The power the gate's minimum detectable drop is stated at.
pub const POWER: f64 = 0.8;

/// What the gate could detect: per gate row, the smallest drop of the true success rate below the
/// baseline's that fails the check with probability 0.8.
pub fn mde_lines(report: &crate::stats::regression::RegressionReport) -> String {
    let mut out = format!(
        "design: minimum detectable drop per gate row (one-sided Fisher exact at alpha/m = {:.4} (Holm, m = {} rows, the worst case), power {POWER}, against the baseline's counts):",
        report.row_level(),
        report.gate.len()
    );
    for (m, split, (x0, n0), n1, d) in report.mde(POWER) {
        let what = match d {
            Some(d) => format!("{:.1} points", 100.0 * d),
            None => "none detectable (the baseline rate is too low for any drop to be significant)"
                .into(),
        };
        out.push_str(&format!(
            "\n  {m}/{split}: baseline {x0}/{n0} ({:.1}%), {n1} new trials: {what}",
            100.0 * x0 as f64 / n0.max(1) as f64
        ));
    }
    out
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.alpha > 0.0 && args.alpha < 1.0) {
        return Err(BenchError::invalid("--alpha", format!("{} not in (0, 1)", args.alpha)).into());
    }
    let run = RunFolder::load(&args.run_dir)
        .with_context(|| format!("reading run {}", args.run_dir.display()))?;
    if run.trials.is_empty() {
        return Err(BenchError::invalid(
            "RUN_DIR",
            format!("{} has no trials", args.run_dir.display()),
        )
        .into());
    }
    if args.update {
        let b = Reference {
            format: REFERENCE_FORMAT,
            command: std::env::args().collect::<Vec<_>>().join(" "),
            git_rev: crate::paths::project_root()
                .map_or_else(|_| "unknown".into(), |r| crate::paths::git_rev(&r)),
            created_unix: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
            source: ReferenceSource {
                run_dir: args.run_dir.display().to_string(),
                preset: run.meta.preset.clone(),
                run_command: run.meta.command.clone(),
                run_git_rev: run.meta.git_rev.clone(),
                seeds: run.meta.seeds.clone(),
                trials: run.meta.trials,
            },
            groups: group_counts(&run.trials),
        };
        b.save(&args.baseline)
            .with_context(|| format!("writing baseline {}", args.baseline.display()))?;
        let gates = b.groups.iter().filter(|g| g.task.is_none()).count();
        println!(
            "wrote {} ({gates} method × split groups, {} per-task groups) from {}",
            args.baseline.display(),
            b.groups.len() - gates,
            args.run_dir.display()
        );
        return Ok(());
    }
    if !args.baseline.is_file() {
        bail!(
            "no baseline at {}; make one from a real run with: bench regress --update --baseline {} RUN_DIR",
            args.baseline.display(),
            args.baseline.display()
        );
    }
    let base = Reference::load(&args.baseline)?;
    let report = check(&base, &run.trials, args.alpha);
    println!(
        "baseline {} (from {} at {}), alpha {}\n",
        args.baseline.display(),
        base.source.run_dir,
        base.git_rev,
        args.alpha
    );
    println!("{}", crate::report::table::regression_markdown(&report));
    println!("{}", mde_lines(&report));
    if report.failed() {
        let bad = report
            .gate
            .iter()
            .filter(|r| r.status != crate::stats::regression::RowStatus::Pass)
            .map(|r| format!("{}/{}", r.method, r.split))
            .collect::<Vec<_>>()
            .join(", ");
        bail!(
            "success rate regressed against {}: {bad}",
            args.baseline.display()
        );
    }
    println!("no significant drop");
    Ok(())
}
