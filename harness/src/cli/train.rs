//! `bench train`: policies under one or more mixture strategies, on the preset's corpus, one
//! worker unit per (method, seed); prints each policy's held-out loss.
use super::common;
use crate::engine::{self, Context};
use crate::progress::Bars;
use crate::training::TrainOutput;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// One strategy, a comma list, or `all` (every registered strategy).
    #[arg(long)]
    pub method: String,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value = "default")]
    pub preset: String,
    /// Training steps (overrides the preset).
    #[arg(long, value_parser = common::at_least_one::<u64>)]
    pub steps: Option<u64>,
    /// Output folder for one method (default runs/<preset>/policies/<method>-seed<S>); with
    /// several methods, the folder that holds one `<method>-seed<S>` folder per method.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long, value_parser = common::at_least_one::<usize>)]
    pub workers: Option<usize>,
    #[command(flatten)]
    pub exec: common::ExecArgs,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let methods = crate::engine::request::parse_methods(&args.method)?;
    let mut preset = crate::presets::load(&args.preset)?;
    if let Some(s) = args.steps {
        preset.train.steps = s;
    }
    let root = common::root_with_python()?;
    crate::presets::check_policy(&preset)?;
    let default_parent = root.join("runs").join(&preset.name).join("policies");
    let out = args.out.clone().map(|o| args.exec.place(o)).transpose()?;
    let parent = args.exec.place(default_parent)?;
    let exec = args
        .exec
        .executor(&root, args.workers, &[out.as_deref().unwrap_or(&parent)])?;
    let bars = Bars::new();
    let req = engine::TrainRequest {
        preset,
        methods,
        seed: args.seed,
        out,
        parent,
    };
    let engine::Trained { beta, outs } =
        engine::train(&Context::new(&root, exec.as_ref(), &bars), &req)?;
    drop(bars);
    if args.json {
        let v = if outs.len() == 1 {
            serde_json::to_value(&outs[0])?
        } else {
            serde_json::to_value(&outs)?
        };
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "beta-hat {:.3} ({}); seed {}",
        beta.value, beta.source, args.seed
    );
    println!("{}", outcome_table(&outs));
    for o in &outs {
        println!(
            "{}: policy {}, weights {}",
            o.method, o.policy_path, o.weights_csv
        );
    }
    Ok(())
}

/// One row per trained policy: what it ran and the held-out loss it reached.
fn outcome_table(outs: &[TrainOutput]) -> String {
    let fmt = |w: &[f64]| {
        w.iter()
            .map(|x| format!("{x:.3}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let opt = |x: Option<f64>| x.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
    let rows: Vec<Vec<String>> = outs
        .iter()
        .map(|o| {
            vec![
                o.method.clone(),
                format!("{}", o.steps),
                format!("{}", o.resumed_from),
                format!("{:.0}", o.steps_per_s),
                format!("{}", o.updates),
                opt(o.alpha),
                opt(o.mu),
                fmt(&o.initial_tier_weights),
                fmt(&o.final_tier_weights),
                format!("{:.4}", o.final_loss),
                o.heldout_loss
                    .map(|h| format!("{h:.4}"))
                    .unwrap_or_else(|| "n/a (heldout_fraction = 0)".into()),
            ]
        })
        .collect();
    common::markdown_table(
        &[
            "method",
            "steps",
            "resumed from",
            "steps/s",
            "online updates",
            "alpha",
            "mu",
            "tier weights (start)",
            "tier weights (end)",
            "final train loss",
            "held-out loss",
        ],
        &rows,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn out(method: &str, heldout: Option<f64>) -> TrainOutput {
        TrainOutput {
            method: method.into(),
            seed: 0,
            policy_path: String::new(),
            weights_csv: String::new(),
            steps: 10,
            resumed_from: 0,
            final_loss: 0.5,
            heldout_loss: heldout,
            steps_per_s: 100.0,
            updates: 2,
            alpha: Some(1.25),
            mu: None,
            initial_tier_weights: vec![0.5, 0.5],
            final_tier_weights: vec![0.75, 0.25],
            final_dataset_weights: vec![],
        }
    }

    #[test]
    fn the_table_has_one_row_per_policy_with_its_heldout_loss() {
        let t = outcome_table(&[out("uniform", Some(0.71234)), out("pyramidmix", None)]);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 4, "{t}");
        assert!(
            lines[2].starts_with("| uniform") && lines[2].contains("0.7123"),
            "{t}"
        );
        assert!(
            lines[2].contains("0.500 0.500") && lines[2].contains("0.750 0.250"),
            "{t}"
        );
        assert!(lines[3].contains("n/a (heldout_fraction = 0)") && lines[3].contains("1.250"));
    }
}
