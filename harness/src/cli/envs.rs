//! `bench envs list|check`: the (suite, task, robot) pairs and their scripted experts.
use super::common::{self, markdown_table};
use crate::jobs::{ControllerSpec, EpisodeJob};
use crate::seed;
use crate::sim::{ControlPath, EnvSpec, EpisodeOutcome, PairInfo};
use crate::workers::{Pool, PoolOptions};
use anyhow::Context;
use serde::Serialize;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: EnvsCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum EnvsCommand {
    /// The known tasks x embodiments, with their seen/unseen split.
    List {
        #[arg(long)]
        json: bool,
        /// Only this split (seen | unseen).
        #[arg(long)]
        split: Option<String>,
    },
    /// Runs seeded episodes of every pair with its scripted expert, in worker processes.
    Check {
        /// Episodes per pair.
        #[arg(long, default_value_t = 1)]
        episodes: u64,
        /// Comma list of suites (robosuite, metaworld).
        #[arg(long)]
        suite: Option<String>,
        /// Comma list of tasks.
        #[arg(long)]
        tasks: Option<String>,
        /// Comma list of robots.
        #[arg(long)]
        robots: Option<String>,
        #[arg(long)]
        workers: Option<usize>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Control path of the robosuite tasks: native (Rust control step) | robosuite.
        #[arg(long, default_value = "native")]
        controller: ControlPath,
        #[arg(long)]
        json: bool,
    },
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        EnvsCommand::List { json, split } => list(json, split.as_deref()),
        EnvsCommand::Check {
            episodes,
            suite,
            tasks,
            robots,
            workers,
            seed,
            controller,
            json,
        } => {
            let workers = common::workers(workers)?;
            if episodes == 0 {
                anyhow::bail!(crate::errors::BenchError::invalid(
                    "--episodes",
                    "must be at least 1"
                ));
            }
            let root = common::root_with_python()?;
            let pairs = common::filter_pairs(
                common::registry_pairs(None)?,
                suite.as_deref(),
                tasks.as_deref(),
                robots.as_deref(),
            )?;
            let rows = check(root, &pairs, episodes, workers, seed, controller)?;
            print_check(&rows, json)
        }
    }
}

fn list(json: bool, split: Option<&str>) -> anyhow::Result<()> {
    if let Some(s) = split {
        if s != "seen" && s != "unseen" {
            anyhow::bail!(crate::errors::BenchError::invalid(
                "--split",
                format!("'{s}' is neither seen nor unseen")
            ));
        }
    }
    common::root_with_python()?;
    let pairs = common::registry_pairs(split)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&pairs)?);
        return Ok(());
    }
    let rows: Vec<Vec<String>> = pairs
        .iter()
        .map(|p| {
            vec![
                p.suite.clone(),
                p.task.clone(),
                p.robot.clone(),
                p.split.clone(),
            ]
        })
        .collect();
    println!(
        "{}",
        markdown_table(&["suite", "task", "robot", "split"], &rows)
    );
    println!("{} pairs", pairs.len());
    Ok(())
}

/// Per-pair result of a check.
#[derive(Debug, Clone, Serialize)]
pub struct CheckRow {
    pub suite: String,
    pub task: String,
    pub robot: String,
    pub split: String,
    pub episodes: u64,
    pub successes: u64,
    pub errors: u64,
    pub mean_steps_success: Option<f64>,
    pub steps_per_s: f64,
    pub first_error: Option<String>,
}

/// Runs `episodes` expert episodes of every pair across worker processes.
pub fn check(
    root: std::path::PathBuf,
    pairs: &[PairInfo],
    episodes: u64,
    workers: usize,
    run_seed: u64,
    control: ControlPath,
) -> anyhow::Result<Vec<CheckRow>> {
    let mut units = Vec::new();
    for p in pairs {
        for e in 0..episodes {
            units.push(EpisodeJob {
                env: EnvSpec::new(&p.suite, &p.task, &p.robot).with_control(control),
                seed: seed::derive(&[
                    "envs-check".into(),
                    run_seed.into(),
                    p.suite.as_str().into(),
                    p.task.as_str().into(),
                    p.robot.as_str().into(),
                    e.into(),
                ]),
                controller: ControllerSpec::Expert {
                    params: serde_json::Value::Null,
                },
                max_steps: None,
                record: None,
            });
        }
    }
    let n = units.len();
    let pool = Pool::new(PoolOptions::new(root, workers)?)?;
    let pb = common::bar(n as u64, "episodes");
    let mut outcomes: Vec<Option<Result<EpisodeOutcome, String>>> = vec![None; n];
    pool.run(units, |i, r| {
        outcomes[i] = Some(r);
        pb.inc(1);
    })
    .context("envs check")?;
    pb.finish_and_clear();
    let mut rows = Vec::new();
    for (pi, p) in pairs.iter().enumerate() {
        let mut row = CheckRow {
            suite: p.suite.clone(),
            task: p.task.clone(),
            robot: p.robot.clone(),
            split: p.split.clone(),
            episodes,
            successes: 0,
            errors: 0,
            mean_steps_success: None,
            steps_per_s: 0.0,
            first_error: None,
        };
        let (mut steps, mut wall, mut succ_steps) = (0u64, 0.0f64, Vec::new());
        for e in 0..episodes as usize {
            match &outcomes[pi * episodes as usize + e] {
                Some(Ok(o)) => {
                    steps += o.steps;
                    wall += o.wall_s;
                    if o.success {
                        row.successes += 1;
                        succ_steps.push(o.steps as f64);
                    }
                    if let Some(err) = &o.error {
                        row.errors += 1;
                        row.first_error.get_or_insert(err.clone());
                    }
                }
                Some(Err(err)) => {
                    row.errors += 1;
                    row.first_error.get_or_insert(err.clone());
                }
                None => {}
            }
        }
        if !succ_steps.is_empty() {
            row.mean_steps_success = Some(succ_steps.iter().sum::<f64>() / succ_steps.len() as f64);
        }
        row.steps_per_s = if wall > 0.0 { steps as f64 / wall } else { 0.0 };
        rows.push(row);
    }
    Ok(rows)
}

fn print_check(rows: &[CheckRow], json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(rows)?);
        return Ok(());
    }
    let table: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                r.suite.clone(),
                r.task.clone(),
                r.robot.clone(),
                r.split.clone(),
                format!(
                    "{:.0}% ({}/{})",
                    100.0 * r.successes as f64 / r.episodes as f64,
                    r.successes,
                    r.episodes
                ),
                r.mean_steps_success
                    .map(|s| format!("{s:.0}"))
                    .unwrap_or_else(|| "-".into()),
                format!("{:.0}", r.steps_per_s),
                r.first_error.clone().unwrap_or_default(),
            ]
        })
        .collect();
    println!(
        "{}",
        markdown_table(
            &[
                "suite",
                "task",
                "robot",
                "split",
                "success",
                "steps (succ.)",
                "steps/s",
                "error"
            ],
            &table
        )
    );
    let (s, e): (u64, u64) = rows
        .iter()
        .fold((0, 0), |a, r| (a.0 + r.successes, a.1 + r.episodes));
    println!("{s}/{e} expert episodes succeeded");
    Ok(())
}
