//! `bench regress --baseline reports/baselines/smoke.json RUN_DIR [--update] [--alpha 0.05]`:
//! fails (exit ≠ 0) when a method's success rate on a split dropped significantly against the
//! committed baseline; `--update` writes the baseline from RUN_DIR instead (with every seed's
//! rates, so a baseline run of several training seeds gives the gate its between-run spread).
//! `--false-alarm RUN_DIR` measures the gate's false-alarm rate under honest retraining on a run
//! of many seeds of one design (leave-k-out over all seed combinations; no baseline file).
//! A run made with another preset or other inputs (fingerprint) than the baseline is refused.
use crate::errors::BenchError;
use crate::results::reference::{group_counts, Reference, ReferenceSource, REFERENCE_FORMAT};
use crate::results::RunFolder;
use crate::stats::regression::{check, false_alarm, RowDesign};
use anyhow::{bail, Context};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The baseline file (read, or written with --update).
    #[arg(long, required_unless_present = "false_alarm")]
    pub baseline: Option<PathBuf>,
    /// The run folder to check (or to make the baseline from).
    pub run_dir: PathBuf,
    /// Write the baseline from RUN_DIR (atomically) instead of checking against it.
    #[arg(long)]
    pub update: bool,
    /// Level of the one-sided test (Holm-adjusted over methods × splits).
    #[arg(long, default_value_t = 0.05)]
    pub alpha: f64,
    /// Measure the gate's false-alarm rate under retraining on RUN_DIR (many seeds of one
    /// design): every choice of --baseline-seeds seeds as the baseline and --gate-seeds of the
    /// others as the gate run, checked with the seed-level gate and the old trial-level one.
    #[arg(long, conflicts_with = "update")]
    pub false_alarm: bool,
    /// With --false-alarm: training seeds in each baseline.
    #[arg(long, default_value_t = 3, requires = "false_alarm")]
    pub baseline_seeds: usize,
    /// With --false-alarm: training seeds in each gate run.
    #[arg(long, default_value_t = 1, requires = "false_alarm")]
    pub gate_seeds: usize,
}

/// The power the gate's minimum detectable drop is stated at.
pub const POWER: f64 = 0.8;

/// What the gate could detect: per gate row, the smallest drop of the true success rate below the
/// baseline's that fails the check with probability 0.8.
pub fn mde_lines(report: &crate::stats::regression::RegressionReport) -> String {
    let mut out = format!(
        "design: minimum detectable drop per gate row (one-sided at alpha/m = {:.4} (Holm, m = {} rows, the worst case), power {POWER}):",
        report.row_level(),
        report.gate.len()
    );
    for (m, split, d) in report.mde(POWER) {
        let line = match d {
            RowDesign::Fisher { base: (x0, n0), n1, mde } => {
                let what = match mde {
                    Some(d) => format!("{:.1} points", 100.0 * d),
                    None => "none detectable (the baseline rate is too low for any drop to be significant)"
                        .into(),
                };
                format!(
                    "{m}/{split}: baseline {x0}/{n0} ({:.1}%), {n1} new trials (trial-level Fisher): {what}",
                    100.0 * x0 as f64 / n0.max(1) as f64
                )
            }
            RowDesign::Seeds { n, k, sd, mde } => format!(
                "{m}/{split}: baseline {n} seeds (between-seed SD {:.1} points), {k} gate seed(s) (seed-level t): {}",
                100.0 * sd,
                mde.map_or("none detectable".into(), |d| format!("{:.1} points", 100.0 * d))
            ),
        };
        out.push_str(&format!("\n  {line}"));
    }
    out
}

