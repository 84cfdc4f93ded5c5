//! Stages 1-2: the corpus and its quality table.
use super::Context;
use crate::corpus::{self, BuildStatus, Dataset};
use crate::errors::{BenchError, Result};
use crate::presets::Preset;
use crate::progress::{self, Stage};
use crate::quality::{self, QualityTable};
use std::path::Path;

/// The built corpus: datasets to train on (not yet scored) and the held-out split. While any
/// clone of it lives, this process holds a shared lock on each built dataset of the cache
/// ([`corpus::read_locks`]), so no other bench process rebuilds one under it.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub datasets: Vec<Dataset>,
    pub heldout: Vec<String>,
    pub readers: std::sync::Arc<Vec<crate::paths::FileLock>>,
}

/// Builds whatever of the preset's corpus and held-out split is missing or stale.
/// Imports are checked first: one whose files changed since `bench data import` fails the
/// stage in one line before anything is built. Each manifest's folder is locked while its
/// status is read and its missing datasets built ([`corpus::lock`]); before it is released the
/// datasets are locked shared for as long as the returned [`Prepared`] lives.
pub fn prepare_corpus(cx: &Context, preset: &Preset) -> Result<Prepared> {
    let imported = checked_imports(cx)?;
    let mut datasets = Vec::new();
    let mut heldout = Vec::new();
    let mut readers = Vec::new();
    for (manifest, is_heldout) in [(&preset.corpus, false), (&preset.heldout, true)] {
        let dest = corpus::dest_for(cx.root, manifest);
        let _lock = corpus::lock(&dest, |holder| {
            cx.reporter.report(progress::Event::Info(format!(
                "corpus: waiting for another bench process building {} ({holder})",
                dest.display()
            )))
        })?;
        let status = cx
            .catalog
            .status(cx.root, manifest, &dest, preset.controller)?;
        let missing: Vec<String> = status
            .iter()
            .filter(|s| s.status != BuildStatus::Built)
            .map(|s| s.name.clone())
            .collect();
        if !missing.is_empty() {
            let stage = if is_heldout {
                Stage::Heldout
            } else {
                Stage::Corpus
            };
            progress::started(cx.reporter, stage, missing.len());
            corpus::build(
                cx.exec,
                cx.root,
                manifest,
                &dest,
                &missing,
                false,
                preset.controller,
                |n, r| {
                    let note = r.as_ref().err().map(|e| format!("dataset {n} failed: {e}"));
                    progress::unit(cx.reporter, stage, note);
                },
            )?;
            progress::finished(cx.reporter, stage, "");
        }
        let names: Vec<String> = status.iter().map(|s| s.name.clone()).collect();
        readers.extend(corpus::read_locks(&dest, &names)?);
        for s in status {
            let path = dest.join(&s.name).to_string_lossy().into_owned();
            if is_heldout {
                heldout.push(path);
            } else {
                datasets.push(Dataset {
                    name: s.name,
                    path,
                    profile: s.profile,
                    embodiments: s.embodiments,
                    episodes: s.episodes,
                    scores: None,
                });
            }
        }
    }
    datasets.extend(imported);
    if datasets.is_empty() {
        return Err(BenchError::invalid(
            "corpus",
            "the manifest has no datasets",
        ));
    }
    Ok(Prepared {
        datasets,
        heldout,
        readers: std::sync::Arc::new(readers),
    })
}

/// The imported datasets, each checked against what `bench data import` recorded (file sizes,
/// then content hash); an import recorded before such records is recorded now, with a warning.
fn checked_imports(cx: &Context) -> Result<Vec<Dataset>> {
    let mut out = Vec::new();
    for (name, path) in corpus::read_imports(cx.root)? {
        let rec = corpus::read_import_record(cx.root, &name)?;
        let mut seen = None;
        let checked = corpus::verify_import(rec.as_ref(), &name, &path, || {
            let v = cx.catalog.inspect(Path::new(&path))?;
            let h = content_hash(&v)?;
            seen = Some(v);
            Ok(h)
        })?;
        let info = match seen {
            Some(v) => v,
            None => cx
                .catalog
                .inspect(Path::new(&path))
                .map_err(|e| BenchError::Config {
                    path: path.clone().into(),
                    reason: format!("import '{name}': {e}"),
                })?,
        };
        if !checked {
            corpus::record_import(cx.root, &name, Path::new(&path), &content_hash(&info)?)?;
            cx.reporter.report(progress::Event::Warning(format!(
                "import '{name}' ({path}) had no record of its files (imported before records): its files as they are now are recorded and checked from now on"
            )));
        }
        out.push(Dataset {
            name,
            path,
            profile: "imported".into(),
            embodiments: info
                .get("embodiments")
                .and_then(|v| serde_json::from_value(v.clone()).ok())
                .unwrap_or_default(),
            episodes: info.get("episodes").and_then(|v| v.as_u64()).unwrap_or(0),
            scores: None,
        });
    }
    Ok(out)
}

/// `content_hash` of a dataset summary (`envs.collect.collect.inspect_dataset`).
pub fn content_hash(info: &serde_json::Value) -> Result<String> {
    info.get("content_hash")
        .and_then(|h| h.as_str())
        .map(str::to_string)
        .ok_or_else(|| BenchError::Python {
            context: "inspect_dataset".into(),
            message: "the summary has no content_hash".into(),
        })
}

/// Quality scores of the prepared corpus (cached per dataset content and proxy config): the
/// same datasets, each with its scores.
pub fn quality_table(cx: &Context, preset: &Preset, prepared: &Prepared) -> Result<QualityTable> {
    let n = prepared.datasets.len() * preset.quality.seeds as usize;
    progress::started(cx.reporter, Stage::Quality, n);
    let table = quality::score(
        cx.exec,
        cx.root,
        &prepared.datasets,
        &prepared.heldout,
        &preset.quality,
        preset.strategy.k,
        || progress::unit(cx.reporter, Stage::Quality, None),
    )?;
    progress::finished(cx.reporter, Stage::Quality, "");
    Ok(table)
}
