//! One training run: mixture weights w(t) per tier and per dataset, alignment scores G_k(t), the
//! loss, and from each update's Gram matrix of the tier gradients the pairwise cosines
//! cos(g_i, g_j) and norms |g_k| (plus the step a tier's weight first passed the collapse
//! threshold), as scalar series on the `train_step` timeline, written as one `.rrd`.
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
    /// The tier gradients' Gram matrix M_ij = ⟨g_i, g_j⟩, row-major over `tiers` (K²; NaN where
    /// a tier had no gradient, e.g. an empty tier); empty = not logged. Written as
    /// `train/gram/cos/<i>_<j>` (i < j) = M_ij / √(M_ii M_jj), 0 where M_ii or M_jj ≤ 0 (the
    /// G_k convention of `theory::online`), and `train/gram/norm/<k>` = √max(M_kk, 0).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub gram: Vec<f64>,
    /// (tier position in `tiers`, its weight) at the step its weight first passed the collapse
    /// threshold: `train/collapse/<tier>`, one point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collapse: Option<(usize, f64)>,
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
    /// Pairs (i, j), i < j, in row-major order, and their cosine series.
    gram_cos: Vec<(usize, usize, Series)>,
    gram_norm: Vec<Series>,
    collapse: Vec<Series>,
    last_step: Option<i64>,
}

/// cos(g_i, g_j) from M_ij and the squared norms; 0 where a squared norm is ≤ 0.
fn gram_cosine(dot: f64, n2a: f64, n2b: f64) -> f64 {
    if n2a > 0.0 && n2b > 0.0 {
        (dot / (n2a.sqrt() * n2b.sqrt())).clamp(-1.0, 1.0)
    } else {
        0.0
    }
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
            gram_cos: (0..meta.tiers.len())
                .flat_map(|i| (i + 1..meta.tiers.len()).map(move |j| (i, j)))
                .map(|(i, j)| {
                    let pair = format!("{}_{}", meta.tiers[i], meta.tiers[j]);
                    (i, j, series(&["train", "gram", "cos", &pair]))
                })
                .collect(),
            gram_norm: meta
                .tiers
                .iter()
                .map(|n| series(&["train", "gram", "norm", n]))
                .collect(),
            collapse: per("collapse", &meta.tiers),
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
            ("gram", p.gram.len(), self.g_tier.len().pow(2)),
        ] {
            if got != 0 && got != want {
                return Err(BenchError::invalid(
                    format!("training recording step {} {what}", p.train_step),
                    format!("{got} values, expected {want} (or none)"),
                ));
            }
        }
        if let Some((t, _)) = p.collapse {
            if t >= self.collapse.len() {
                return Err(BenchError::invalid(
                    format!("training recording step {} collapse", p.train_step),
                    format!("tier {t} of {}", self.collapse.len()),
                ));
            }
        }
        let t = p.train_step;
        if !p.gram.is_empty() {
            let k = self.gram_norm.len();
            let m = |i: usize, j: usize| p.gram[i * k + j];
            for (i, j, s) in &mut self.gram_cos {
                let (d, a, b) = (m(*i, *j), m(*i, *i), m(*j, *j));
                if d.is_finite() && a.is_finite() && b.is_finite() {
                    s.steps.push(t);
                    s.values.push(gram_cosine(d, a, b));
                }
            }
            for (i, s) in self.gram_norm.iter_mut().enumerate() {
                if m(i, i).is_finite() {
                    s.steps.push(t);
                    s.values.push(m(i, i).max(0.0).sqrt());
                }
            }
        }
        if let Some((tier, w)) = p.collapse {
            self.collapse[tier].steps.push(t);
            self.collapse[tier].values.push(w);
        }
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
            .chain(&self.g_tier)
            .chain(self.gram_cos.iter().map(|(_, _, s)| s))
            .chain(&self.gram_norm)
            .chain(&self.collapse);
        for s in all.filter(|s| !s.steps.is_empty()) {
            let time = TimeColumn::new_sequence(TRAIN_STEP_TIMELINE, s.steps.iter().copied());
            let col = a::Scalars::new(s.values.iter().copied()).columns_of_unit_batches()?;
            rec.send_columns(s.path.clone(), [time], col)?;
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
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

    /// Every scalar series in `.rrd` bytes: entity path → values in logged order.
    pub(crate) fn scalars(bytes: &[u8]) -> std::collections::BTreeMap<String, Vec<f64>> {
        use rerun::Component as _;
        let mut out = std::collections::BTreeMap::<String, Vec<f64>>::new();
        for msg in re_log_encoding::decoder::decode_bytes(bytes).unwrap() {
            if let rerun::log::LogMsg::ArrowMsg(_, arrow) = msg {
                let chunk = rerun::log::Chunk::from_arrow_msg(&arrow).unwrap();
                let values: Vec<f64> = chunk
                    .iter_slices::<f64>(rerun::components::Scalar::name())
                    .flat_map(|s| s.to_vec())
                    .collect();
                if !values.is_empty() {
                    out.entry(chunk.entity_path().to_string())
                        .or_default()
                        .extend(values);
                }
            }
        }
        out
    }

    #[test]
    fn the_gram_rows_become_cosine_and_norm_series() {
        let mut r = TrainingRecorder::new(meta()).unwrap();
        r.push(&TrainingPoint {
            train_step: 0,
            w_tier: vec![0.5, 0.5],
            ..Default::default()
        })
        .unwrap();
        // |g_teleop| = 2, |g_play| = 3, <g_teleop, g_play> = -3: cosine -3 / 6 = -0.5 by hand.
        r.push(&TrainingPoint {
            train_step: 100,
            gram: vec![4.0, -3.0, -3.0, 9.0],
            ..Default::default()
        })
        .unwrap();
        // A cross Gram's diagonal can be <= 0: norm 0, cosine 0. Collapse onto play at 200.
        r.push(&TrainingPoint {
            train_step: 200,
            gram: vec![-1.0, 0.5, 0.5, 1.0],
            collapse: Some((1, 0.97)),
            ..Default::default()
        })
        .unwrap();
        let got = scalars(&r.to_rrd_bytes(Path::new("x.rrd")).unwrap());
        assert_eq!(got["/train/gram/cos/teleop_play"], vec![-0.5, 0.0]);
        assert_eq!(got["/train/gram/norm/teleop"], vec![2.0, 0.0]);
        assert_eq!(got["/train/gram/norm/play"], vec![3.0, 1.0]);
        assert_eq!(got["/train/collapse/play"], vec![0.97]);
        assert!(!got.contains_key("/train/collapse/teleop"));
        assert_eq!(got["/train/w_tier/teleop"], vec![0.5]);
        // A Gram of the wrong size names the field.
        let e = r
            .push(&TrainingPoint {
                train_step: 300,
                gram: vec![1.0; 3],
                ..Default::default()
            })
            .unwrap_err();
        assert!(e.to_string().contains("gram"), "{e}");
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
                ..Default::default()
            })
            .unwrap();
        }
        let bytes = r.to_rrd_bytes(Path::new("x.rrd")).unwrap();
        assert_eq!(&bytes[..4], b"RRF2", "rrd magic");
    }
}
