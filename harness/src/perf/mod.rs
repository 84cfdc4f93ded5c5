//! `bench perf env|train|eval`'s measurements: the project's loops against bare Python loops, and
//! worker scaling. Each measurement returns its rendered output (a table, or JSON); the command
//! line only parses and prints.
//!
//! Each comparison runs both loops on the same work (environment, expert or policy, seeds, model
//! and batch), alternating repetition by repetition ([`alternate`]) so that machine noise hits
//! both alike; medians of the repetitions are compared.
pub mod control;
pub mod eval;
mod ray;
pub mod train;

use crate::jobs::{ControllerSpec, EpisodeJob};
use crate::python::{import, py_err};
use crate::report::table::markdown_table;
use crate::sim::{run_episode, ControlPath, EnvSpec, EpisodeOptions, ExpertController, SimEnv};
use crate::workers::{Pool, PoolOptions};
use anyhow::Context;
use pyo3::prelude::*;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// `bench perf env`: the Rust episode loop against the pure-Python loop on `spec` (steps/s,
/// `episodes` expert episodes per repetition), and the speed-up of `workers` workers over 1
/// (`scaling_episodes` episodes per worker). The interpreter must be started.
pub fn env(
    root: &Path,
    spec: &EnvSpec,
    episodes: u64,
    repeats: usize,
    workers: usize,
    scaling_episodes: u64,
    json: bool,
) -> anyhow::Result<String> {
    let pairs = crate::sim::filter_pairs(
        crate::sim::registry_pairs(None)?,
        Some(&spec.suite),
        Some(&spec.task),
        Some(&spec.robot),
    )?;
    if pairs.is_empty() {
        anyhow::bail!(crate::errors::BenchError::invalid(
            "--robot",
            format!("{} does not run {}/{}", spec.robot, spec.suite, spec.task)
        ));
    }
    let loops = compare_loops(spec, episodes, repeats)?;
    let scaling = worker_scaling(root, workers, scaling_episodes, 1, |i| unit(spec, i))?;
    report(spec, &loops, &scaling, json)
}

/// `bench perf env --controller`: every (task, robot) of the robosuite suite on each control
/// path. The interpreter must be started.
pub fn env_control(
    paths: &[ControlPath],
    tasks: Option<&str>,
    robots: &str,
    episodes: u64,
    repeats: usize,
    json: bool,
) -> anyhow::Result<String> {
    let mut uniq: Vec<ControlPath> = Vec::new();
    for p in paths {
        if !uniq.contains(p) {
            uniq.push(*p);
        }
    }
    if !uniq.contains(&ControlPath::Native) {
        anyhow::bail!(crate::errors::BenchError::invalid(
            "--controller",
            "include native: the per-step costs are measured on the native path's states"
        ));
    }
    let pairs = crate::sim::filter_pairs(
        crate::sim::registry_pairs(None)?,
        Some("robosuite"),
        tasks,
        Some(robots),
    )?;
    if pairs.is_empty() {
        anyhow::bail!(crate::errors::BenchError::invalid(
            "--tasks/--robots",
            "no robosuite (task, robot) pair left"
        ));
    }
    let mut rows = Vec::new();
    for p in &pairs {
        eprintln!("perf env: {}/{} ...", p.task, p.robot);
        rows.push(control::measure(
            &p.task, &p.robot, &uniq, episodes, repeats,
        )?);
    }
    control::render(&rows, &uniq, json)
}

/// Runs `a` and `b` `repeats` times each, alternating which goes first.
pub(crate) fn alternate<A, B>(
    repeats: usize,
    mut a: impl FnMut() -> anyhow::Result<A>,
    mut b: impl FnMut() -> anyhow::Result<B>,
) -> anyhow::Result<Vec<(A, B)>> {
    let mut out = Vec::with_capacity(repeats);
    for r in 0..repeats {
        if r % 2 == 0 {
            let x = a()?;
            out.push((x, b()?));
        } else {
            let y = b()?;
            out.push((a()?, y));
        }
    }
    Ok(out)
}

/// Runs every loop `repeats` times; repetition r starts with loop r mod n and goes round, so each
/// loop takes every position equally often. Returns one vector of results per loop.
pub(crate) fn rotate<T>(
    repeats: usize,
    loops: &mut [&mut dyn FnMut() -> anyhow::Result<T>],
) -> anyhow::Result<Vec<Vec<T>>> {
    let n = loops.len();
    let mut out: Vec<Vec<T>> = (0..n).map(|_| Vec::with_capacity(repeats)).collect();
    for r in 0..repeats {
        for i in 0..n {
            let k = (r + i) % n;
            out[k].push(loops[k]()?);
        }
    }
    Ok(out)
}

