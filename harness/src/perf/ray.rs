//! `bench perf eval --executor ray`: trials/s of the Ray executor beside the local pool, at 1
//! and 2 slots, and the scaling from 1 to 2 Ray nodes.
//!
//! Without an address it starts its own loopback cluster of two nodes with one CPU each
//! (`cluster.local`): the 1-slot measurement runs one actor (one node busy), the 2-slot one an
//! actor on each node. With `--ray-address` (or `$RAY_ADDRESS`) it uses that cluster, at 1 slot
//! and at `--workers` slots. At each slot count the local pool and the Ray executor run the
//! same trials (the preset's uniform policy on one cell), alternating which goes first.
use super::{alternate, median, run_episodes_on, Rate};
use crate::executor::Executor;
use crate::jobs::EpisodeJob;
use crate::ray::{LocalCluster, RayExecutor, RayOptions};
use crate::report::table::markdown_table;
use crate::workers::{Pool, PoolOptions};
use anyhow::Context;
use std::fmt::Write as _;

/// Runs episode units on any executor, timed (wall clock; CPU time is not known for Ray).
fn run_on(exec: &dyn Executor, units: Vec<EpisodeJob>) -> anyhow::Result<Rate> {
    run_episodes_on(exec, units, &|| f64::NAN)
}

pub struct Setup<'a> {
    pub root: &'a std::path::Path,
    pub address: Option<String>,
    pub workers: Option<usize>,
    /// `--shared-dir`: the policy and every other file the trials name go through it.
    pub shared: Option<crate::cluster_share::SharedDir>,
    pub per_slot: u64,
    pub repeats: usize,
    pub json: bool,
    pub label: String,
}

pub fn compare(s: Setup, make: impl Fn(u64) -> EpisodeJob) -> anyhow::Result<String> {
    let mut out = String::new();
    let load_before = crate::estimate::load_average();
    let (own, address) = match &s.address {
        Some(a) => (None, a.clone()),
        None => {
            let c = LocalCluster::start(s.root, 2, 1).context("loopback Ray cluster")?;
            let a = c.address().to_string();
            (Some(c), a)
        }
    };
    let many = match (&own, s.workers) {
        (Some(_), _) => 2,
        (None, Some(w)) => w,
        (None, None) => crate::workers::default_workers(),
    };
    let mut counts = vec![1usize];
    if many > 1 {
        counts.push(many);
    }
    // (slots, (local, Ray) per repetition, Ray nodes used)
    type Measured = (usize, Vec<(Rate, Rate)>, usize);
    let mut results: Vec<Measured> = Vec::new();
    for &n in &counts {
        let pool = Pool::new(PoolOptions::new(s.root.to_path_buf(), n)?)?;
        let mut opts = RayOptions::new(s.root.to_path_buf(), address.clone());
        opts.workers = Some(n);
        opts.shared = s.shared.clone();
        let ray = RayExecutor::connect(opts)?;
        let nodes = ray.nodes().min(n);
        let units = |i0: u64| -> Vec<EpisodeJob> {
            (0..s.per_slot * n as u64).map(|i| make(i0 + i)).collect()
        };
        // Warm-up: every worker loads the policy and builds the simulator.
        let warm: Vec<EpisodeJob> = (0..n as u64 * 2).map(|i| make(10_000 + i)).collect();
        run_on(&pool, warm.clone()).context("local warm-up")?;
        run_on(&ray, warm).context("Ray warm-up")?;
        let pairs = alternate(
            s.repeats,
            || run_on(&pool, units(0)),
            || run_on(&ray, units(0)),
        )?;
        for (l, r) in &pairs {
            if l.steps != r.steps {
                anyhow::bail!(
                    "the executors ran different step counts on the same trials ({} vs {})",
                    l.steps,
                    r.steps
                );
            }
        }
        results.push((n, pairs, nodes));
        drop(ray);
        drop(pool);
    }
    drop(own);
    let load_after = crate::estimate::load_average();
    let med = |v: &[(Rate, Rate)], ray: bool| -> f64 {
        median(
            &v.iter()
                .map(|(l, r)| if ray { r } else { l }.trials_per_s())
                .collect::<Vec<_>>(),
        )
    };
    let mut rows = Vec::new();
    let mut js = Vec::new();
    for (n, pairs, nodes) in &results {
        let (l, r) = (med(pairs, false), med(pairs, true));
        rows.push(vec![
            format!("{n} slot(s): local pool"),
            format!("{l:.3}"),
            String::new(),
        ]);
        rows.push(vec![
            format!("{n} slot(s): Ray, {nodes} node(s)"),
            format!("{r:.3}"),
            format!("{:.3} of local ({:+.1} %)", r / l, (r / l - 1.0) * 100.0),
        ]);
        js.push(serde_json::json!({
            "slots": n, "ray_nodes": nodes, "local_trials_per_s": l, "ray_trials_per_s": r,
            "ratio": r / l,
            "local_all": pairs.iter().map(|p| p.0.trials_per_s()).collect::<Vec<_>>(),
            "ray_all": pairs.iter().map(|p| p.1.trials_per_s()).collect::<Vec<_>>(),
        }));
    }
    if results.len() == 2 {
        let (a, b) = (&results[0].1, &results[1].1);
        rows.push(vec![
            format!(
                "scaling {} / 1 slot: local {:.2}x",
                results[1].0,
                med(b, false) / med(a, false)
            ),
            String::new(),
            format!("Ray {:.2}x", med(b, true) / med(a, true)),
        ]);
    }
    if s.json {
        let v = serde_json::json!({
            "cell": s.label, "address": address, "own_loopback_cluster": s.address.is_none(),
            "trials_per_slot": s.per_slot, "repeats": s.repeats, "results": js,
            "load_average": [load_before, load_after], "goal_ratio": 0.95,
        });
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(out);
    }
    writeln!(
        out,
        "evaluation trials/s, local pool vs Ray ({}; {} trials per slot, {} repetitions, medians; Ray at {address}{}; load average {load_before} -> {load_after})",
        s.label,
        s.per_slot,
        s.repeats,
        if s.address.is_none() {
            ", a loopback cluster of 2 nodes x 1 CPU started for this"
        } else {
            ""
        }
    )?;
    writeln!(
        out,
        "{}",
        markdown_table(
            &["executor", "trials/s", "Ray / local (goal >= 0.95)"],
            &rows
        )
    )?;
    writeln!(
        out,
        "(nodes on one machine: real multi-machine scaling is not measured here)"
    )?;
    Ok(out)
}
