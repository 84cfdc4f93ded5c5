//! `bench envs check`: seeded scripted-expert episodes of (task, robot) pairs, pooled per pair.
use super::Context;
use crate::errors::Result;
use crate::executor::{self, UnitResult};
use crate::jobs::{ControllerSpec, EpisodeJob};
use crate::progress::{self, Stage};
use crate::seed;
use crate::sim::{ControlPath, EnvSpec, EpisodeOutcome, PairInfo};
use serde::Serialize;

/// Per-pair result of a check.
#[derive(Debug, Clone, Serialize)]
pub struct CheckRow {
    pub suite: String,
    pub task: String,
    pub robot: String,
    pub split: crate::results::Split,
    pub episodes: u64,
    pub successes: u64,
    pub errors: u64,
    pub mean_steps_success: Option<f64>,
    pub steps_per_s: f64,
    pub first_error: Option<String>,
}

/// Runs `episodes` expert episodes of every pair across worker processes.
pub fn expert_check(
    cx: &Context,
    pairs: &[PairInfo],
    episodes: u64,
    run_seed: u64,
    control: ControlPath,
) -> Result<Vec<CheckRow>> {
    let mut units = Vec::new();
    for p in pairs {
        for e in 0..episodes {
            units.push(EpisodeJob {
                env: EnvSpec::new(&p.suite, &p.task, &p.robot).with_control(control),
                seed: seed::derive(&[
                    "envs-check".into(),
                    run_seed.into(),
                    p.suite.as_str().into(),
                    p.task.as_str().into(),
                    p.robot.as_str().into(),
                    e.into(),
                ]),
                controller: ControllerSpec::Expert {
                    params: serde_json::Value::Null,
                },
                max_steps: None,
                record: None,
                step_budget_s: None,
            });
        }
    }
    let n = units.len();
    progress::started(cx.reporter, Stage::Episodes, n);
    let mut outcomes: Vec<Option<UnitResult<EpisodeOutcome>>> = vec![None; n];
    executor::run(cx.exec, &units, |i, r| {
        outcomes[i] = Some(r);
        progress::unit(cx.reporter, Stage::Episodes, None);
    })?;
    progress::finished(cx.reporter, Stage::Episodes, "");
    let mut rows = Vec::new();
    for (pi, p) in pairs.iter().enumerate() {
        let mut row = CheckRow {
            suite: p.suite.clone(),
            task: p.task.clone(),
            robot: p.robot.clone(),
            split: p.split,
            episodes,
            successes: 0,
            errors: 0,
            mean_steps_success: None,
            steps_per_s: 0.0,
            first_error: None,
        };
        let (mut steps, mut wall, mut succ_steps) = (0u64, 0.0f64, Vec::new());
        for e in 0..episodes as usize {
            match &outcomes[pi * episodes as usize + e] {
                Some(Ok(o)) => {
                    steps += o.steps;
                    wall += o.wall_s;
                    if o.success {
                        row.successes += 1;
                        succ_steps.push(o.steps as f64);
                    }
                    if let Some(err) = &o.error {
                        row.errors += 1;
                        row.first_error.get_or_insert(err.clone());
                    }
                }
                Some(Err(err)) => {
                    row.errors += 1;
                    row.first_error.get_or_insert(err.clone());
                }
                None => {}
            }
        }
        if !succ_steps.is_empty() {
            row.mean_steps_success = Some(succ_steps.iter().sum::<f64>() / succ_steps.len() as f64);
        }
        row.steps_per_s = if wall > 0.0 { steps as f64 / wall } else { 0.0 };
        rows.push(row);
    }
    Ok(rows)
}
