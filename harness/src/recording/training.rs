//! One training run: mixture weights w(t) per tier and per dataset, alignment scores G_k(t) and
//! the loss, as scalar series on the `train_step` timeline, written as one `.rrd`.
use super::{new_stream, rrd_err, write_rrd};
use crate::errors::{BenchError, Result};
use rerun::{archetypes as a, EntityPath, EntityPathPart, RecordingStream, TimeColumn};
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::path::Path;

/// Timeline of optimiser steps, sequence type.
pub const TRAIN_STEP_TIMELINE: &str = "train_step";

/// What the run was, and the names of its tiers and datasets (the series' entity names).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainingMeta {
    pub method: String,
    pub seed: u64,
    /// Free text shown in the log (e.g. the preset or the embodiment split).
    pub label: String,
    pub tiers: Vec<String>,
    pub datasets: Vec<String>,
}

/// Values at one logged optimiser step. An empty vector or `None` means "not logged at this
/// step"; a non-empty vector must have one value per tier (`w_tier`, `g_tier`) or per dataset.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainingPoint {
    pub train_step: i64,
    pub loss: Option<f64>,
    pub w_tier: Vec<f64>,
    pub w_dataset: Vec<f64>,
    pub g_tier: Vec<f64>,
}

#[derive(Debug, Clone)]
struct Series {
    path: EntityPath,
    steps: Vec<i64>,
    values: Vec<f64>,
}

/// Buffers the series of one run; [`TrainingRecorder::write`] writes one `.rrd`.
#[derive(Debug, Clone)]
pub struct TrainingRecorder {
    meta: TrainingMeta,
    loss: Series,
    w_tier: Vec<Series>,
    w_dataset: Vec<Series>,
    g_tier: Vec<Series>,
    last_step: Option<i64>,
}

fn series(parts: &[&str]) -> Series {
    Series {
        path: EntityPath::new(parts.iter().map(|&p| EntityPathPart::new(p)).collect()),
        steps: Vec::new(),
        values: Vec::new(),
    }
}

fn check_names(what: &str, names: &[String]) -> Result<()> {
    let mut seen = HashSet::new();
    for n in names {
        if n.is_empty() || !seen.insert(n) {
            return Err(BenchError::invalid(
                format!("training recording {what}"),
                format!("names must be non-empty and distinct, got {names:?}"),
            ));
        }
    }
    Ok(())
}

impl TrainingRecorder {
    /// Checks that tier and dataset names are non-empty and distinct.
    pub fn new(meta: TrainingMeta) -> Result<Self> {
        check_names("tiers", &meta.tiers)?;
        check_names("datasets", &meta.datasets)?;
        let per = |group: &str, names: &[String]| -> Vec<Series> {
            names.iter().map(|n| series(&["train", group, n])).collect()
        };
        Ok(TrainingRecorder {
            loss: series(&["train", "loss"]),
            w_tier: per("w_tier", &meta.tiers),
            w_dataset: per("w_dataset", &meta.datasets),
            g_tier: per("g_tier", &meta.tiers),
            meta,
            last_step: None,
        })
    }

    /// Logged points so far.
    pub fn len(&self) -> usize {
        self.loss
            .steps
            .len()
            .max(self.w_tier.first().map_or(0, |s| s.steps.len()))
    }

    pub fn is_empty(&self) -> bool {
        self.last_step.is_none()
    }

    /// Appends one point; steps must strictly increase.
    pub fn push(&mut self, p: &TrainingPoint) -> Result<()> {
        if let Some(last) = self.last_step {
            if p.train_step <= last {
                return Err(BenchError::invalid(
                    "training recording train_step",
                    format!("{} after {last}: steps must increase", p.train_step),
                ));
            }
        }
        for (what, got, want) in [
            ("w_tier", p.w_tier.len(), self.w_tier.len()),
            ("w_dataset", p.w_dataset.len(), self.w_dataset.len()),
            ("g_tier", p.g_tier.len(), self.g_tier.len()),
        ] {
            if got != 0 && got != want {
                return Err(BenchError::invalid(
                    format!("training recording step {} {what}", p.train_step),
                    format!("{got} values, expected {want} (or none)"),
                ));
            }
        }
        let t = p.train_step;
        if let Some(l) = p.loss {
            self.loss.steps.push(t);
            self.loss.values.push(l);
        }
        for (group, values) in [
            (&mut self.w_tier, &p.w_tier),
            (&mut self.w_dataset, &p.w_dataset),
            (&mut self.g_tier, &p.g_tier),
        ] {
            for (s, &v) in group.iter_mut().zip(values) {
                s.steps.push(t);
                s.values.push(v);
            }
        }
        self.last_step = Some(t);
        Ok(())
    }

