//! `bench weights`: a strategy's initial weights for given qualities.
//!
//! Input level: `--level dataset` treats each `--quality` entry as one dataset (tiered by
//! percentiles inside the strategy); `--level tier` treats each entry as one tier (K = the number
//! of entries, ranked best first by q). `--level auto` (default) is `dataset` when `--sizes` or
//! `--diversity` is given and `tier` otherwise. `--diversity` gives D per entry: per tier it is
//! D_k; per dataset it is that dataset's number of embodiments (datasets never share one, so
//! D_k = the sum over the tier's members; without `--diversity` each dataset has 1).
use crate::errors::BenchError;
use crate::mixture::{
    registry, Dataset, Mixture, MixtureInput, SplitRule, StrategyConfig, TrainingSignal,
};
use anyhow::{Context, Result};
use clap::ValueEnum;
use std::collections::BTreeMap;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Level {
    Auto,
    Tier,
    Dataset,
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Strategy name (see the error for an unknown name for the list).
    #[arg(long)]
    pub method: String,
    /// Qualities q (> 0), comma-separated, per tier or per dataset (see --level).
    #[arg(long)]
    pub quality: String,
    /// Trajectory counts per entry, comma-separated.
    #[arg(long)]
    pub sizes: Option<String>,
    /// Embodiment diversity D per entry (integers), comma-separated.
    #[arg(long, conflicts_with = "embodiments")]
    pub diversity: Option<String>,
    /// The embodiments per dataset by name, comma-separated entries of '+'-joined robots
    /// (`Panda,Panda+Sawyer`): D_k then counts distinct names per tier, as training does
    /// (datasets may share a robot). Implies --level dataset.
    #[arg(long)]
    pub embodiments: Option<String>,
    /// Names per entry (default t1.. per tier, d1.. per dataset).
    #[arg(long)]
    pub names: Option<String>,
    #[arg(long, value_enum, default_value = "auto")]
    pub level: Level,
    #[arg(long, default_value_t = crate::theory::check::PAPER_BETA)]
    pub beta: f64,
    #[arg(long, default_value_t = 2.0)]
    pub temperature: f64,
    #[arg(long, conflicts_with = "coverage")]
    pub min_coverage: Option<f64>,
    /// Derive D_min by a rule instead of --min-coverage: "equal-tiers" (the coverage of
    /// equal tier weights, mean_k D_k; the default and paper presets' rule).
    #[arg(long)]
    pub coverage: Option<String>,
    /// Number of tiers K (per-tier input: must equal the number of entries).
    #[arg(long)]
    pub k: Option<usize>,
    #[arg(long, default_value_t = 0.1)]
    pub eta: f64,
    /// Tier-to-dataset split: uniform or size-proportional.
    #[arg(long, default_value = "uniform")]
    pub split: String,
    /// exact-optimum: largest number of epochs any dataset may be drawn.
    #[arg(long)]
    pub max_epochs: Option<f64>,
    /// exact-optimum: trajectories drawn over training (default: the corpus size).
    #[arg(long)]
    pub draws: Option<u64>,
    /// pyramidmix-anchored: the tier weights stay within this factor c of the initialisation.
    #[arg(long, default_value_t = crate::mixture::ANCHOR_FACTOR_DEFAULT)]
    pub anchor_factor: f64,
    /// octo-size-weighted: name=weight,... (others 1.0).
    #[arg(long)]
    pub hand_weights: Option<String>,
    /// Start from these tier weights (K values summing to 1, Tier 1 first; e.g. the
    /// `tier_weights` of an earlier call) instead of the strategy's initial ones.
    #[arg(long)]
    pub tier_weights: Option<String>,
    /// Apply one online update (Eq. 7 for pyramidmix and its ablations) with these per-tier
    /// gradient alignments G_k (cosines, Tier 1 first); a static strategy leaves the weights.
    #[arg(long)]
    pub alignment: Option<String>,
    /// Each dataset's tasks, comma separated, a dataset's several tasks joined by `+`
    /// (`pick_place,stack,pick_place+drawer`); the task-matched schedules need them.
    #[arg(long)]
    pub tasks: Option<String>,
    #[arg(long)]
    pub json: bool,
}

/// Parses a comma-separated list, naming the argument and item on failure.
pub fn parse_list<T: std::str::FromStr>(arg: &str, s: &str) -> Result<Vec<T>, BenchError> {
    s.split(',')
        .enumerate()
        .map(|(i, x)| {
            x.trim().parse::<T>().map_err(|_| {
                BenchError::invalid(
                    arg,
                    format!("item {} '{}' is not a valid number", i + 1, x.trim()),
                )
            })
        })
        .collect()
}

fn check_len(arg: &str, got: usize, want: usize) -> Result<(), BenchError> {
    if got != want {
        return Err(BenchError::invalid(
            arg,
            format!("{got} entries but --quality has {want}"),
        ));
    }
    Ok(())
}

