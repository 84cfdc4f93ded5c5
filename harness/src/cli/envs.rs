//! `bench envs list|check`: the (suite, task, robot) pairs and their scripted experts.
use super::common::{self, markdown_table};
use crate::engine::{expert_check, CheckRow, Context};
use crate::progress::Bars;
use crate::sim::ControlPath;
use crate::workers::{Pool, PoolOptions};
use anyhow::Context as _;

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
        /// Only this split.
        #[arg(long, value_parser = ["seen", "unseen"])]
        split: Option<String>,
    },
    /// Runs seeded episodes of every pair with its scripted expert, in worker processes.
    Check {
        /// Episodes per pair.
        #[arg(long, default_value_t = 1, value_parser = common::at_least_one::<u64>)]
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
        #[arg(long, value_parser = common::at_least_one::<usize>)]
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
            let workers = common::workers(workers);
            let root = common::root_with_python()?;
            let pairs = crate::sim::filter_pairs(
                crate::sim::registry_pairs(None)?,
                suite.as_deref(),
                tasks.as_deref(),
                robots.as_deref(),
            )?;
            let pool = Pool::new(PoolOptions::new(root.clone(), workers)?)?;
            let bars = Bars::new();
            let cx = Context::new(&root, &pool, &bars);
            let rows =
                expert_check(&cx, &pairs, episodes, seed, controller).context("envs check")?;
            drop(bars);
            print_check(&rows, json)
        }
    }
}

fn list(json: bool, split: Option<&str>) -> anyhow::Result<()> {
    common::root_with_python()?;
    let pairs = crate::sim::registry_pairs(split)?;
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
                p.split.to_string(),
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
                r.split.to_string(),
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
