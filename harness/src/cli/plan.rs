//! `bench plan`: what a run of a preset costs, stage by stage, and its wall time on clusters of
//! N nodes x C cores, from per-core rates measured on this machine (`crate::estimate`).
use super::common::{self, markdown_table};
use crate::corpus;
use crate::engine::Context;
use crate::progress::Bars;
use crate::workers::{Pool, PoolOptions};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long, default_value = "paper")]
    pub preset: String,
    /// Strategies of the run (comma list or `all`, as `bench run --method`).
    #[arg(long, default_value = "all")]
    pub method: String,
    /// Baselines run beside them, as `bench run --baselines` (default: the preset's).
    #[arg(long)]
    pub baselines: Option<String>,
    /// Cluster shapes to time, NODESxCORES, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "1x2,4x16,16x32,64x32")]
    pub cluster: Vec<String>,
    /// Measure the per-core rates again (else the cached calibration of this preset is used).
    #[arg(long)]
    pub recalibrate: bool,
    #[arg(long)]
    pub json: bool,
}

fn hours(s: f64) -> String {
    if s < 60.0 {
        format!("{s:.0} s")
    } else if s < 3600.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let requested = crate::engine::request::parse_methods(&args.method)?;
    let shapes = args
        .cluster
        .iter()
        .map(|s| {
            crate::estimate::parse_shape(s)
                .map_err(|e| crate::errors::BenchError::invalid("--cluster", e))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let preset = crate::presets::load(&args.preset)?;
    // What `bench run` would train and evaluate: the baselines, then the requested methods.
    let baselines =
        crate::engine::request::parse_baselines(args.baselines.as_deref(), &preset.baselines)?;
    let methods = crate::engine::request::with_baselines(&requested, &baselines);
    let root = common::root_with_python()?;
    let eval = crate::engine::request::eval_plan(&preset, None, None)?;
    let mut work = crate::estimate::CorpusWork::default();
    for (manifest, heldout) in [(&preset.corpus, false), (&preset.heldout, true)] {
        let dest = corpus::dest_for(&root, manifest);
        work.add(
            &corpus::status(&root, manifest, &dest, preset.controller)?,
            heldout,
        );
    }
    let cached = (!args.recalibrate)
        .then(|| crate::estimate::cached_rates(&root, &preset, &mut |w| eprintln!("warning: {w}")))
        .flatten();
    let rates = match cached {
        Some(r) => r,
        None => {
            eprintln!(
                "plan: measuring per-core rates on one worker (a {}-step training, two proxies, one trial per task on one seen and one unseen robot, the collection of one dataset)",
                crate::estimate::CAL_TRAIN_STEPS
            );
            let pool = Pool::new(PoolOptions::new(root.clone(), 1)?)?;
            let bars = Bars::new();
            let mut cal = crate::engine::request::eval_plan(&preset, None, None)?;
            // One seen and one unseen robot per task is enough for the rates.
            let (seen, unseen) = (cal.seen.first().cloned(), cal.unseen.first().cloned());
            cal.pairs
                .retain(|p| Some(&p.robot) == seen.as_ref() || Some(&p.robot) == unseen.as_ref());
            let r = crate::estimate::calibrate(&Context::new(&root, &pool, &bars), &preset, &cal)?;
            drop(bars);
            r
        }
    };
    let stages = crate::estimate::stages(&preset, methods.len() as u64, work, &eval, &rates);
    let trials = methods.len() as u64 * preset.seeds * preset.trials * eval.pairs.len() as u64;
    if args.json {
        let walls: Vec<_> = shapes
            .iter()
            .map(|&(n, c)| {
                serde_json::json!({
                    "nodes": n, "cores_per_node": c,
                    "stages_s": stages.iter().map(|s| s.wall_s(n * c)).collect::<Vec<_>>(),
                    "total_s": stages.iter().map(|s| s.wall_s(n * c)).sum::<f64>(),
                })
            })
            .collect();
        let v = serde_json::json!({
            "preset": preset.name, "methods": methods, "seeds": preset.seeds,
            "trials_per_cell": preset.trials, "cells": eval.pairs.len(), "trials": trials,
            "stages": stages, "rates": rates, "rates_file": crate::estimate::rates_path(&root, &preset),
            "clusters": walls,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "plan of preset {}: {} methods x {} seeds x {} trials x {} cells (tasks x robots) = {trials} trials, {} trainings",
        preset.name,
        methods.len(),
        preset.seeds,
        preset.trials,
        eval.pairs.len(),
        methods.len() as u64 * preset.seeds
    );
    let mut head: Vec<String> = [
        "stage",
        "units",
        "training steps",
        "control steps",
        "core-hours",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    head.extend(shapes.iter().map(|(n, c)| format!("wall {n}x{c}")));
    let mut rows: Vec<Vec<String>> = stages
        .iter()
        .map(|s| {
            let todo = s.units.saturating_sub(s.cached);
            let mut r = vec![
                s.stage.clone(),
                if s.cached > 0 {
                    format!("{} ({} cached)", s.units, s.cached)
                } else {
                    s.units.to_string()
                },
                s.train_steps.to_string(),
                if s.stage == "evaluation" {
                    format!("<= {}", s.control_steps)
                } else {
                    s.control_steps.to_string()
                },
                format!("{:.1}", todo as f64 * s.unit_core_s / 3600.0),
            ];
            r.extend(shapes.iter().map(|&(n, c)| hours(s.wall_s(n * c))));
            r
        })
        .collect();
    let mut total = vec![
        "total".to_string(),
        String::new(),
        stages
            .iter()
            .map(|s| s.train_steps)
            .sum::<u64>()
            .to_string(),
        stages
            .iter()
            .map(|s| s.control_steps)
            .sum::<u64>()
            .to_string(),
        format!(
            "{:.1}",
            stages
                .iter()
                .map(|s| s.units.saturating_sub(s.cached) as f64 * s.unit_core_s)
                .sum::<f64>()
                / 3600.0
        ),
    ];
    total.extend(
        shapes
            .iter()
            .map(|&(n, c)| hours(stages.iter().map(|s| s.wall_s(n * c)).sum())),
    );
    rows.push(total);
    let head_refs: Vec<&str> = head.iter().map(String::as_str).collect();
    println!("{}", markdown_table(&head_refs, &rows));
    println!(
        "per-core rates, measured on this machine {} (load average {}): corpus collection {:.2} s per episode ({}), training {:.1} steps/s, quality proxy {:.1} s + {:.0} steps/s, evaluation {:.0} control steps/s per core; {}",
        rates.measured_at,
        rates.load_average,
        rates.collect_episode_s,
        rates.collect_dataset,
        1.0 / rates.train_step_s,
        rates.proxy_fixed_s,
        if rates.proxy_step_s > 0.0 { 1.0 / rates.proxy_step_s } else { f64::INFINITY },
        1.0 / rates.control_step_s,
        crate::estimate::rates_path(&root, &preset).display()
    );
    println!(
        "control steps of evaluation: the calibration trials' own (a barely trained policy runs to the step limit), an upper bound; wall = whole rounds of units per stage, stages one after another, no start-up or transfer time"
    );
    Ok(())
}