/// Builds the strategy input and config from the arguments.
pub fn build_input(args: &Args) -> Result<(MixtureInput, StrategyConfig, bool), BenchError> {
    let q: Vec<f64> = parse_list("--quality", &args.quality)?;
    crate::theory::closed_form::check_quality("--quality", &q)?;
    let n = q.len();
    let sizes: Vec<u64> = match &args.sizes {
        Some(s) => parse_list("--sizes", s)?,
        None => vec![0; n],
    };
    check_len("--sizes", sizes.len(), n)?;
    let div: Option<Vec<usize>> = args
        .diversity
        .as_deref()
        .map(|s| parse_list("--diversity", s))
        .transpose()?;
    if let Some(d) = &div {
        check_len("--diversity", d.len(), n)?;
    }
    let robots: Option<Vec<Vec<String>>> = args.embodiments.as_deref().map(|s| {
        s.split(',')
            .map(|e| {
                e.split('+')
                    .map(|r| r.trim().to_string())
                    .filter(|r| !r.is_empty())
                    .collect()
            })
            .collect()
    });
    if let Some(r) = &robots {
        check_len("--embodiments", r.len(), n)?;
        if let Some(i) = r.iter().position(Vec::is_empty) {
            return Err(BenchError::invalid(
                "--embodiments",
                format!("entry {} names no robot", i + 1),
            ));
        }
    }
    let per_tier = match args.level {
        Level::Tier => true,
        Level::Dataset => false,
        Level::Auto => args.sizes.is_none() && args.diversity.is_none() && robots.is_none(),
    };
    let names: Vec<String> = match &args.names {
        Some(s) => s.split(',').map(|x| x.trim().to_string()).collect(),
        None => (1..=n)
            .map(|i| format!("{}{i}", if per_tier { "t" } else { "d" }))
            .collect(),
    };
    check_len("--names", names.len(), n)?;
    let mut cfg = StrategyConfig {
        beta: args.beta,
        temperature: args.temperature,
        eta: args.eta,
        min_coverage: args.min_coverage,
        coverage_rule: args
            .coverage
            .as_deref()
            .map(str::parse::<crate::mixture::CoverageRule>)
            .transpose()?,
        max_epochs: args.max_epochs,
        split: args.split.parse::<SplitRule>()?,
        anchor_factor: args.anchor_factor,
        ..StrategyConfig::default()
    };
    if let Some(h) = &args.hand_weights {
        let mut m = BTreeMap::new();
        for item in h.split(',') {
            let (k, v) = item.split_once('=').ok_or_else(|| {
                BenchError::invalid("--hand-weights", format!("'{item}' is not name=weight"))
            })?;
            let v: f64 = v.trim().parse().map_err(|_| {
                BenchError::invalid(
                    "--hand-weights",
                    format!("'{item}': weight is not a number"),
                )
            })?;
            m.insert(k.trim().to_string(), v);
        }
        cfg.hand_weights = m;
    }
    // Tier ranks for per-tier input: 1 = highest q (stable for ties).
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| q[b].total_cmp(&q[a]));
    let mut rank = vec![0; n];
    for (r, &i) in order.iter().enumerate() {
        rank[i] = r + 1;
    }
    if per_tier {
        if let Some(k) = args.k {
            if k != n {
                return Err(BenchError::invalid(
                    "--k",
                    format!("K = {k} but --quality lists {n} tiers (K mismatch)"),
                ));
            }
        }
        cfg.k = n;
    } else if let Some(k) = args.k {
        cfg.k = k;
    }
    let datasets = (0..n)
        .map(|i| {
            let d = div.as_ref().map(|d| d[i]).unwrap_or(1);
            Dataset {
                name: names[i].clone(),
                quality: q[i],
                size: sizes[i],
                embodiments: match &robots {
                    Some(r) => r[i].clone(),
                    None => (1..=d).map(|j| format!("{}-e{j}", names[i])).collect(),
                },
                tier: per_tier.then_some(rank[i]),
            }
        })
        .collect();
    let tasks: Vec<Vec<String>> = match &args.tasks {
        Some(t) => t
            .split(',')
            .map(|d| d.split('+').map(|x| x.trim().to_string()).collect())
            .collect(),
        None => Vec::new(),
    };
    if args.tasks.is_some() {
        check_len("--tasks", tasks.len(), n)?;
    }
    Ok((
        MixtureInput {
            datasets,
            draws: args.draws,
            tasks,
        },
        cfg,
        per_tier,
    ))
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.6}")).unwrap_or_else(|| "n/a".into())
}

