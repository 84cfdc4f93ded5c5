//! `bench theory fit|check|scaling|online`: the scaling-law fit, the closed forms vs the exact loss,
//! the measured data-scaling law of a preset's corpus, and Eq. (7) on synthetic gradients.
use crate::cli::weights::parse_list;
use crate::errors::BenchError;
use crate::theory::{check, fit};
use anyhow::{Context, Result};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: TheoryCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum TheoryCommand {
    /// Fit L = A·N^-beta + L_inf with bootstrap 95% intervals.
    Fit(FitArgs),
    /// Eq. (3)/(6) against the exact mixture loss and its optimum; the paper's own numbers.
    Check(CheckArgs),
    /// Train at several corpus sizes N, fit held-out loss L = A·N^-beta + L_inf; the measured
    /// beta becomes the strategies' default.
    Scaling(ScalingArgs),
    /// Eq. (7) (or an alternative alignment target) on synthetic per-tier gradients: the
    /// trajectory, the tier it collapses onto, and a sweep over eta, updates and similarity.
    Online(OnlineArgs),
}

#[derive(Debug, clap::Args)]
pub struct OnlineArgs {
    /// Per-tier gradient norms |g_k| (synthetic: an assumption, not a measurement).
    #[arg(long, default_value = "1,1,1")]
    pub norms: String,
    /// Cosine between every pair of tier gradients.
    #[arg(long, default_value_t = 0.3)]
    pub cosine: f64,
    /// Starting tier weights (default: the default preset's Eq. 2 start on a fresh machine,
    /// issue 20).
    #[arg(long, default_value = "0.41,0.33,0.26")]
    pub init: String,
    #[arg(long, default_value_t = 0.1)]
    pub eta: f64,
    /// Number of updates (the default preset makes 99: every 1% of 5,000 steps).
    #[arg(long, default_value_t = 99, value_parser = updates_in_range)]
    pub updates: usize,
    /// mixture (Eq. 7), heldout or loo.
    #[arg(long, default_value = "mixture")]
    pub target: String,
    /// cos(g_k, g_val) per tier, for --target heldout.
    #[arg(long)]
    pub heldout_cosine: Option<String>,
    /// Keep the weights within this factor of the start (the anchored variant).
    #[arg(long)]
    pub anchor: Option<f64>,
    /// Print every N-th update of the trajectory.
    #[arg(long, default_value_t = 11, value_parser = crate::cli::common::at_least_one::<usize>)]
    pub every: usize,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, clap::Args)]
pub struct ScalingArgs {
    /// smoke | default | paper, or a preset TOML file.
    #[arg(long, default_value = "default")]
    pub preset: String,
    /// Corpus sizes N in episodes, N1,N2,... (default: 5 sizes spaced geometrically from one
    /// episode per dataset to the whole corpus).
    #[arg(long)]
    pub sizes: Option<String>,
    /// Training steps at every size (default: the preset's).
    #[arg(long, value_parser = crate::cli::common::at_least_one::<u64>)]
    pub steps: Option<u64>,
    /// First training seed (also the bootstrap seed).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Training seeds per size, each with its own episode subset; every (N, seed) is a point of
    /// the fit.
    #[arg(long, default_value_t = 1, value_parser = crate::cli::common::at_least_one::<u64>)]
    pub seeds: u64,
    #[arg(long, default_value_t = 1000, value_parser = crate::cli::common::at_least_one::<usize>)]
    pub bootstrap: usize,
    #[arg(long, value_parser = crate::cli::common::at_least_one::<usize>)]
    pub workers: Option<usize>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, clap::Args)]
pub struct FitArgs {
    /// N1:L1,N2:L2,...
    #[arg(long, conflicts_with = "csv")]
    pub points: Option<String>,
    /// CSV with columns N,L (a non-numeric first line is a header).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    #[arg(long, default_value_t = 1000)]
    pub bootstrap: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// Tier qualities (default: 4.1, sqrt(4.1), 1: the paper's rho = 4.1 with an assumed
    /// geometric middle tier, since the paper gives only rho).
    #[arg(long)]
    pub quality: Option<String>,
    #[arg(long, default_value_t = crate::theory::check::PAPER_BETA)]
    pub beta: f64,
    /// K (must equal the number of qualities).
    #[arg(long)]
    pub k: Option<usize>,
    /// Per-tier diversity D_k, for the coverage rows (needs --min-coverage).
    #[arg(long, requires = "min_coverage")]
    pub diversity: Option<String>,
    #[arg(long, requires = "diversity")]
    pub min_coverage: Option<f64>,
    #[arg(long)]
    pub json: bool,
}

