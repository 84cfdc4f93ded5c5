//! `bench quality`: proxy quality scores, tiers and per-tier embodiment diversity.
use super::common::{self, markdown_table};
use crate::engine::{self, Context};
use crate::progress::Bars;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long, default_value = "default")]
    pub preset: String,
    /// Proxy seeds (overrides the preset); Kendall's τ is reported across them.
    #[arg(long, value_parser = common::at_least_one::<u64>)]
    pub seeds: Option<u64>,
    /// Number of tiers K (2, 3, 5, ...).
    #[arg(long, value_parser = common::at_least_one::<usize>)]
    pub k: Option<usize>,
    #[arg(long, value_parser = common::at_least_one::<usize>)]
    pub workers: Option<usize>,
    #[command(flatten)]
    pub exec: common::ExecArgs,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let mut preset = crate::presets::load(&args.preset)?;
    if let Some(s) = args.seeds {
        preset.quality.seeds = s;
    }
    if let Some(k) = args.k {
        preset.strategy.k = k;
    }
    let root = common::root_with_python()?;
    let exec = args.exec.executor(&root, args.workers, &[])?;
    let t = std::time::Instant::now();
    let bars = Bars::new();
    let cx = Context::new(&root, exec.as_ref(), &bars);
    let prepared = engine::prepare_corpus(&cx, &preset)?;
    let table = engine::quality_table(&cx, &preset, &prepared)?;
    drop(bars);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&table)?);
        return Ok(());
    }
    let scored: Vec<(&crate::corpus::Dataset, &crate::corpus::Scores)> = table
        .datasets
        .iter()
        .filter_map(|d| Some((d, d.scores.as_ref()?)))
        .collect();
    let mut order: Vec<usize> = (0..scored.len()).collect();
    order.sort_by(|&a, &b| scored[b].1.q.total_cmp(&scored[a].1.q));
    let rows: Vec<Vec<String>> = order
        .iter()
        .map(|&i| {
            let (d, sc) = scored[i];
            vec![
                d.name.clone(),
                d.profile.clone(),
                d.embodiments.join(","),
                d.episodes.to_string(),
                format!("{:.3}", sc.q),
                sc.q_per_seed
                    .iter()
                    .map(|q| format!("{q:.3}"))
                    .collect::<Vec<_>>()
                    .join(" "),
                sc.tier.to_string(),
            ]
        })
        .collect();
    println!(
        "{}",
        markdown_table(
            &[
                "dataset",
                "profile",
                "embodiments",
                "episodes",
                "q (mean)",
                "q per seed",
                "tier"
            ],
            &rows
        )
    );
    let div: Vec<String> = table
        .tier_diversity
        .iter()
        .enumerate()
        .map(|(t, d)| format!("D_{} = {d}", t + 1))
        .collect();
    println!(
        "tiers: K = {}; per-tier embodiment diversity {}",
        table.k,
        div.join(", ")
    );
    match table.kendall_tau {
        Some(tau) => println!(
            "Kendall tau of the rankings across {} proxy seeds: {tau:.3} (the paper reports 0.91)",
            preset.quality.seeds
        ),
        None => println!("Kendall tau: needs at least 2 proxy seeds"),
    }
    println!("proxy variant: {}", table.variant);
    println!(
        "\n{}",
        crate::report::validity::section(&table.rows())
            .md
            .trim_end()
    );
    println!(
        "{} units ({} from cache), {:.0} s proxy time, {:.0} s wall",
        table.datasets.len() as u64 * preset.quality.seeds,
        table.cached_units,
        table.proxy_seconds,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