/// Refuses a run made with another preset or other inputs than the baseline (one line naming
/// both). Fields that are outputs of the code under test (the code hash, the corpus built by it,
/// the β̂ measured on it) are not compared: a code change is what the gate exists to check.
fn same_design(
    base: &crate::results::reference::Reference,
    run: &RunFolder,
    baseline: &std::path::Path,
) -> anyhow::Result<Option<String>> {
    if base.source.preset != run.meta.preset {
        bail!(
            "run {} was made with preset {:?}, the baseline {} with preset {:?}; compare runs of the baseline's preset",
            run.dir.display(),
            run.meta.preset,
            baseline.display(),
            base.source.preset
        );
    }
    const OUTPUTS: [&str; 3] = ["code.sha256", "corpus_fingerprint", "beta"];
    let strip = |f: &crate::results::fingerprint::Fingerprint| {
        let mut f = f.clone();
        f.retain(|k, _| !OUTPUTS.contains(&k.as_str()));
        f
    };
    match (&base.source.fingerprint, &run.meta.fingerprint) {
        (Some(b), Some(r)) => {
            if let Some(d) = crate::results::fingerprint::between(&strip(b), &strip(r)) {
                bail!(
                    "run {} was made with other inputs than the baseline {}: {}",
                    run.dir.display(),
                    baseline.display(),
                    d.between_places("the baseline", "the run")
                );
            }
            Ok(None)
        }
        (None, _) => Ok(Some(
            "note: the baseline records no fingerprint (made before format 2); only its preset name was compared".into(),
        )),
        (Some(_), None) => Ok(Some(
            "note: the run records no fingerprint; only its preset name was compared".into(),
        )),
    }
}

fn false_alarm_run(args: &Args, run: &RunFolder) -> anyhow::Result<()> {
    let fa = false_alarm(
        &run.trials,
        args.baseline_seeds,
        args.gate_seeds,
        args.alpha,
    )
    .map_err(|e| BenchError::invalid("RUN_DIR", format!("{}: {e}", args.run_dir.display())))?;
    let show = |r: &crate::stats::calibration::Rate| {
        let ci = r.wilson95().map_or("—".into(), |i| {
            format!("[{:.1}, {:.1}]", 100.0 * i.lo, 100.0 * i.hi)
        });
        format!(
            "{}/{} = {:.1}% (95% Wilson {ci})",
            r.hits,
            r.n,
            100.0 * r.rate()
        )
    };
    println!(
        "false alarms of bench regress under honest retraining, {} (seeds {:?}): baseline of {} seeds, gate run of {} seed(s), alpha {}, all {} combinations",
        args.run_dir.display(),
        fa.seeds,
        args.baseline_seeds,
        args.gate_seeds,
        args.alpha,
        fa.seed_level.n
    );
    println!(
        "  seed-level gate (t against the baseline's between-seed spread): {}",
        show(&fa.seed_level)
    );
    println!(
        "  old trial-level gate (Fisher on pooled trials): {}",
        show(&fa.fisher)
    );
    println!("  (combinations share seeds, so they are not independent: the Wilson interval is optimistic)");
    Ok(())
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
    if args.false_alarm {
        return false_alarm_run(&args, &run);
    }
    let Some(baseline) = args.baseline.clone() else {
        return Err(BenchError::invalid("--baseline", "required (unless --false-alarm)").into());
    };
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
                fingerprint: run.meta.fingerprint.clone(),
            },
            groups: group_counts(&run.trials),
        };
        b.save(&baseline)
            .with_context(|| format!("writing baseline {}", baseline.display()))?;
        let gates = b.groups.iter().filter(|g| g.task.is_none()).count();
        println!(
            "wrote {} ({gates} method × split groups, {} per-task groups, {} training seed(s)) from {}",
            baseline.display(),
            b.groups.len() - gates,
            run.meta.seeds.len(),
            args.run_dir.display()
        );
        if run.meta.seeds.len() < 2 {
            println!("note: with one training seed the gate has no between-run spread and falls back to the trial-level Fisher test, which ignores retraining noise; a baseline run of several seeds (--seeds 3 or more) lets it hold alpha under retraining");
        }
        return Ok(());
    }
    if !baseline.is_file() {
        bail!(
            "no baseline at {}; make one from a real run with: bench regress --update --baseline {} RUN_DIR",
            baseline.display(),
            baseline.display()
        );
    }
    let base = Reference::load(&baseline)?;
    let note = same_design(&base, &run, &baseline)?;
    let report = check(&base, &run.trials, args.alpha);
    println!(
        "baseline {} (from {} at {}), alpha {}\n",
        baseline.display(),
        base.source.run_dir,
        base.git_rev,
        args.alpha
    );
    if let Some(n) = note {
        println!("{n}\n");
    }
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
            baseline.display()
        );
    }
    println!("no significant drop");
    Ok(())
}