fn parse_points(s: &str) -> Result<Vec<(f64, f64)>, BenchError> {
    s.split(',')
        .enumerate()
        .map(|(i, item)| {
            let (n, l) = item.split_once(':').ok_or_else(|| {
                BenchError::invalid("--points", format!("item {} '{item}' is not N:L", i + 1))
            })?;
            let n: f64 = n.trim().parse().map_err(|_| {
                BenchError::invalid(
                    "--points",
                    format!("item {}: N '{n}' is not a number", i + 1),
                )
            })?;
            let l: f64 = l.trim().parse().map_err(|_| {
                BenchError::invalid(
                    "--points",
                    format!("item {}: L '{l}' is not a number", i + 1),
                )
            })?;
            Ok((n, l))
        })
        .collect()
}

fn read_csv(path: &PathBuf) -> Result<Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(path).map_err(|e| BenchError::io(path, e))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let cols: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed = (cols.len() >= 2).then(|| (cols[0].parse::<f64>(), cols[1].parse::<f64>()));
        match parsed {
            Some((Ok(n), Ok(l))) => out.push((n, l)),
            _ if i == 0 => continue,
            _ => {
                return Err(BenchError::Config {
                    path: path.clone(),
                    reason: format!("line {}: expected N,L numbers", i + 1),
                }
                .into());
            }
        }
    }
    Ok(out)
}

fn run_fit(a: FitArgs) -> Result<()> {
    let points = match (&a.points, &a.csv) {
        (Some(p), None) => parse_points(p)?,
        (None, Some(c)) => read_csv(c)?,
        _ => {
            return Err(
                BenchError::invalid("--points", "give --points N:L,... or --csv FILE").into(),
            )
        }
    };
    let r = fit::fit_with_bootstrap(&points, a.bootstrap, a.seed).context("theory fit")?;
    let bounds = fit::bounds_hit(&r.fit);
    let refuse = || -> Result<()> {
        if bounds.is_empty() {
            return Ok(());
        }
        Err(BenchError::invalid(
            "points",
            format!("the fit sits at its bounds: {}", bounds.join("; ")),
        )
        .into())
    };
    if r.fit.l_inf <= 0.0 {
        eprintln!("warning: L_inf = 0 (at its bound): the floor is not identified");
    }
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
        return refuse();
    }
    println!(
        "fit L = A*N^-beta + L_inf on {} points (SSE {:.6e})",
        r.n_points, r.fit.sse
    );
    println!(
        "  A     = {:.6}  95% CI [{:.6}, {:.6}]",
        r.fit.a, r.a_ci[0], r.a_ci[1]
    );
    println!(
        "  beta  = {:.6}  95% CI [{:.6}, {:.6}]",
        r.fit.beta, r.beta_ci[0], r.beta_ci[1]
    );
    println!(
        "  L_inf = {:.6}  95% CI [{:.6}, {:.6}]",
        r.fit.l_inf, r.l_inf_ci[0], r.l_inf_ci[1]
    );
    println!(
        "  ({} residual-bootstrap resamples, seed {})",
        r.bootstrap, r.seed
    );
    refuse()
}