/// Median of a non-empty slice (its finite values; NaN when there are none).
pub fn median(xs: &[f64]) -> f64 {
    let mut v: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Median over repetitions of the within-repetition ratio a/b: slow drifts of the machine's load
/// hit both loops of one repetition alike, so this is steadier than a ratio of medians.
pub(crate) fn paired_ratio(pairs: &[(f64, f64)]) -> f64 {
    let r: Vec<f64> = pairs.iter().map(|(a, b)| a / b).collect();
    median(&r)
}

struct LoopTimes {
    rust: Vec<f64>,
    python: Vec<f64>,
    steps: u64,
}

fn compare_loops(spec: &EnvSpec, episodes: u64, repeats: usize) -> anyhow::Result<LoopTimes> {
    Python::attach(|py| -> anyhow::Result<LoopTimes> {
        let env = SimEnv::make(py, spec)?;
        let pyloop = import(py, "envs.loop")?;
        let seeds: Vec<u64> = (0..episodes).map(|e| 1000 + e).collect();
        let opts = EpisodeOptions {
            max_steps: None,
            check_actions: true,
        };
        let rust_once = |py: Python<'_>| -> anyhow::Result<(u64, f64)> {
            let t = Instant::now();
            let mut steps = 0;
            for &s in &seeds {
                let mut c = ExpertController::new(env.expert(py, &serde_json::Value::Null)?);
                let o = run_episode(py, &env, &mut c, s, &opts, None);
                if let Some(e) = o.error {
                    anyhow::bail!("episode failed in the Rust loop: {e}");
                }
                steps += o.steps;
            }
            Ok((steps, t.elapsed().as_secs_f64()))
        };
        let python_once = |py: Python<'_>| -> anyhow::Result<(u64, f64)> {
            let t = Instant::now();
            let mut steps = 0;
            for &s in &seeds {
                let c = env.expert(py, &serde_json::Value::Null)?;
                let o = pyloop
                    .call_method1("run_episode", (env.py_object(py), c, s))
                    .map_err(|e| py_err(py, "envs.loop.run_episode", e))?;
                let n: u64 = o
                    .get_item("steps")
                    .and_then(|v| v.extract())
                    .map_err(|e| py_err(py, "envs.loop.run_episode", e))?;
                steps += n;
            }
            Ok((steps, t.elapsed().as_secs_f64()))
        };
        // Warm-up of both paths.
        rust_once(py)?;
        python_once(py)?;
        let (mut rust, mut python) = (Vec::new(), Vec::new());
        let mut steps = 0;
        for (a, b) in alternate(repeats, || rust_once(py), || python_once(py))? {
            if a.0 != b.0 {
                eprintln!(
                    "warning: the loops ran different step counts on the same seeds (Rust {}, \
                     Python {}): the environment is not deterministic",
                    a.0, b.0
                );
            }
            steps = a.0;
            rust.push(a.0 as f64 / a.1);
            python.push(b.0 as f64 / b.1);
        }
        env.close(py);
        Ok(LoopTimes {
            rust,
            python,
            steps,
        })
    })
}

/// Work done in some wall time, and the CPU time the processes doing it used (NaN if unknown).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Rate {
    pub trials: u64,
    pub steps: u64,
    pub secs: f64,
    pub cpu_secs: f64,
}

/// User + system CPU seconds of a process so far, from `/proc/<pid>/stat` (Linux).
pub(crate) fn cpu_secs(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    parse_cpu_ticks(&stat).map(|t| t as f64 / clock_ticks())
}

