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
