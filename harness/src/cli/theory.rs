//! `bench theory fit|check`: the scaling-law fit and the closed forms vs the exact loss.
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
    #[arg(long, default_value_t = 0.38)]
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
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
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
    Ok(())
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

pub fn run(args: Args) -> Result<()> {
    match args.command {
        TheoryCommand::Fit(a) => run_fit(a),
        TheoryCommand::Check(a) => run_check(a),
    }
}