fn fmt_w(w: &[f64]) -> String {
    w.iter()
        .map(|x| format!("{x:.4}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn run_check(a: CheckArgs) -> Result<()> {
    let q: Vec<f64> = match &a.quality {
        Some(s) => parse_list("--quality", s)?,
        None => vec![check::PAPER_RHO, check::PAPER_RHO.sqrt(), 1.0],
    };
    let k = a.k.unwrap_or(q.len());
    let cov = match (&a.diversity, a.min_coverage) {
        (Some(d), Some(m)) => Some((parse_list::<f64>("--diversity", d)?, m)),
        _ => None,
    };
    let r = check::check(&q, a.beta, k, cov).context("theory check")?;
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    let p = &r.paper;
    println!(
        "== Eq. (3) at the paper's operating point (rho = {}, beta = {}, K = {})",
        p.rho, p.beta, p.k
    );
    println!(
        "  Eq. (3) gives alpha* = {:.4}; the paper states {:.2}",
        p.eq3_alpha, p.stated_alpha
    );
    println!(
        "  Eq. (3) gives {:.2} only at rho = {:.4} (beta fixed) or beta = {:.4} (rho fixed)",
        p.stated_alpha, p.rho_for_stated_alpha, p.beta_for_stated_alpha
    );
    println!(
        "  limit rho -> inf: alpha* -> 1/beta = {:.4}",
        p.alpha_limit
    );
    println!(
        "== Given q = [{}], beta = {}, K = {}: rho = {:.4}, alpha* = {:.4}",
        fmt_w(&r.quality),
        r.beta,
        r.k,
        r.rho,
        r.alpha_star
    );
    println!(
        "  {:<30} {:<32} {:>8} {:>12} {:>12} {:>9}",
        "mixture", "weights", "qbar", "S=sum w^(1-b)/q", "(sum wq)^-b", "coverage"
    );
    for row in &r.rows {
        println!(
            "  {:<30} {:<32} {:>8.4} {:>12.6} {:>12.6} {:>9}",
            row.name,
            fmt_w(&row.weights),
            row.qbar,
            row.exact_loss,
            row.eq1_loss,
            row.coverage
                .map(|c| format!("{c:.4}"))
                .unwrap_or_else(|| "-".into())
        );
    }
    println!(
        "  best alpha of the family w ~ q^alpha for S on [0, 20]: alpha = {:.3} (S = {:.6})",
        r.best_family_alpha, r.best_family_loss
    );
    println!(
        "== Effective data: Corollary 4 (N/N* = qbar*/qbar_unif) vs section 3.5 (N*qbar^(1/beta))"
    );
    for e in r
        .paper_effective_data
        .iter()
        .chain(std::iter::once(&r.given_effective_data))
    {
        println!(
            "  qbar ratio {:.4}: Corollary 4 {:.4}x, Eq. (1) solved numerically {:.4}x, section 3.5 {:.4}x",
            e.qbar_ratio, e.corollary4, e.eq1_numeric, e.section35
        );
    }
    println!("  given q, Eq. (6) vs uniform under the exact loss S: N/N* = (S_unif/S*)^(1/beta) = {:.4}x", r.given_exact_ratio);
    Ok(())
}

fn run_scaling(a: ScalingArgs) -> Result<()> {
    use crate::engine::scaling::{check_sizes, run_scaling, ScalingSpec};
    // Everything checkable before the interpreter starts.
    let sizes = a
        .sizes
        .as_deref()
        .map(|s| parse_list::<u64>("--sizes", s).and_then(|v| check_sizes(&v)))
        .transpose()?;
    let workers = crate::cli::common::workers(a.workers);
    let preset = crate::presets::load(&a.preset)?;
    let spec = ScalingSpec {
        sizes,
        points: preset.scaling_sizes,
        steps: a.steps.unwrap_or(preset.train.steps),
        seed: a.seed,
        seeds: a.seeds,
        bootstrap: a.bootstrap,
    };
    let root = crate::cli::common::root_with_python()?;
    let vocab: Vec<String> = crate::engine::task_texts()?.into_values().collect();
    let pool = crate::workers::Pool::new(crate::workers::PoolOptions::new(root.clone(), workers)?)?;
    let t = std::time::Instant::now();
    let bars = crate::progress::Bars::new();
    let cx = crate::engine::Context::new(&root, &pool, &bars);
    let r = run_scaling(&cx, &preset, &spec, &vocab).context("theory scaling")?;
    drop(bars);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    println!(
        "scaling of corpus '{}' (preset {}): {} policy, uniform mixture, {} steps per size, \
         seeds {}..{}, held-out loss on {} dataset(s) ({:.0} s, {workers} workers)",
        r.corpus,
        r.preset,
        r.policy
            .get("model")
            .and_then(|m| m.as_str())
            .unwrap_or("default"),
        r.steps,
        r.seed,
        r.seed + r.seeds - 1,
        r.heldout.len(),
        t.elapsed().as_secs_f64()
    );
    let rows: Vec<Vec<String>> = r
        .sizes
        .iter()
        .map(|s| {
            vec![
                s.n.to_string(),
                s.seed.to_string(),
                s.episodes_per_dataset
                    .iter()
                    .map(u64::to_string)
                    .collect::<Vec<_>>()
                    .join("+"),
                format!("{:.5}", s.heldout_loss),
                format!("{:.5}", s.final_train_loss),
                format!("{:.0}", s.steps_per_s),
            ]
        })
        .collect();
    println!(
        "{}",
        crate::cli::common::markdown_table(
            &[
                "N",
                "seed",
                "episodes per dataset",
                "held-out loss",
                "train loss",
                "steps/s"
            ],
            &rows
        )
    );
    println!(
        "fit L = A*N^-beta + L_inf (SSE {:.3e}, {} residual-bootstrap resamples)",
        r.sse, r.bootstrap
    );
    println!(
        "  A     = {:.6}  95% CI [{:.6}, {:.6}]",
        r.scaling.a, r.a_ci[0], r.a_ci[1]
    );
    println!(
        "  beta  = {:.6}  95% CI [{:.6}, {:.6}]",
        r.scaling.beta, r.beta_ci[0], r.beta_ci[1]
    );
    println!(
        "  L_inf = {:.6}  95% CI [{:.6}, {:.6}]",
        r.scaling.l_inf, r.l_inf_ci[0], r.l_inf_ci[1]
    );
    for w in &r.warnings {
        println!("  warning: {w}");
    }
    match &r.written {
        Some(p) if r.scaling.beta > 0.0 && r.scaling.beta < 1.0 => {
            println!(
                "wrote {p}: `bench run` on this corpus now uses beta-hat = {:.4}",
                r.scaling.beta
            )
        }
        Some(p) => println!(
            "wrote {p}, but beta-hat = {:.4} is outside (0, 1): `bench run` ignores it and keeps \
             the paper's {}",
            r.scaling.beta,
            crate::theory::check::PAPER_BETA
        ),
        None => println!(
            "not written as the strategies' beta (the fit is degenerate); the report is in {}",
            crate::paths::cache_dir(&root).join("scaling").display()
        ),
    }
    Ok(())
}

pub fn run(args: Args) -> Result<()> {
    match args.command {
        TheoryCommand::Fit(a) => run_fit(a),
        TheoryCommand::Check(a) => run_check(a),
        TheoryCommand::Scaling(a) => run_scaling(a),
        TheoryCommand::Online(a) => run_online(a),
    }
}

/// The sweep's grid: eta, pairwise cosine, and the update counts reported.
const SWEEP_ETAS: [f64; 4] = [0.01, 0.03, 0.1, 0.3];
const SWEEP_COSINES: [f64; 5] = [0.0, 0.3, 0.6, 0.9, 0.99];
const SWEEP_UPDATES: [usize; 3] = [99, 500, 5000];

fn run_online(a: OnlineArgs) -> Result<()> {
    use crate::theory::online::{self, AlignmentTarget, Gram, SimSpec};
    let norms: Vec<f64> = parse_list("--norms", &a.norms)?;
    let init: Vec<f64> = parse_list("--init", &a.init)?;
    let target: AlignmentTarget = a.target.parse()?;
    let heldout = a
        .heldout_cosine
        .as_deref()
        .map(|s| parse_list::<f64>("--heldout-cosine", s))
        .transpose()?;
    if target == AlignmentTarget::HeldOut && heldout.is_none() {
        return Err(BenchError::invalid("--heldout-cosine", "--target heldout needs it").into());
    }
    if init.len() != norms.len() {
        return Err(BenchError::invalid(
            "--init",
            format!("{} weights for {} norms", init.len(), norms.len()),
        )
        .into());
    }
    let gram = Gram::equicorrelated(&norms, a.cosine, heldout.as_deref())?;
    let spec = SimSpec {
        gram: gram.clone(),
        init: init.clone(),
        eta: a.eta,
        updates: a.updates,
        target,
        anchor: a.anchor,
    };
    let tr = online::simulate(&spec).context("theory online")?;
    let cells = online::sweep(
        &norms,
        &init,
        &SWEEP_ETAS,
        &SWEEP_COSINES,
        &SWEEP_UPDATES,
        target,
        heldout.as_deref(),
        a.anchor,
    )
    .context("theory online sweep")?;
    if a.json {
        let v = serde_json::json!({"trajectory": tr, "sweep": cells});
        println!("{}", serde_json::to_string(&v)?);
        return Ok(());
    }
    println!(
        "== {} on synthetic gradients: |g| = [{}], pairwise cosine {}, eta {}, {} updates{}",
        match target {
            AlignmentTarget::Mixture => "Eq. (7), G_k = cos(g_k, sum_j w_j g_j)",
            AlignmentTarget::HeldOut => "held-out target, G_k = cos(g_k, g_val)",
            AlignmentTarget::LeaveOneOut => "leave-one-out, G_k = cos(g_k, sum_{j!=k} w_j g_j)",
        },
        fmt_w(&norms),
        a.cosine,
        a.eta,
        a.updates,
        a.anchor
            .map(|c| format!(", anchored within a factor {c} of the start"))
            .unwrap_or_default()
    );
    let mut rows = Vec::new();
    for t in (0..=a.updates).filter(|t| t % a.every == 0 || *t == a.updates) {
        let g = tr
            .alignments
            .get(t)
            .map(|g| fmt_w(g))
            .unwrap_or_else(|| "-".into());
        rows.push(vec![t.to_string(), fmt_w(&tr.weights[t]), g]);
    }
    println!(
        "{}",
        crate::cli::common::markdown_table(&["update", "w(t)", "G_k(t)"], &rows)
    );
    let end = &tr.weights[a.updates];
    println!(
        "end: Tier {} leads with w = {:.4}; {}",
        tr.leader + 1,
        end[tr.leader],
        match tr.collapsed_at {
            Some(t) => format!(
                "collapsed (a tier above {}) at update {t}",
                online::COLLAPSE
            ),
            None => format!("no tier above {}", online::COLLAPSE),
        }
    );
    if target == AlignmentTarget::Mixture && a.anchor.is_none() {
        let wn: Vec<f64> = norms.iter().zip(&init).map(|(n, w)| n * w).collect();
        println!(
            "hand-derived (equal cosines < 1): Eq. (7) runs to argmax_k w_k(0)|g_k| = Tier {} \
             (w_k(0)|g_k| = [{}]); one step moves log(w_i/w_j) by eta (1 - c)(w_i|g_i| - w_j|g_j|)/|g|",
            online::predicted_leader(&gram, &init) + 1,
            fmt_w(&wn)
        );
    }
    println!(
        "== sweep ({}, same norms and start): max tier weight after {} updates; first update with a tier above {}",
        target.as_str(),
        SWEEP_UPDATES
            .iter()
            .map(|u| u.to_string())
            .collect::<Vec<_>>()
            .join(" / "),
        online::COLLAPSE
    );
    let mut header = vec!["eta".to_string(), "cosine".to_string()];
    header.extend(SWEEP_UPDATES.iter().map(|u| format!("max w @ {u}")));
    header.push(format!(
        "collapse (<= {})",
        SWEEP_UPDATES[SWEEP_UPDATES.len() - 1]
    ));
    header.push("leader".into());
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    let rows: Vec<Vec<String>> = cells
        .iter()
        .map(|c| {
            let mut r = vec![c.eta.to_string(), c.cosine.to_string()];
            r.extend(c.max_weight.iter().map(|w| format!("{w:.3}")));
            r.push(c.collapsed_at.map_or("none".into(), |t| t.to_string()));
            r.push(format!("Tier {}", c.leader + 1));
            r
        })
        .collect();
    println!("{}", crate::cli::common::markdown_table(&h, &rows));
    let left = SWEEP_ETAS.len() * SWEEP_COSINES.len() - cells.len();
    if left > 0 {
        println!(
            "({left} cells left out: no vectors have those pairwise cosines together with --heldout-cosine)"
        );
    }
    Ok(())
}

/// The most updates `bench theory online` simulates: its trajectory keeps K weights per update,
/// so a larger count is refused before anything is allocated.
pub const MAX_UPDATES: usize = 10_000_000;

/// clap value parser of `--updates`: a whole number in 1..=[`MAX_UPDATES`].
fn updates_in_range(s: &str) -> std::result::Result<usize, String> {
    let v: i128 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a whole number"))?;
    if !(1..=MAX_UPDATES as i128).contains(&v) {
        return Err(format!("{v} is out of range 1..={MAX_UPDATES}"));
    }
    Ok(v as usize)
}
