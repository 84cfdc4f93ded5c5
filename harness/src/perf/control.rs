//! `bench perf env --controller native,robosuite`: the control paths of the robosuite tasks side
//! by side, per (task, robot): control steps/s of the Rust episode loop with the scripted expert
//! on each path, and the raw physics rate (`substeps` bare `mj_step` calls from Rust) on the
//! states the native path visits. Repetitions rotate the order of the loops ([`super::rotate`]),
//! medians are reported.
use super::{median, rotate};
use crate::python::{import, py_err};
use crate::report::table::markdown_table;
use crate::sim::{run_episode, ControlPath, EnvSpec, EpisodeOptions, ExpertController, SimEnv};
use pyo3::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::time::Instant;

/// One timed repetition: (control steps, seconds).
type Sample = (u64, f64);
type Loop<'a> = Box<dyn FnMut() -> anyhow::Result<Sample> + 'a>;

/// One (task, robot) measured on every control path asked for.
#[derive(Debug, Clone, Serialize)]
pub struct ControlRow {
    pub task: String,
    pub robot: String,
    /// Control steps per repetition (expert episodes on the same seeds).
    pub steps: u64,
    /// Median control steps/s of whole episodes per path (one process, the Rust episode loop,
    /// expert and observations included).
    pub paths: Vec<(ControlPath, f64)>,
    /// Control steps/s of one control step alone from identical recorded states: raw physics
    /// (`substeps` bare mj_step), the native step, robosuite's `env.step`.
    pub step_raw: f64,
    pub step_native: f64,
    pub step_robosuite: f64,
    pub contacts_per_step: f64,
    pub solver_iterations_per_step: f64,
    /// Physics substeps per control step.
    pub substeps: u64,
}

impl ControlRow {
    fn rate(&self, c: ControlPath) -> Option<f64> {
        self.paths.iter().find(|(p, _)| *p == c).map(|(_, r)| *r)
    }
}

fn loop_rate(py: Python<'_>, env: &SimEnv, seeds: &[u64]) -> anyhow::Result<(u64, f64)> {
    let opts = EpisodeOptions {
        max_steps: None,
        check_actions: true,
    };
    let t = Instant::now();
    let mut steps = 0;
    for &s in seeds {
        let mut c = ExpertController::new(env.expert(py, &serde_json::Value::Null)?);
        let o = run_episode(py, env, &mut c, s, &opts, None);
        if let Some(e) = o.error {
            anyhow::bail!("{}: episode {s} failed: {e}", env.spec.label());
        }
        steps += o.steps;
    }
    Ok((steps, t.elapsed().as_secs_f64()))
}

