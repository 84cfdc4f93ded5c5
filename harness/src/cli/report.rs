//! `bench report RUN_DIR... [--out DIR]`: writes report.md, a self-contained report.html and
//! figures/*.svg for a set of run folders.
use crate::errors::BenchError;
use crate::report;
use crate::results::{RunFolder, TrialKey};
use anyhow::Context;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// One or more run folders (written by `bench run`).
    #[arg(required = true)]
    pub run_dirs: Vec<PathBuf>,
    /// Output folder (default: the first run folder's `report/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let mut runs = Vec::new();
    for d in &args.run_dirs {
        runs.push(RunFolder::load(d).with_context(|| format!("reading run {}", d.display()))?);
    }
    for r in &runs {
        match completeness(r) {
            Completeness::Empty { planned } => anyhow::bail!(BenchError::invalid(
                "RUN_DIR",
                format!(
                    "{} is empty: no trial logged of {planned} planned ({} faults); finish it \
                     with its own command ({}) before reporting",
                    r.dir.display(),
                    r.faults.len(),
                    r.meta.command
                )
            )),
            Completeness::Incomplete { logged, planned } => eprintln!(
                "warning: {} is incomplete: {logged} of {planned} planned trials logged ({} \
                 faults); its report covers those only (rerun its command to finish it)",
                r.dir.display(),
                r.faults.len()
            ),
            Completeness::Complete => {}
        }
    }
    if let Some(note) = eval_seed_note(&report::primary_runs(&runs)) {
        eprintln!("note: {note}");
    }
    if let Some(note) = report::fingerprint_note(&report::primary_runs(&runs)) {
        eprintln!("warning: {note}");
    }
    let out = args.out.unwrap_or_else(|| args.run_dirs[0].join("report"));
    let r = report::build(&runs)?;
    report::write(&r, &out).with_context(|| format!("writing report to {}", out.display()))?;
    println!(
        "wrote {} and {} ({} figures)",
        out.join("report.md").display(),
        out.join("report.html").display(),
        r.figures.len()
    );
    Ok(())
}

/// Runs of different evaluation seeds met different episodes under the same trial keys: their
/// trials are pooled as more episodes of each cell (a trial is its key and its trial seed), and
/// this says so.
pub fn eval_seed_note(runs: &[&RunFolder]) -> Option<String> {
    let seeds: std::collections::BTreeSet<u64> =
        runs.iter().filter_map(|r| r.meta.eval_seed).collect();
    if seeds.len() < 2 {
        return None;
    }
    let list: Vec<String> = seeds.iter().map(u64::to_string).collect();
    let n: usize = runs.iter().map(|r| r.trials.len()).sum();
    Some(format!(
        "the runs have evaluation seeds {}: different episodes, pooled as more episodes of each cell ({n} trials)",
        list.join(", ")
    ))
}

#[derive(Debug, PartialEq)]
enum Completeness {
    Complete,
    Incomplete { logged: u64, planned: u64 },
    Empty { planned: u64 },
}

/// Whether every planned trial of a run is logged with an outcome. The plan is `run.json`'s
/// methods x seeds x tasks x (seen + unseen robots) x trials; a run made with `--stop-early`
/// may stop a cell before its last trial by design, so for it only emptiness counts.
fn completeness(r: &RunFolder) -> Completeness {
    let m = &r.meta;
    let robots: Vec<&String> = m
        .embodiments
        .seen
        .iter()
        .chain(&m.embodiments.unseen)
        .collect();
    let planned =
        (m.methods.len() * m.seeds.len() * m.tasks.len() * robots.len()) as u64 * m.trials;
    if r.trials.is_empty() {
        return Completeness::Empty { planned };
    }
    if m.command.contains("--stop-early") {
        return Completeness::Complete;
    }
    let logged: std::collections::BTreeSet<TrialKey> = r.trials.iter().map(|t| t.key()).collect();
    let mut have = 0u64;
    for method in &m.methods {
        for &seed in &m.seeds {
            for task in &m.tasks {
                for &robot in &robots {
                    for trial in 0..m.trials {
                        let k = TrialKey {
                            method: method.clone(),
                            seed,
                            task: task.clone(),
                            embodiment: robot.clone(),
                            trial,
                        };
                        have += u64::from(logged.contains(&k));
                    }
                }
            }
        }
    }
    if have < planned {
        Completeness::Incomplete {
            logged: have,
            planned,
        }
    } else {
        Completeness::Complete
    }
}