/// utime + stime (fields 14 and 15) of a `/proc/<pid>/stat` line; the command name (field 2)
/// may hold spaces and parentheses, so fields are counted after its last ')'.
pub(crate) fn parse_cpu_ticks(stat: &str) -> Option<u64> {
    let rest = &stat[stat.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    Some(f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?)
}

fn clock_ticks() -> f64 {
    // SAFETY: sysconf has no preconditions.
    let t = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if t > 0 {
        t as f64
    } else {
        100.0
    }
}

/// Summed CPU seconds of the pool's live workers.
fn pool_cpu_secs(pool: &Pool) -> f64 {
    let pids = pool.pids();
    let pids = match pids.lock() {
        Ok(g) => g.clone(),
        Err(p) => p.into_inner().clone(),
    };
    pids.iter()
        .flatten()
        .map(|&p| cpu_secs(p).unwrap_or(f64::NAN))
        .sum()
}

impl Rate {
    /// Trials per CPU second (load-independent cross-check of `trials_per_s`).
    pub fn trials_per_cpu_s(&self) -> f64 {
        self.trials as f64 / self.cpu_secs
    }
    pub fn steps_per_s(&self) -> f64 {
        self.steps as f64 / self.secs
    }
    pub fn trials_per_s(&self) -> f64 {
        self.trials as f64 / self.secs
    }
}

/// Pools of 1 and of N workers on the same per-worker load, repetition by repetition.
pub(crate) struct Scaling {
    pub workers: usize,
    pub one: Vec<Rate>,
    pub many: Vec<Rate>,
}

impl Scaling {
    /// Median steps/s of (1 worker, N workers).
    pub fn steps_per_s(&self) -> (f64, f64) {
        let m = |v: &[Rate]| median(&v.iter().map(Rate::steps_per_s).collect::<Vec<_>>());
        (m(&self.one), m(&self.many))
    }
    /// Median cores used (CPU seconds per wall second) by (1 worker, N workers): how much of the
    /// machine the pools actually got.
    pub fn cores_used(&self) -> (f64, f64) {
        let m = |v: &[Rate]| median(&v.iter().map(|r| r.cpu_secs / r.secs).collect::<Vec<_>>());
        (m(&self.one), m(&self.many))
    }
    /// Median trials/s of (1 worker, N workers).
    pub fn trials_per_s(&self) -> (f64, f64) {
        let m = |v: &[Rate]| median(&v.iter().map(Rate::trials_per_s).collect::<Vec<_>>());
        (m(&self.one), m(&self.many))
    }
}

/// Episodes in a pool of 1 and one of `workers` workers (`per_worker` episodes each, after one
/// untimed warm-up episode per worker), both started first and then timed alternately
/// `repeats` times; `make(i)` is the i-th episode.
pub(crate) fn worker_scaling(
    root: &std::path::Path,
    workers: usize,
    per_worker: u64,
    repeats: usize,
    make: impl Fn(u64) -> EpisodeJob,
) -> anyhow::Result<Scaling> {
    let start = |n: usize| -> anyhow::Result<Pool> {
        let pool = Pool::new(PoolOptions::new(root.to_path_buf(), n)?)?;
        pool.warm()?;
        // A warm-up episode per worker so every worker has built its simulator.
        let warm: Vec<EpisodeJob> = (0..n as u64).map(|i| make(10_000 + i)).collect();
        run_episodes(&pool, warm).with_context(|| format!("warm-up of {n} worker(s)"))?;
        Ok(pool)
    };
    let units = |n: usize| -> Vec<EpisodeJob> { (0..per_worker * n as u64).map(&make).collect() };
    let one = start(1)?;
    if workers <= 1 {
        let r: Vec<Rate> = (0..repeats)
            .map(|_| run_episodes(&one, units(1)))
            .collect::<anyhow::Result<_>>()?;
        return Ok(Scaling {
            workers,
            one: r.clone(),
            many: r,
        });
    }
    let many = start(workers)?;
    let pairs = alternate(
        repeats,
        || run_episodes(&one, units(1)).context("1 worker"),
        || run_episodes(&many, units(workers)).with_context(|| format!("{workers} workers")),
    )?;
    Ok(Scaling {
        workers,
        one: pairs.iter().map(|p| p.0).collect(),
        many: pairs.iter().map(|p| p.1).collect(),
    })
}

/// Runs episode units through `pool`, timed, with its workers' CPU time; the first failed
/// episode is an error.
pub(crate) fn run_episodes(pool: &Pool, units: Vec<EpisodeJob>) -> anyhow::Result<Rate> {
    run_episodes_on(pool, units, &|| pool_cpu_secs(pool))
}

/// Runs episode units on any executor, timed (wall clock); `cpu()` is the CPU seconds its
/// processes have used so far (NaN where not known, as for Ray). The first failed episode is
/// an error.
pub(crate) fn run_episodes_on(
    exec: &dyn crate::executor::Executor,
    units: Vec<EpisodeJob>,
    cpu: &dyn Fn() -> f64,
) -> anyhow::Result<Rate> {
    let trials = units.len() as u64;
    let cpu0 = cpu();
    let t = Instant::now();
    let mut steps = 0u64;
    let mut err = None;
    crate::executor::run(exec, &units, |_, r| match r {
        Ok(o) => match o.error {
            Some(e) => {
                err.get_or_insert(e);
            }
            None => steps += o.steps,
        },
        Err(e) => {
            err.get_or_insert(e);
        }
    })?;
    if let Some(e) = err {
        anyhow::bail!("episode failed: {e}");
    }
    let secs = t.elapsed().as_secs_f64();
    Ok(Rate {
        trials,
        steps,
        secs,
        cpu_secs: cpu() - cpu0,
    })
}

fn unit(spec: &EnvSpec, seed: u64) -> EpisodeJob {
    EpisodeJob {
        env: spec.clone(),
        seed,
        controller: ControllerSpec::Expert {
            params: serde_json::Value::Null,
        },
        max_steps: None,
        record: None,
        step_budget_s: None,
    }
}

fn report(spec: &EnvSpec, l: &LoopTimes, s: &Scaling, json: bool) -> anyhow::Result<String> {
    let mut out = String::new();
    let (rust, python) = (median(&l.rust), median(&l.python));
    let ratio = rust / python;
    let (one, many) = s.steps_per_s();
    let speedup = many / one;
    if json {
        let v = serde_json::json!({
            "env": spec.label(),
            "steps_per_repeat": l.steps,
            "rust_steps_per_s": l.rust,
            "python_steps_per_s": l.python,
            "rust_median": rust,
            "python_median": python,
            "ratio": ratio,
            "workers": s.workers,
            "one_worker_steps_per_s": one,
            "n_workers_steps_per_s": many,
            "speedup": speedup,
        });
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(out);
    }
    writeln!(
        out,
        "env {} ({} steps per repetition, {} repetitions)",
        spec.label(),
        l.steps,
        l.rust.len()
    )?;
    let rows = vec![
        vec!["Rust loop (embedded)".into(), format!("{rust:.0}")],
        vec!["pure-Python loop".into(), format!("{python:.0}")],
        vec!["ratio Rust / Python".into(), format!("{ratio:.3}")],
        vec!["1 worker".into(), format!("{one:.0}")],
        vec![format!("{} workers", s.workers), format!("{many:.0}")],
        vec![
            format!("speed-up {}x / 1x", s.workers),
            format!("{speedup:.2}"),
        ],
    ];
    writeln!(
        out,
        "{}",
        markdown_table(&["measure", "steps/s (median)"], &rows)
    )?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alternate_swaps_the_order_every_repetition() {
        let log = std::cell::RefCell::new(Vec::new());
        let pairs = alternate(
            3,
            || {
                log.borrow_mut().push('a');
                Ok(1)
            },
            || {
                log.borrow_mut().push('b');
                Ok(2)
            },
        )
        .unwrap();
        assert_eq!(pairs, vec![(1, 2); 3]);
        assert_eq!(log.into_inner(), vec!['a', 'b', 'b', 'a', 'a', 'b']);
    }

    #[test]
    fn rotate_gives_every_loop_every_position() {
        let log = std::cell::RefCell::new(Vec::new());
        let mut a = || {
            log.borrow_mut().push(0);
            Ok(0)
        };
        let mut b = || {
            log.borrow_mut().push(1);
            Ok(1)
        };
        let mut c = || {
            log.borrow_mut().push(2);
            Ok(2)
        };
        let out = rotate(3, &mut [&mut a, &mut b, &mut c]).unwrap();
        assert_eq!(out, vec![vec![0; 3], vec![1; 3], vec![2; 3]]);
        assert_eq!(log.into_inner(), vec![0, 1, 2, 1, 2, 0, 2, 0, 1]);
    }

    #[test]
    fn cpu_ticks_are_fields_14_and_15() {
        // pid (comm) state ppid pgrp session tty tpgid flags minflt cminflt majflt cmajflt utime stime
        let line = "42 (a b) c) S 1 2 3 4 5 6 7 8 9 10 1234 56 0 0 20 0 1 0";
        assert_eq!(parse_cpu_ticks(line), Some(1290));
        assert_eq!(parse_cpu_ticks("42 (x) S 1"), None);
        let own = cpu_secs(std::process::id()).unwrap();
        assert!(own.is_finite() && own >= 0.0);
    }

    #[test]
    fn paired_ratio_is_the_median_of_ratios() {
        // ratios 0.5, 2.0, 1.0 -> median 1.0; the ratio of medians would be 2/2 = 1 too, so
        // add a case where they differ: ratios 0.9, 0.95, 1.2 (medians 95/100).
        assert_eq!(paired_ratio(&[(1.0, 2.0), (4.0, 2.0), (3.0, 3.0)]), 1.0);
        let p = [(90.0, 100.0), (190.0, 200.0), (60.0, 50.0)];
        assert!((paired_ratio(&p) - 0.95).abs() < 1e-12);
    }
}
