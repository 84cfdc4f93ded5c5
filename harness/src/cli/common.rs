//! Pieces several subcommands share: the project root, the interpreter, progress bars, tables.
use crate::errors::{BenchError, Result};
use crate::python::{import, py_err};
use crate::sim::PairInfo;
use indicatif::{ProgressBar, ProgressStyle};
use pyo3::prelude::*;
use std::path::PathBuf;

/// The project root, with the embedded interpreter started.
pub fn root_with_python() -> Result<PathBuf> {
    let root = crate::paths::project_root();
    crate::python::start(&root)?;
    Ok(root)
}

/// `--workers N`: N >= 1, default the number of cores.
pub fn workers(arg: Option<usize>) -> Result<usize> {
    match arg {
        Some(0) => Err(BenchError::invalid("--workers", "must be at least 1")),
        Some(n) => Ok(n),
        None => Ok(crate::workers::default_workers()),
    }
}

/// A progress bar with ETA, drawn on stderr (hidden when stderr is not a terminal).
pub fn bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(
            "{prefix:>12} [{bar:30}] {pos}/{len} ({percent}%) {elapsed_precise} eta {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

/// All (suite, task, robot) pairs the Python registry knows, optionally one split.
pub fn registry_pairs(split: Option<&str>) -> Result<Vec<PairInfo>> {
    Python::attach(|py| {
        let reg = import(py, "envs.registry")?;
        let json = import(py, "json")?;
        let pairs = reg
            .call_method1("pairs", (split,))
            .map_err(|e| py_err(py, "envs.registry.pairs", e))?;
        let text: String = json
            .call_method1("dumps", (pairs,))
            .and_then(|s| s.extract())
            .map_err(|e| py_err(py, "envs.registry.pairs", e))?;
        serde_json::from_str(&text).map_err(|e| BenchError::Python {
            context: "envs.registry.pairs".into(),
            message: e.to_string(),
        })
    })
}

/// Keeps the pairs matching comma lists of suites/tasks/robots; unknown names are errors.
pub fn filter_pairs(
    pairs: Vec<PairInfo>,
    suite: Option<&str>,
    tasks: Option<&str>,
    robots: Option<&str>,
) -> Result<Vec<PairInfo>> {
    let pick =
        |list: Option<&str>, kind: &'static str, known: Vec<&str>| -> Result<Option<Vec<String>>> {
            let Some(list) = list else { return Ok(None) };
            let mut out = Vec::new();
            for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
                if !known.contains(&name) {
                    let mut k = known.clone();
                    k.sort();
                    k.dedup();
                    return Err(BenchError::unknown(kind, name, &k));
                }
                out.push(name.to_string());
            }
            Ok(Some(out))
        };
    let suites = pick(
        suite,
        "suite",
        pairs.iter().map(|p| p.suite.as_str()).collect(),
    )?;
    let in_suite: Vec<&PairInfo> = pairs
        .iter()
        .filter(|p| suites.as_ref().is_none_or(|s| s.contains(&p.suite)))
        .collect();
    let tasks = pick(
        tasks,
        "task",
        in_suite.iter().map(|p| p.task.as_str()).collect(),
    )?;
    let robots = pick(
        robots,
        "robot",
        in_suite.iter().map(|p| p.robot.as_str()).collect(),
    )?;
    Ok(pairs
        .iter()
        .filter(|p| suites.as_ref().is_none_or(|s| s.contains(&p.suite)))
        .filter(|p| tasks.as_ref().is_none_or(|s| s.contains(&p.task)))
        .filter(|p| robots.as_ref().is_none_or(|s| s.contains(&p.robot)))
        .cloned()
        .collect())
}

/// Renders a Markdown table.
pub fn markdown_table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut widths: Vec<usize> = header.iter().map(|h| h.len()).collect();
    for r in rows {
        for (i, c) in r.iter().enumerate() {
            if i < widths.len() {
                widths[i] = widths[i].max(c.chars().count());
            }
        }
    }
    let line = |cells: Vec<String>| -> String {
        let parts: Vec<String> = cells
            .iter()
            .enumerate()
            .map(|(i, c)| format!("{c:<w$}", w = widths[i]))
            .collect();
        format!("| {} |", parts.join(" | "))
    };
    let mut out = line(header.iter().map(|s| s.to_string()).collect());
    out.push('\n');
    out.push_str(&format!(
        "|{}|",
        widths
            .iter()
            .map(|w| "-".repeat(w + 2))
            .collect::<Vec<_>>()
            .join("|")
    ));
    for r in rows {
        out.push('\n');
        out.push_str(&line(r.clone()));
    }
    out
}

/// Median of a non-empty slice.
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

/// Prints a line above a progress bar, or plainly on stderr when the bar is hidden (not a
/// terminal: CI logs, pipes), so that no message is lost.
pub fn say(pb: &ProgressBar, msg: impl AsRef<str>) {
    if pb.is_hidden() {
        eprintln!("{}", msg.as_ref());
    } else {
        pb.println(msg.as_ref());
    }
}