/// Measures one (task, robot) on `paths` (and the raw physics), `repeats` times.
pub fn measure(
    task: &str,
    robot: &str,
    paths: &[ControlPath],
    episodes: u64,
    repeats: usize,
) -> anyhow::Result<ControlRow> {
    let seeds: Vec<u64> = (0..episodes).map(|e| 1000 + e).collect();
    Python::attach(|py| -> anyhow::Result<ControlRow> {
        let envs: Vec<SimEnv> = paths
            .iter()
            .map(|&c| SimEnv::make(py, &EnvSpec::new("robosuite", task, robot).with_control(c)))
            .collect::<crate::errors::Result<_>>()?;
        let native = match paths.iter().position(|&c| c == ControlPath::Native) {
            Some(i) => &envs[i],
            None => &envs[0],
        };
        let costs = import(py, "envs.perf_control")?
            .call_method1("step_costs", (native.py_object(py), seeds.clone(), repeats))
            .map_err(|e| py_err(py, "envs.perf_control.step_costs", e))?;
        let get = |k: &str| costs.get_item(k).map_err(|e| py_err(py, k, e));
        let per_step = get("seconds_per_step")?;
        let cost = |k: &str| -> anyhow::Result<f64> {
            let secs: f64 = per_step
                .get_item(k)
                .and_then(|v| v.extract())
                .map_err(|e| py_err(py, k, e))?;
            Ok(1.0 / secs)
        };
        let (step_raw, step_native, step_robosuite) =
            (cost("raw")?, cost("native")?, cost("robosuite")?);
        let f = |k: &str| -> anyhow::Result<f64> {
            get(k)?.extract().map_err(|e| py_err(py, k, e).into())
        };
        let contacts_per_step = f("contacts_per_step")?;
        let solver_iterations_per_step = f("solver_iterations_per_step")?;
        let substeps: u64 = get("substeps")?
            .extract()
            .map_err(|e| py_err(py, "substeps", e))?;
        // Warm-up: every simulator built, numba compiled, caches warm.
        for env in &envs {
            loop_rate(py, env, &seeds[..1])?;
        }
        let mut loops: Vec<Loop> = Vec::new();
        for env in &envs {
            let seeds = &seeds;
            loops.push(Box::new(move || loop_rate(py, env, seeds)));
        }
        let mut refs: Vec<&mut dyn FnMut() -> anyhow::Result<Sample>> =
            loops.iter_mut().map(|b| b.as_mut() as _).collect();
        let results = rotate(repeats, &mut refs)?;
        drop(refs);
        drop(loops);
        let rate = |v: &[Sample]| median(&v.iter().map(|(n, s)| *n as f64 / s).collect::<Vec<_>>());
        let steps = results[0].first().map(|r| r.0).unwrap_or(0);
        for (i, p) in paths.iter().enumerate() {
            if results[i].iter().any(|r| r.0 != steps) {
                eprintln!(
                    "warning: {task}/{robot}: the {p} path ran another step count than {} on the \
                     same seeds",
                    paths[0]
                );
            }
        }
        let row = ControlRow {
            task: task.into(),
            robot: robot.into(),
            steps,
            paths: paths
                .iter()
                .enumerate()
                .map(|(i, &p)| (p, rate(&results[i])))
                .collect(),
            step_raw,
            step_native,
            step_robosuite,
            contacts_per_step,
            solver_iterations_per_step,
            substeps,
        };
        for env in &envs {
            env.close(py);
        }
        Ok(row)
    })
}

/// The table (or JSON) of control-path rows.
pub fn render(rows: &[ControlRow], paths: &[ControlPath], json: bool) -> anyhow::Result<String> {
    let mut out = String::new();
    if json {
        writeln!(out, "{}", serde_json::to_string_pretty(rows)?)?;
        return Ok(out);
    }
    let mut header: Vec<String> = vec!["task".into(), "robot".into(), "steps".into()];
    for p in paths {
        header.push(format!("episodes {p}"));
    }
    let both = paths.contains(&ControlPath::Native) && paths.contains(&ControlPath::Robosuite);
    if both {
        header.push("episodes native / robosuite".into());
    }
    for h in [
        "step: raw physics",
        "step: native",
        "step: robosuite",
        "step: native / raw",
        "step: native / robosuite",
        "contacts",
        "solver iters",
    ] {
        header.push(h.into());
    }
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let mut v = vec![r.task.clone(), r.robot.clone(), r.steps.to_string()];
            for (_, rate) in &r.paths {
                v.push(format!("{rate:.0}"));
            }
            if both {
                let n = r.rate(ControlPath::Native).unwrap_or(f64::NAN);
                let rs = r.rate(ControlPath::Robosuite).unwrap_or(f64::NAN);
                v.push(format!("{:.2}x", n / rs));
            }
            v.push(format!("{:.0}", r.step_raw));
            v.push(format!("{:.0}", r.step_native));
            v.push(format!("{:.0}", r.step_robosuite));
            v.push(format!("{:.0}%", 100.0 * r.step_native / r.step_raw));
            v.push(format!("{:.2}x", r.step_native / r.step_robosuite));
            v.push(format!("{:.1}", r.contacts_per_step));
            v.push(format!("{:.1}", r.solver_iterations_per_step));
            v
        })
        .collect();
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    writeln!(out, "{}", markdown_table(&h, &body))?;
    let substeps = rows.first().map(|r| r.substeps).unwrap_or(0);
    writeln!(
        out,
        "control steps/s per worker, medians over the repetitions. episodes: whole scripted-expert \
         episodes in the Rust episode loop (expert, observations and success checks included). \
         step: one control step alone from the same recorded states and actions (raw physics = \
         {substeps} bare mj_step from Rust; native = the native control step; robosuite = \
         robosuite's env.step). contacts and solver iterations per mj_step, sampled after each \
         control step's last substep"
    )?;
    Ok(out)
}