/// `--tier-weights`: K finite non-negative values summing to 1 (within 1e-9).
fn parse_tier_weights(s: &str, k: usize) -> Result<Vec<f64>, BenchError> {
    let w: Vec<f64> = parse_list("--tier-weights", s)?;
    if w.len() != k {
        return Err(BenchError::invalid(
            "--tier-weights",
            format!("{} values for K = {k} tiers", w.len()),
        ));
    }
    if let Some((i, v)) = w
        .iter()
        .enumerate()
        .find(|(_, v)| !v.is_finite() || **v < 0.0)
    {
        return Err(BenchError::invalid(
            "--tier-weights",
            format!("w_{} = {v}; weights must be finite and >= 0", i + 1),
        ));
    }
    let sum: f64 = w.iter().sum();
    if (sum - 1.0).abs() > 1e-9 {
        return Err(BenchError::invalid(
            "--tier-weights",
            format!("the weights sum to {sum}, not 1"),
        ));
    }
    Ok(w)
}

pub fn run(args: Args) -> Result<()> {
    let (input, cfg, per_tier) = build_input(&args)?;
    let mut strategy = registry::build(&args.method, &cfg)?;
    let mut mix: Mixture = strategy
        .initial_weights(&input)
        .with_context(|| format!("strategy {}", args.method))?;
    let interval = strategy.update_interval(500_000);
    if let Some(tw) = &args.tier_weights {
        mix = mix.with_tier_weights(parse_tier_weights(tw, mix.tiering.k)?);
    }
    let mut updated = false;
    if let Some(g) = &args.alignment {
        let g: Vec<f64> = parse_list("--alignment", g)?;
        let signal = TrainingSignal {
            tier_alignment: Some(g),
            ..TrainingSignal::default()
        };
        mix = strategy
            .update(&mix, &signal)
            .with_context(|| format!("strategy {} update", args.method))?;
        updated = interval.is_some();
    }
    if args.json {
        let v = serde_json::json!({
            "method": args.method,
            "level": if per_tier { "tier" } else { "dataset" },
            "k": mix.tiering.k,
            "alpha": mix.alpha,
            "mu": mix.mu,
            "weights": mix.dataset_weights,
            "tier_of": mix.tiering.tier_of,
            "tier_weights": mix.tier_weights,
            "tier_quality": mix.tiering.quality,
            "tier_diversity": mix.tiering.diversity,
            "update_interval_per_500k_steps": interval,
            "updated": updated,
        });
        let mut v = v;
        if interval.is_some() {
            v["alignment_target"] = serde_json::json!(strategy.alignment_target());
        }
        if let Some(a) = &mix.anchor {
            let (lo, hi) = crate::theory::online::anchor_bounds(a, cfg.anchor_factor);
            v["anchor_bounds"] = serde_json::json!({"low": lo, "high": hi});
        }
        println!("{v}");
        return Ok(());
    }
    println!(
        "method {}  K = {}  alpha = {}  mu = {}  update every {} of 500k steps",
        args.method,
        mix.tiering.k,
        fmt_opt(mix.alpha),
        fmt_opt(mix.mu),
        interval
            .map(|i| i.to_string())
            .unwrap_or_else(|| "never (static)".into())
    );
    if interval.is_some() {
        println!(
            "online update: G_k = {}",
            match strategy.alignment_target() {
                crate::mixture::AlignmentTarget::Mixture => "cos(g_k, sum_j w_j g_j) (Eq. 7)",
                crate::mixture::AlignmentTarget::HeldOut =>
                    "cos(g_k, g_val), g_val the clean held-out split's gradient",
                crate::mixture::AlignmentTarget::LeaveOneOut =>
                    "cos(g_k, sum_{j!=k} w_j g_j) (leave-one-out)",
            }
        );
    }
    if let Some(a) = &mix.anchor {
        let (lo, hi) = crate::theory::online::anchor_bounds(a, cfg.anchor_factor);
        println!(
            "anchored: every update keeps w*/c <= w <= c w*, c = {}: low [{}], high [{}]",
            cfg.anchor_factor,
            lo.iter()
                .map(|x| format!("{x:.6}"))
                .collect::<Vec<_>>()
                .join(", "),
            hi.iter()
                .map(|x| format!("{x:.6}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    println!("tier  members  q_k        D_k  weight");
    for t in 0..mix.tiering.k {
        println!(
            "{:<5} {:<8} {:<10.6} {:<4} {:.6}",
            t + 1,
            mix.tiering.members[t].len(),
            mix.tiering.quality[t],
            mix.tiering.diversity[t],
            mix.tier_weights[t]
        );
    }
    println!("entry      q          tier  weight");
    for (i, d) in input.datasets.iter().enumerate() {
        println!(
            "{:<10} {:<10.6} {:<5} {:.6}",
            d.name, d.quality, mix.tiering.tier_of[i], mix.dataset_weights[i]
        );
    }
    Ok(())
}
