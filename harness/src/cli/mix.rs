//! `bench mix`: proxy quality scores, tiers and a strategy's weights for a user's own LeRobot
//! v3.0 datasets (any float state and action features), scored on the user's held-out datasets
//! ([`crate::engine::mix`]); prints the Markdown and writes it beside the JSON.
use super::common;
use crate::engine::{self, Context};
use crate::own_data::KeyChoice;
use crate::progress::Bars;
use anyhow::Context as _;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// LeRobot v3.0 dataset folders to weigh (all with the same state and action features).
    #[arg(required = true, value_name = "DATASET_DIR")]
    pub datasets: Vec<PathBuf>,
    /// Held-out dataset folder(s) the proxy is scored on (the behaviour you want; same features).
    #[arg(long, required = true, num_args = 1.., value_name = "DIR")]
    pub heldout: Vec<PathBuf>,
    /// Strategy name (`bench weights` lists them on an unknown name).
    #[arg(long, default_value = "pyramidmix")]
    pub method: String,
    /// JSON output (the Markdown goes beside it, `.md`); default `mix.json` here.
    #[arg(long, default_value = "mix.json")]
    pub out: PathBuf,
    /// State feature key (default: `observation.state`, or the only `observation.*` float one).
    #[arg(long)]
    pub state_key: Option<String>,
    /// Action feature key (default: `action`).
    #[arg(long)]
    pub action_key: Option<String>,
    /// Proxy seeds (default: the preset's); Kendall's τ across them needs 2 or more.
    #[arg(long, value_parser = common::at_least_one::<u64>)]
    pub proxy_seeds: Option<u64>,
    /// Proxy training steps per dataset (default: the preset's).
    #[arg(long, value_parser = common::at_least_one::<u64>)]
    pub proxy_steps: Option<u64>,
    /// Number of tiers K (default: the preset's).
    #[arg(long, value_parser = common::at_least_one::<usize>)]
    pub k: Option<usize>,
    /// β of Eq. (3) (default: the preset's, else the paper's 0.38, said so).
    #[arg(long)]
    pub beta: Option<f64>,
    /// Supplies the proxy (model, steps, seeds) and the strategy's K and η.
    #[arg(long, default_value = "default")]
    pub preset: String,
    #[arg(long, value_parser = common::at_least_one::<usize>)]
    pub workers: Option<usize>,
    #[command(flatten)]
    pub exec: common::ExecArgs,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let mut preset = crate::presets::load(&args.preset)?;
    if let Some(s) = args.proxy_seeds {
        preset.quality.seeds = s;
    }
    if let Some(s) = args.proxy_steps {
        preset.quality.steps = s;
    }
    if let Some(k) = args.k {
        preset.strategy.k = k;
    }
    let req = engine::mix::MixRequest {
        datasets: args.datasets.clone(),
        heldout: args.heldout.clone(),
        method: args.method.clone(),
        preset,
        beta: args.beta,
        keys: KeyChoice {
            state: args.state_key.clone(),
            action: args.action_key.clone(),
        },
    };
    let root = common::root_with_python()?;
    let travel: Vec<&std::path::Path> = args
        .datasets
        .iter()
        .chain(&args.heldout)
        .map(PathBuf::as_path)
        .collect();
    let exec = args.exec.executor(&root, args.workers, &travel)?;
    let t = std::time::Instant::now();
    let bars = Bars::new();
    let cx = Context::new(&root, exec.as_ref(), &bars);
    let outcome = engine::mix::mix(&cx, &req)?;
    drop(bars);
    let json = crate::report::mix::json(&outcome);
    let md = crate::report::mix::markdown(&outcome);
    let md_path = args.out.with_extension("md");
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(&args.out, serde_json::to_string_pretty(&json)? + "\n")
        .with_context(|| format!("writing {}", args.out.display()))?;
    std::fs::write(&md_path, &md).with_context(|| format!("writing {}", md_path.display()))?;
    println!("{md}");
    println!(
        "wrote {} and {}; {} proxy units ({} from cache), {:.0} s proxy time, {:.1} s wall",
        args.out.display(),
        md_path.display(),
        outcome.datasets.len() as u64 * req.preset.quality.seeds,
        outcome.table.cached_units,
        outcome.table.proxy_seconds,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
