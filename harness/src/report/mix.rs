//! `bench mix`'s output: the weights per dataset and per tier as JSON and as Markdown, with the
//! quality table, the proxy's seed stability and the caveats ([`crate::engine::mix`]).
use super::table::{Cell, Table};
use crate::engine::mix::MixOutcome;
use serde_json::{json, Value};

/// Dataset indices by tier, then q (best first).
fn order(o: &MixOutcome) -> Vec<usize> {
    let q = |i: usize| o.table.datasets[i].q().unwrap_or(f64::NAN);
    let mut idx: Vec<usize> = (0..o.datasets.len()).collect();
    idx.sort_by(|&a, &b| {
        o.mixture.tiering.tier_of[a]
            .cmp(&o.mixture.tiering.tier_of[b])
            .then(q(b).total_cmp(&q(a)))
    });
    idx
}

/// The JSON: per dataset (input order) and per tier, with what produced them.
pub fn json(o: &MixOutcome) -> Value {
    let m = &o.mixture;
    let datasets: Vec<Value> = o
        .table
        .datasets
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let s = d.scores.as_ref();
            json!({
                "name": d.name,
                "path": d.path,
                "episodes": d.episodes,
                "frames": o.datasets[i].frames,
                "embodiments": d.embodiments,
                "q": s.map(|s| s.q),
                "q_per_seed": s.map(|s| s.q_per_seed.clone()),
                "heldout_loss": s.map(|s| s.heldout_loss),
                "tier": m.tiering.tier_of[i],
                "weight": m.dataset_weights[i],
            })
        })
        .collect();
    let tiers: Vec<Value> = (0..m.tiering.k)
        .map(|t| {
            json!({
                "tier": t + 1,
                "datasets": m.tiering.members[t].iter().map(|&i| o.datasets[i].name.clone()).collect::<Vec<_>>(),
                "q": m.tiering.quality[t],
                "diversity": m.tiering.diversity[t],
                "weight": m.tier_weights[t],
            })
        })
        .collect();
    let q = &o.table;
    let s = &o.strategy;
    json!({
        "method": o.method,
        "features": {
            "state": {"key": o.features.state.key, "dtype": o.features.state.dtype, "dim": o.features.state.dim},
            "action": {"key": o.features.action.key, "dtype": o.features.action.dtype, "dim": o.features.action.dim},
        },
        "heldout": o.heldout.iter().map(|d| d.path.to_string_lossy().into_owned()).collect::<Vec<_>>(),
        "beta": o.beta,
        "beta_source": o.beta_source,
        "k": m.tiering.k,
        "alpha": m.alpha,
        "mu": m.mu,
        // the `bench weights` flags that rebuild these weights (policies/mix_file.py)
        "strategy": {
            "eta": s.eta,
            "min_coverage": s.min_coverage,
            "coverage": s.coverage_rule.map(|r| r.name()),
            "split": s.split,
            "temperature": s.temperature,
            "anchor_factor": s.anchor_factor,
        },
        "update_interval_per_500k_steps": o.update_interval,
        "kendall_tau": q.kendall_tau,
        "proxy_seconds": q.proxy_seconds,
        "cached_units": q.cached_units,
        "datasets": datasets,
        "tiers": tiers,
        "caveats": o.caveats,
    })
}

fn f3(x: Option<f64>) -> String {
    x.map_or("n/a".into(), |x| format!("{x:.3}"))
}

/// The Markdown: the tier table, the quality table with each dataset's weight, the proxy's seed
/// stability and the caveats.
pub fn markdown(o: &MixOutcome) -> String {
    let m = &o.mixture;
    let f = &o.features;
    let mut s = format!(
        "# Mixture weights ({}) for {} datasets\n\nFeatures: state '{}' {}[{}], action '{}' {}[{}]; held-out: {}. β = {} ({}); K = {}; α = {}; μ = {}.\n\n",
        o.method,
        o.datasets.len(),
        f.state.key,
        f.state.dtype,
        f.state.dim,
        f.action.key,
        f.action.dtype,
        f.action.dim,
        o.heldout.iter().map(|d| d.name.as_str()).collect::<Vec<_>>().join(", "),
        o.beta,
        o.beta_source,
        m.tiering.k,
        f3(m.alpha),
        f3(m.mu),
    );
    let mut tiers = Table::new(
        "Weights per tier (q_k: mean member q; D_k: distinct embodiments)",
        &["Tier", "Datasets", "q_k", "D_k", "Weight"],
    );
    for t in 0..m.tiering.k {
        tiers.push(vec![
            Cell::new((t + 1).to_string()),
            Cell::new(m.tiering.members[t].len().to_string()),
            Cell::new(format!("{:.3}", m.tiering.quality[t])),
            Cell::new(m.tiering.diversity[t].to_string()),
            Cell::new(format!("{:.4}", m.tier_weights[t])),
        ]);
    }
    s.push_str(&tiers.markdown());
    let mut quality = Table::new(
        "Datasets, proxy quality q = 1 / held-out BC loss, tiers and weights",
        &[
            "Dataset",
            "Episodes",
            "Embodiments",
            "q (mean)",
            "q per seed",
            "Held-out loss",
            "Tier",
            "Weight",
        ],
    );
    for i in order(o) {
        let d = &o.table.datasets[i];
        let sc = d.scores.as_ref();
        quality.push(vec![
            Cell::new(d.name.clone()),
            Cell::new(d.episodes.to_string()),
            Cell::new(d.embodiments.join(", ")),
            Cell::new(f3(sc.map(|s| s.q))),
            Cell::new(sc.map_or(String::new(), |s| {
                s.q_per_seed
                    .iter()
                    .map(|q| format!("{q:.3}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            })),
            Cell::new(f3(sc.map(|s| s.heldout_loss))),
            Cell::new(m.tiering.tier_of[i].to_string()),
            Cell::new(format!("{:.4}", m.dataset_weights[i])),
        ]);
    }
    s.push('\n');
    s.push_str(&quality.markdown());
    s.push_str("\n## Proxy seed stability\n\n");
    s.push_str(&match o.table.kendall_tau {
        Some(t) => format!(
            "Kendall's τ of the dataset rankings across the proxy seeds: {t:.3} (the paper reports 0.91).\n"
        ),
        None => "Not measured (one proxy seed; Kendall's τ needs at least 2).\n".to_string(),
    });
    s.push_str("\n## Caveats\n\n");
    for c in &o.caveats {
        s.push_str(&format!("- {c}\n"));
    }
    s
}
