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
    /// Also measure each dataset's downstream value (issue 28): a policy trained on it alone
    /// (the preset's `[train]`, training seed `tuning.seed_base`) and evaluated on its own
    /// tasks and robots (episodes of `tuning.eval_seed`); cached in cache/validate/.
    #[arg(long)]
    pub validate: bool,
    /// Trials per (task, robot) cell of `--validate` (default: the preset's `trials`).
    #[arg(long, value_parser = common::at_least_one::<u64>, requires = "validate")]
    pub validate_trials: Option<u64>,
    /// Measure only these datasets (comma list of names; default: every dataset).
    #[arg(long, value_delimiter = ',', requires = "validate")]
    pub validate_datasets: Option<Vec<String>>,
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
    let trials = args.validate_trials.unwrap_or(preset.trials);
    let grid = engine::validate::full_grid(&preset)?;
    // Without --validate, downstream values already in the cache are shown, nothing is run.
    let measure = |ask| {
        engine::validate::validate(
            &cx,
            &preset,
            &prepared.datasets,
            &prepared.heldout,
            &grid,
            ask,
        )
    };
    let mut validation = measure(engine::validate::Ask {
        trials,
        compute: args.validate,
        only: args.validate_datasets.as_deref(),
    })?;
    let downstream = engine::validate::is_downstream(&preset);
    if downstream && args.validate_datasets.is_some() {
        // q needs every dataset's value: the ones not named now come from the cache.
        let all = measure(engine::validate::Ask {
            trials,
            compute: false,
            only: None,
        })?;
        for (mine, cached) in validation.rows.iter_mut().zip(all.rows) {
            if mine.is_none() {
                *mine = cached;
            }
        }
    }
    if downstream {
        // Refused before any proxy trains.
        engine::validate::require_downstream(&preset, &prepared.datasets, &validation)?;
    }
    let mut table = engine::quality_table(&cx, &preset, &prepared)?;
    engine::validate::apply_variant(&preset, &mut table, &validation)?;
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
    let (q_head, seed_head) = if downstream {
        ("q (downstream)", "paper proxy's q per seed")
    } else {
        ("q (mean)", "q per seed")
    };
    println!(
        "{}",
        markdown_table(
            &[
                "dataset",
                "profile",
                "embodiments",
                "episodes",
                q_head,
                seed_head,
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
    if downstream {
        println!(
            "q = (s + 1) / (n + 2) of each dataset's downstream successes s of n trials (bench quality --validate, from the cache), tiers from that q; the proxies' own q (the paper's, per seed) and their Kendall tau are shown beside it"
        );
    }
    let measured: Vec<&engine::validate::Downstream> = validation.rows.iter().flatten().collect();
    if !measured.is_empty() {
        let rows: Vec<Vec<String>> = measured
            .iter()
            .map(|r| {
                vec![
                    r.dataset.clone(),
                    r.cells
                        .iter()
                        .map(|(t, e)| format!("{t}/{e}"))
                        .collect::<Vec<_>>()
                        .join(" "),
                    format!("{} / {}", r.successes, r.trials),
                    format!("{:.3}", r.success),
                    if r.cached { "cache" } else { "now" }.to_string(),
                ]
            })
            .collect();
        println!(
            "\nDownstream value: success of a policy trained on the dataset alone, on its own cells (training seed {}, eval seed {}: the tuning seeds, disjoint from the reported run's; {} trials per cell)\n{}",
            validation.seed,
            validation.eval_seed,
            validation.trials_per_cell,
            markdown_table(
                &["dataset", "own cells", "successes / trials", "success", "from"],
                &rows
            )
        );
    }
    if args.validate {
        println!(
            "validate: {} of {} datasets measured, {} policies trained, {} trials run ({:.0} s training, {:.0} s trials)",
            measured.len(),
            table.datasets.len(),
            validation.trained,
            validation.ran,
            validation.train_s,
            validation.eval_s
        );
    }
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