    /// Writes the run to `path` atomically; returns the file size in bytes.
    pub fn write(&self, path: &Path) -> Result<u64> {
        let bytes = self.to_rrd_bytes(path)?;
        write_rrd(path, &bytes)?;
        Ok(bytes.len() as u64)
    }

    /// The `.rrd` bytes of the run (`path` only names the culprit in errors).
    pub fn to_rrd_bytes(&self, path: &Path) -> Result<Vec<u8>> {
        if self.is_empty() {
            return Err(BenchError::invalid(
                format!("recording {}", path.display()),
                "training run has no points",
            ));
        }
        let m = &self.meta;
        let id = format!("train-{}-seed{}-{}", m.method, m.seed, m.label);
        let (rec, storage) = new_stream(&id, path)?;
        self.log_all(&rec).map_err(|e| rrd_err(path, e))?;
        super::finish(rec, storage, path)
    }

    fn log_all(&self, rec: &RecordingStream) -> rerun::RecordingStreamResult<()> {
        let m = &self.meta;
        let text = format!(
            "method={} seed={} label={} tiers=[{}] datasets=[{}]",
            m.method,
            m.seed,
            m.label,
            m.tiers.join(", "),
            m.datasets.join(", ")
        );
        rec.log_static("log/run", &a::TextLog::new(text))?;
        let all = std::iter::once(&self.loss)
            .chain(&self.w_tier)
            .chain(&self.w_dataset)
            .chain(&self.g_tier);
        for s in all.filter(|s| !s.steps.is_empty()) {
            let time = TimeColumn::new_sequence(TRAIN_STEP_TIMELINE, s.steps.iter().copied());
            let col = a::Scalars::new(s.values.iter().copied()).columns_of_unit_batches()?;
            rec.send_columns(s.path.clone(), [time], col)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta() -> TrainingMeta {
        TrainingMeta {
            method: "pyramidmix".into(),
            seed: 1,
            label: "t".into(),
            tiers: vec!["teleop".into(), "play".into()],
            datasets: vec!["a".into(), "b".into(), "c".into()],
        }
    }

    #[test]
    fn rejects_wrong_lengths_and_non_increasing_steps() {
        let mut r = TrainingRecorder::new(meta()).unwrap();
        let p = TrainingPoint {
            train_step: 0,
            loss: Some(1.0),
            w_tier: vec![0.5, 0.5],
            ..Default::default()
        };
        r.push(&p).unwrap();
        let e = r.push(&p).unwrap_err().to_string();
        assert!(e.contains("train_step") && e.contains("0 after 0"), "{e}");
        let bad = TrainingPoint {
            train_step: 5,
            w_dataset: vec![1.0],
            ..Default::default()
        };
        let e = r.push(&bad).unwrap_err().to_string();
        assert!(e.contains("w_dataset") && e.contains("expected 3"), "{e}");
        assert_eq!(r.len(), 1);
    }

    #[test]
    fn rejects_duplicate_names() {
        let mut m = meta();
        m.tiers = vec!["x".into(), "x".into()];
        assert!(TrainingRecorder::new(m).is_err());
    }

    #[test]
    fn empty_run_is_an_error_and_a_run_encodes() {
        let mut r = TrainingRecorder::new(meta()).unwrap();
        assert!(r.to_rrd_bytes(Path::new("x.rrd")).is_err());
        for t in 0..10 {
            r.push(&TrainingPoint {
                train_step: t * 100,
                loss: Some(1.0 / (1 + t) as f64),
                w_tier: vec![0.3, 0.7],
                w_dataset: vec![0.2, 0.3, 0.5],
                g_tier: if t % 2 == 0 { vec![0.9, -0.1] } else { vec![] },
            })
            .unwrap();
        }
        let bytes = r.to_rrd_bytes(Path::new("x.rrd")).unwrap();
        assert_eq!(&bytes[..4], b"RRF2", "rrd magic");
    }
}
