//! Pieces several subcommands share: the project root, the interpreter, value parsers, tables.
use crate::errors::{BenchError, Result};
use crate::python::{import, py_err};
use crate::sim::PairInfo;
use pyo3::prelude::*;
use std::path::PathBuf;

/// The project root, with the embedded interpreter started.
pub fn root_with_python() -> Result<PathBuf> {
    let root = crate::paths::project_root();
    crate::python::start(&root)?;
    Ok(root)
}

/// `--workers N` (N >= 1, checked by its value parser), default the number of cores.
pub fn workers(arg: Option<usize>) -> usize {
    arg.unwrap_or_else(crate::workers::default_workers)
}

/// clap value parser of a count that must be at least 1.
pub fn at_least_one<T>(s: &str) -> std::result::Result<T, String>
where
    T: std::str::FromStr + PartialOrd + From<u8>,
{
    let v: T = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a whole number"))?;
    if v < T::from(1) {
        return Err("must be at least 1".into());
    }
    Ok(v)
}

/// clap value parser of a level strictly between 0 and 1.
pub fn open_unit_interval(s: &str) -> std::result::Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a number"))?;
    if !(v > 0.0 && v < 1.0) {
        return Err(format!("{v} not in (0, 1)"));
    }
    Ok(v)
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

pub use crate::report::table::markdown_table;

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
