//! What names one environment, and the listing of known (suite, task, robot) pairs.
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

/// A pair the registry knows, with its split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairInfo {
    pub suite: String,
    pub task: String,
    pub robot: String,
    pub split: crate::results::Split,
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
