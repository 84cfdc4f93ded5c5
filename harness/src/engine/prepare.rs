//! Stages 1-2: the corpus and its quality table.
use super::Context;
use crate::corpus::{self, BuildStatus, Dataset};
use crate::errors::{BenchError, Result};
use crate::presets::Preset;
use crate::progress::{self, Stage};
use crate::quality::{self, QualityTable};
use std::path::Path;

/// The built corpus: datasets to train on (not yet scored) and the held-out split.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub datasets: Vec<Dataset>,
    pub heldout: Vec<String>,
}

/// Builds whatever of the preset's corpus and held-out split is missing or stale.
pub fn prepare_corpus(cx: &Context, preset: &Preset) -> Result<Prepared> {
    let mut datasets = Vec::new();
    let mut heldout = Vec::new();
    for (manifest, is_heldout) in [(&preset.corpus, false), (&preset.heldout, true)] {
        let dest = corpus::dest_for(cx.root, manifest);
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
    for (name, path) in corpus::read_imports(cx.root)? {
        let info = cx.catalog.inspect(Path::new(&path))?;
        datasets.push(Dataset {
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
    if datasets.is_empty() {
        return Err(BenchError::invalid(
            "corpus",
            "the manifest has no datasets",
        ));
    }
    Ok(Prepared { datasets, heldout })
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
