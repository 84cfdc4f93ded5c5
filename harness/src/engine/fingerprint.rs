//! The fingerprint a run folder records in `run.json` and every resume must match
//! ([`crate::results::fingerprint`] compares them).
//!
//! It holds what changes a run's results and `run.json`'s own fields do not say already:
//! - the resolved preset contents: suite, corpus / held-out / clean-data manifests with the SHA-256
//!   of each manifest file, `max_steps`, `measure_beta`, `scaling_seeds`, `scaling_sizes`, every key of the
//!   `[quality]`, `[train]` (the policy design included) and `[strategy]` sections, flattened to
//!   dotted names (`train.policy.lr`);
//! - the effective evaluation: eval seed, tasks, seen and unseen robots, control path (the
//!   preset's values after `--eval-seed`, `--tasks`, `--embodiments`, `--controller`);
//! - once the corpus stage has run, its corpus fingerprint ([`crate::corpus::corpus_fingerprint`]:
//!   every dataset's content metadata, imports included) and the β̂ the strategies use;
//! - the code ([`code_field`], `code.sha256`): the `bench` binary and every Python, TOML and
//!   Rust source under `envs/`, `policies/` and `embodiments/`, the same hash the baseline cache
//!   keys on ([`super::policy_cache::code_fingerprint`]). A rebuilt binary or an edited task, expert or
//!   model makes the folder refuse to resume (its trials came from other code).
//!
//! Left out on purpose: the preset's name (`run.json`'s `preset`, checked apart), `seeds`,
//! `trials`, `baselines` (run.json's methods, seeds and trials say what ran and are checked
//! apart), `record`, and how the run executes (`--workers`, `--executor`): none changes a
//! trial's outcome. The git revision is recorded (`git_rev`) but not compared: a commit that
//! changes only documentation or tests leaves the code hash, and the folder resumable.
use super::{EvalGrid, RunRequest};
use crate::errors::{BenchError, Result};
use crate::results::fingerprint::{first_difference, Difference, Fingerprint};
use crate::results::{self, RunMeta};
use serde_json::{json, Value};
use std::path::Path;

/// Fields in the order a mismatch is looked for (the first one differing is named).
pub type Fields = Vec<(String, Value)>;

/// The SHA-256 of a corpus manifest file (a preset name resolves to
/// `envs/collect/corpus/corpus-<name>.toml`, a relative path to the project root), or null when
/// there is no such file (the corpus stage then refuses it).
pub fn manifest_hash(root: &Path, manifest: &str) -> Value {
    use sha2::{Digest, Sha256};
    let path = if manifest.ends_with(".toml") {
        std::path::PathBuf::from(crate::corpus::manifest_arg(root, manifest))
    } else {
        root.join("envs/collect/corpus")
            .join(format!("corpus-{manifest}.toml"))
    };
    match std::fs::read(&path) {
        Ok(bytes) => Value::String(
            Sha256::digest(&bytes)
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect(),
        ),
        Err(_) => Value::Null,
    }
}

fn flatten(prefix: &str, v: Value, out: &mut Fields) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                flatten(&format!("{prefix}.{k}"), x, out);
            }
        }
        other => out.push((prefix.to_string(), other)),
    }
}

/// The fingerprint fields of `bench run`'s request on `plan`, known before any stage runs.
pub fn of_run(root: &Path, req: &RunRequest, plan: &EvalGrid) -> Fields {
    let p = &req.preset;
    let mut out: Fields = vec![
        ("suite".into(), json!(p.suite)),
        ("corpus".into(), json!(p.corpus)),
        ("corpus.sha256".into(), manifest_hash(root, &p.corpus)),
        ("heldout".into(), json!(p.heldout)),
        ("heldout.sha256".into(), manifest_hash(root, &p.heldout)),
        // Keyed `oracle` (the clean corpus's name until 2026-12-20): folders and committed
        // baselines recorded before the rename keep matching.
        ("oracle".into(), json!(p.clean_data)),
        (
            "oracle.sha256".into(),
            p.clean_data
                .as_deref()
                .map_or(Value::Null, |o| manifest_hash(root, o)),
        ),
        ("eval_seed".into(), json!(req.eval_seed)),
        ("tasks".into(), json!(plan.tasks)),
        ("embodiments.seen".into(), json!(plan.seen)),
        ("embodiments.unseen".into(), json!(plan.unseen)),
        ("controller".into(), json!(plan.control.as_str())),
        ("max_steps".into(), json!(p.max_steps)),
        ("measure_beta".into(), json!(p.measure_beta)),
        ("scaling_seeds".into(), json!(p.scaling_seeds)),
        ("scaling_sizes".into(), json!(p.scaling_sizes)),
    ];
    for (name, section) in [
        ("quality", serde_json::to_value(&p.quality)),
        ("train", serde_json::to_value(&p.train)),
        ("strategy", serde_json::to_value(&p.strategy)),
    ] {
        flatten(name, section.unwrap_or(Value::Null), &mut out);
    }
    out
}

/// The code a run's results depend on: `code.sha256` ([`super::policy_cache::code_fingerprint`]).
pub fn code_field(root: &Path) -> Result<Fields> {
    Ok(vec![(
        "code.sha256".into(),
        json!(super::policy_cache::code_fingerprint(root)?),
    )])
}

/// The fields known once the corpus is built: its fingerprint.
pub fn corpus_field(corpus_fingerprint: &str) -> Fields {
    vec![("corpus_fingerprint".into(), json!(corpus_fingerprint))]
}

/// The field known once β̂ is resolved.
pub fn beta_field(beta: f64) -> Fields {
    vec![("beta".into(), json!(beta))]
}

pub fn to_map(fields: &Fields) -> Fingerprint {
    fields.iter().cloned().collect()
}

/// The one-line refusal of a folder whose recorded fingerprint differs.
pub fn mismatch(run_json: &Path, d: &Difference) -> BenchError {
    let dir = run_json.parent().unwrap_or(run_json);
    BenchError::Config {
        path: run_json.to_path_buf(),
        reason: format!(
            "the run folder {} was made with other inputs: {d}; pass another --out or delete the folder",
            dir.display()
        ),
    }
}

/// Checks `fields` against the fingerprint recorded in `out/run.json` and records those it
/// lacks (a field known only later in a run that was stopped before it). A folder with no
/// fingerprint at all is left as it is (the caller decided how to treat it).
pub fn check_and_record(out: &Path, fields: &Fields) -> Result<()> {
    let path = out.join(results::RUN_FILE);
    let mut meta: RunMeta = results::read_json(&path)?;
    let Some(rec) = meta.fingerprint.as_mut() else {
        return Ok(());
    };
    if let Some(d) = first_difference(rec, fields.iter().map(|(k, v)| (k.as_str(), v)), false) {
        return Err(mismatch(&path, &d));
    }
    let missing: Vec<&(String, Value)> = fields
        .iter()
        .filter(|(k, _)| !rec.contains_key(k))
        .collect();
    if missing.is_empty() {
        return Ok(());
    }
    for (k, v) in missing {
        rec.insert(k.clone(), v.clone());
    }
    results::write_json(&path, &meta)
}
