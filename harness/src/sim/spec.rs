//! What names one environment, and the listing of known (suite, task, robot) pairs.
use crate::errors::{BenchError, Result};
use crate::python::{import, py_err};
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};

/// One environment: suite (robosuite | metaworld), task, robot, and adapter options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSpec {
    pub suite: String,
    pub task: String,
    pub robot: String,
    #[serde(default)]
    pub options: serde_json::Value,
}

impl EnvSpec {
    pub fn new(suite: &str, task: &str, robot: &str) -> Self {
        EnvSpec {
            suite: suite.into(),
            task: task.into(),
            robot: robot.into(),
            options: serde_json::Value::Null,
        }
    }

    pub fn label(&self) -> String {
        format!("{}/{}/{}", self.suite, self.task, self.robot)
    }

    /// Key under which a worker caches a live environment.
    pub fn cache_key(&self) -> String {
        format!("{}|{}", self.label(), self.options)
    }
}

/// Seen or unseen embodiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    Seen,
    Unseen,
}

impl Split {
    pub const ALL: [Split; 2] = [Split::Seen, Split::Unseen];

    pub fn as_str(self) -> &'static str {
        match self {
            Split::Seen => "seen",
            Split::Unseen => "unseen",
        }
    }
}

impl std::fmt::Display for Split {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A pair the registry knows, with its split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairInfo {
    pub suite: String,
    pub task: String,
    pub robot: String,
    pub split: Split,
}

/// Which control path steps a robosuite task: the native Rust control step (default) or
/// robosuite's own Python `env.step` (the reference). MetaWorld tasks ignore it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControlPath {
    #[default]
    Native,
    Robosuite,
}

impl ControlPath {
    pub const ALL: [ControlPath; 2] = [ControlPath::Native, ControlPath::Robosuite];

    pub fn as_str(self) -> &'static str {
        match self {
            ControlPath::Native => "native",
            ControlPath::Robosuite => "robosuite",
        }
    }
}

impl std::fmt::Display for ControlPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for ControlPath {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ControlPath::ALL
            .into_iter()
            .find(|c| c.as_str() == s)
            .ok_or_else(|| format!("unknown controller '{s}' (known: native, robosuite)"))
    }
}

impl EnvSpec {
    /// This spec with the control path as the `controller` option (robosuite tasks only).
    pub fn with_control(mut self, control: ControlPath) -> Self {
        if self.suite == "robosuite" {
            if !self.options.is_object() {
                self.options = serde_json::Value::Object(Default::default());
            }
            self.options["controller"] = serde_json::json!(control.as_str());
        }
        self
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_path_parses_and_lands_in_robosuite_options_only() {
        assert_eq!("native".parse::<ControlPath>(), Ok(ControlPath::Native));
        assert_eq!(
            "robosuite".parse::<ControlPath>(),
            Ok(ControlPath::Robosuite)
        );
        assert!("osc".parse::<ControlPath>().unwrap_err().contains("'osc'"));
        let rs = EnvSpec::new("robosuite", "stack", "Panda").with_control(ControlPath::Robosuite);
        assert_eq!(rs.options["controller"], "robosuite");
        let mw = EnvSpec::new("metaworld", "drawer-open-v3", "Sawyer")
            .with_control(ControlPath::Robosuite);
        assert_eq!(mw.options, serde_json::Value::Null);
        assert_eq!(
            serde_json::to_string(&ControlPath::Native).unwrap(),
            "\"native\""
        );
    }
}
