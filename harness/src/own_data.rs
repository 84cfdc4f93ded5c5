//! A user's own LeRobot v3.0 datasets (`bench mix`): any float state and action features, read
//! from `meta/info.json` (nothing of PyramidBench's schema is required). Every dataset and
//! held-out dataset of one call must have the same state and action features (key, width and,
//! where both name them, the same value names); a folder that is not a v3.0 dataset, or one whose
//! features differ from the first dataset's, is refused in one line naming it and the mismatch.
//!
//! Keys: the given ones, else `observation.state` (or, without it, the only 1-D float feature
//! named `observation.*`) and `action`; `policies/own_data.py` reads the frames with the keys
//! resolved here.
use crate::errors::{BenchError, Result};
use serde::Serialize;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// One float feature: its key in `info.json`, its width and its value names (if any).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Feature {
    pub key: String,
    pub dim: usize,
    pub dtype: String,
    #[serde(skip)]
    pub names: Value,
}

impl Feature {
    fn describe(&self) -> String {
        format!("'{}' {}[{}]", self.key, self.dtype, self.dim)
    }
}

/// The state and action features every dataset of a call shares.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Features {
    pub state: Feature,
    pub action: Feature,
}

/// A dataset folder as `info.json` describes it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OwnDataset {
    pub name: String,
    pub path: PathBuf,
    pub episodes: u64,
    pub frames: u64,
    /// `robot_type` split at commas (PyramidBench writes its embodiments so), else `unknown`.
    pub embodiments: Vec<String>,
    pub features: Features,
}

/// The keys to read (None: the default rule above).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct KeyChoice {
    pub state: Option<String>,
    pub action: Option<String>,
}

fn float_features(info: &Value) -> Vec<Feature> {
    let Some(map) = info.get("features").and_then(Value::as_object) else {
        return Vec::new();
    };
    map.iter()
        .filter_map(|(key, ft)| {
            let dtype = ft.get("dtype")?.as_str()?;
            if !matches!(dtype, "float16" | "float32" | "float64") {
                return None;
            }
            let shape = ft.get("shape")?.as_array()?;
            if shape.len() != 1 {
                return None;
            }
            Some(Feature {
                key: key.clone(),
                dim: shape[0].as_u64()? as usize,
                dtype: dtype.to_string(),
                names: ft.get("names").cloned().unwrap_or(Value::Null),
            })
        })
        .collect()
}

/// Reads and checks `path/meta/info.json`; `arg` names the argument in errors.
pub fn inspect(arg: &str, path: &Path, keys: &KeyChoice) -> Result<OwnDataset> {
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string());
    let fail = |why: String| BenchError::invalid(arg, format!("{}: {why}", path.display()));
    if !path.is_dir() {
        return Err(fail("no such dataset folder".into()));
    }
    let info_path = path.join("meta").join("info.json");
    let text = std::fs::read_to_string(&info_path)
        .map_err(|_| fail("no meta/info.json (not a LeRobot v3.0 dataset)".into()))?;
    let info: Value = serde_json::from_str(&text)
        .map_err(|e| fail(format!("meta/info.json is not valid JSON ({e})")))?;
    let version = info.get("codebase_version").and_then(Value::as_str);
    if version != Some("v3.0") {
        return Err(fail(format!(
            "codebase_version is {}, expected \"v3.0\"",
            version.map_or("missing".to_string(), |v| format!("\"{v}\""))
        )));
    }
    let floats = float_features(&info);
    let listed = || {
        let v: Vec<String> = floats.iter().map(Feature::describe).collect();
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    let find = |what: &str, flag: &str, key: &str| -> Result<Feature> {
        floats.iter().find(|f| f.key == key).cloned().ok_or_else(|| {
            fail(format!(
                "no 1-D float feature '{key}' for the {what} (float features: {}; name one with {flag})",
                listed()
            ))
        })
    };
    let state = match &keys.state {
        Some(k) => find("state", "--state-key", k)?,
        None if floats.iter().any(|f| f.key == "observation.state") => {
            find("state", "--state-key", "observation.state")?
        }
        None => {
            let obs: Vec<&Feature> = floats
                .iter()
                .filter(|f| f.key.starts_with("observation."))
                .collect();
            match obs.as_slice() {
                [one] => (*one).clone(),
                _ => {
                    return Err(fail(format!(
                        "no 'observation.state' and {} other observation.* float features (float features: {}; name one with --state-key)",
                        obs.len(),
                        listed()
                    )))
                }
            }
        }
    };
    let action = find(
        "action",
        "--action-key",
        keys.action.as_deref().unwrap_or("action"),
    )?;
    let count = |k: &str| info.get(k).and_then(Value::as_u64).unwrap_or(0);
    let embodiments = match info.get("robot_type").and_then(Value::as_str) {
        Some(r) if !r.trim().is_empty() => r.split(',').map(|s| s.trim().to_string()).collect(),
        _ => vec!["unknown".to_string()],
    };
    Ok(OwnDataset {
        name,
        path: path.to_path_buf(),
        episodes: count("total_episodes"),
        frames: count("total_frames"),
        embodiments,
        features: Features { state, action },
    })
}

/// Why `b`'s feature differs from `a`'s (the reference), or None.
fn feature_mismatch(what: &str, a: &Feature, b: &Feature) -> Option<String> {
    if a.key != b.key || a.dim != b.dim {
        return Some(format!(
            "its {what} is {}, the first dataset's is {}",
            b.describe(),
            a.describe()
        ));
    }
    if !a.names.is_null() && !b.names.is_null() && a.names != b.names {
        return Some(format!(
            "its {what} '{}' names other values than the first dataset's ({} vs {})",
            b.key,
            short(&b.names),
            short(&a.names)
        ));
    }
    None
}

fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 60 {
        format!("{}…", s.chars().take(60).collect::<String>())
    } else {
        s
    }
}

/// Reads every dataset and held-out folder and checks they share the first dataset's features
/// and that names are unique and the two lists disjoint.
pub fn inspect_all(
    datasets: &[PathBuf],
    heldout: &[PathBuf],
    keys: &KeyChoice,
) -> Result<(Vec<OwnDataset>, Vec<OwnDataset>, Features)> {
    if datasets.is_empty() {
        return Err(BenchError::invalid("DATASET_DIR", "no dataset given"));
    }
    if heldout.is_empty() {
        return Err(BenchError::invalid(
            "--heldout",
            "no held-out dataset given (the proxy is scored on it)",
        ));
    }
    let own: Vec<OwnDataset> = datasets
        .iter()
        .map(|p| inspect("DATASET_DIR", p, keys))
        .collect::<Result<_>>()?;
    let held: Vec<OwnDataset> = heldout
        .iter()
        .map(|p| inspect("--heldout", p, keys))
        .collect::<Result<_>>()?;
    let reference = own[0].features.clone();
    let first = &own[0];
    for (arg, d) in own
        .iter()
        .skip(1)
        .map(|d| ("DATASET_DIR", d))
        .chain(held.iter().map(|d| ("--heldout", d)))
    {
        let why = feature_mismatch("state", &reference.state, &d.features.state)
            .or_else(|| feature_mismatch("action", &reference.action, &d.features.action));
        if let Some(why) = why {
            return Err(BenchError::invalid(
                arg,
                format!(
                    "dataset '{}' ({}) does not match '{}': {why}; datasets of different feature shapes cannot be mixed in one call",
                    d.name,
                    d.path.display(),
                    first.name
                ),
            ));
        }
    }
    let mut seen = std::collections::BTreeMap::new();
    for d in &own {
        if let Some(p) = seen.insert(d.name.clone(), d.path.clone()) {
            return Err(BenchError::invalid(
                "DATASET_DIR",
                format!(
                    "two datasets are named '{}' ({} and {}); names key the weights",
                    d.name,
                    p.display(),
                    d.path.display()
                ),
            ));
        }
    }
    let canon = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    for h in &held {
        if let Some(d) = own.iter().find(|d| canon(&d.path) == canon(&h.path)) {
            return Err(BenchError::invalid(
                "--heldout",
                format!(
                    "'{}' is also a dataset to score; the held-out datasets must be others",
                    d.name
                ),
            ));
        }
    }
    Ok((own, held, reference))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, info: Value) {
        std::fs::create_dir_all(dir.join("meta")).unwrap();
        std::fs::write(dir.join("meta/info.json"), info.to_string()).unwrap();
    }

    fn info(state: (&str, usize), action: usize) -> Value {
        serde_json::json!({
            "codebase_version": "v3.0", "robot_type": "so100", "total_episodes": 3,
            "total_frames": 30,
            "features": {
                state.0: {"dtype": "float32", "shape": [state.1], "names": null},
                "action": {"dtype": "float32", "shape": [action], "names": null},
                "timestamp": {"dtype": "float32", "shape": [1], "names": null},
                "observation.images.top": {"dtype": "video", "shape": [3, 64, 64]}
            }
        })
    }

    #[test]
    fn keys_default_to_the_only_observation_feature_and_mismatches_name_both() {
        let t = tempfile::tempdir().unwrap();
        let (a, b, c) = (t.path().join("a"), t.path().join("b"), t.path().join("c"));
        write(&a, info(("observation.joints", 6), 6));
        write(&b, info(("observation.joints", 6), 6));
        write(&c, info(("observation.joints", 6), 4));
        let (own, _, f) = inspect_all(
            std::slice::from_ref(&a),
            std::slice::from_ref(&b),
            &KeyChoice::default(),
        )
        .unwrap();
        assert_eq!(f.state.key, "observation.joints");
        assert_eq!((f.state.dim, f.action.dim), (6, 6));
        assert_eq!(own[0].embodiments, vec!["so100"]);
        let e = inspect_all(&[a.clone(), c], &[b], &KeyChoice::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("dataset 'c'") && e.contains("'action' float32[4]"),
            "{e}"
        );
        assert!(
            e.contains("'action' float32[6]") && !e.contains('\n'),
            "{e}"
        );
    }

    #[test]
    fn a_folder_without_info_or_of_another_version_is_named() {
        let t = tempfile::tempdir().unwrap();
        let missing = t.path().join("nothing");
        let e = inspect("DATASET_DIR", &missing, &KeyChoice::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("nothing") && e.contains("no such dataset folder"),
            "{e}"
        );
        let old = t.path().join("old");
        let mut i = info(("observation.state", 4), 2);
        i["codebase_version"] = serde_json::json!("v2.1");
        write(&old, i);
        let e = inspect("DATASET_DIR", &old, &KeyChoice::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("\"v2.1\""), "{e}");
        let k = KeyChoice {
            state: Some("observation.qpos".into()),
            action: None,
        };
        let ok = t.path().join("ok");
        write(&ok, info(("observation.state", 4), 2));
        let e = inspect("DATASET_DIR", &ok, &k).unwrap_err().to_string();
        assert!(
            e.contains("'observation.qpos'") && e.contains("float32[4]"),
            "{e}"
        );
    }
}
