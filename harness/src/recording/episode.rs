//! One recorded episode: buffered in memory step by step, written as one `.rrd` at its end with
//! one `send_columns` call per entity (per-step logging cost ~20% of loop throughput).
use super::scene::{f32x3, SceneDescription};
use super::{new_stream, rrd_err, write_rrd};
use crate::errors::{BenchError, Result};
use rerun::{archetypes as a, EntityPath, RecordingStream, RecordingStreamResult, TimeColumn};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Timeline of control steps (0, 1, ...), sequence type.
pub const STEP_TIMELINE: &str = "step";
/// Timeline of simulated time, duration type (seconds).
pub const SIM_TIME_TIMELINE: &str = "sim_time";

/// What the episode was: shown in the recording's text log and used as its recording id.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMeta {
    pub task: String,
    pub robot: String,
    pub method: String,
    pub seed: u64,
    pub trial: u64,
}

impl EpisodeMeta {
    fn recording_id(&self) -> String {
        format!(
            "{}-{}-{}-seed{}-trial{}",
            self.method, self.task, self.robot, self.seed, self.trial
        )
    }
}

/// One control step, as the episode loop fills it (reuse one value across steps).
///
/// `body_pos`: flat x, y, z per scene body (`3 * bodies`), `body_quat`: flat w, x, y, z per body
/// (`4 * bodies`), both in the order of [`SceneDescription::bodies`] (`envs.scene.BodyPoser`);
/// `eef_pos`: 3 values; `action`: the same length every step.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StepFrame {
    pub sim_time: f64,
    pub body_pos: Vec<f64>,
    pub body_quat: Vec<f64>,
    pub eef_pos: Vec<f64>,
    pub action: Vec<f64>,
    pub gripper: f64,
    pub reward: f64,
    pub progress: f64,
    pub success: bool,
}

/// What [`EpisodeRecorder::write`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    pub path: PathBuf,
    pub bytes: u64,
    pub steps: usize,
    pub success: bool,
    pub episode_return: f64,
}

/// Buffers one episode column by column; [`EpisodeRecorder::write`] writes one `.rrd`.
#[derive(Debug, Clone)]
pub struct EpisodeRecorder {
    meta: EpisodeMeta,
    scene: Arc<SceneDescription>,
    action_dim: Option<usize>,
    sim_time: Vec<f64>,
    body_pos: Vec<f64>,
    body_quat: Vec<f64>,
    eef_pos: Vec<f64>,
    action: Vec<f64>,
    gripper: Vec<f64>,
    reward: Vec<f64>,
    progress: Vec<f64>,
    success: Vec<bool>,
}

impl EpisodeRecorder {
    /// An empty recorder; `expected_steps` only reserves memory.
    pub fn new(meta: EpisodeMeta, scene: Arc<SceneDescription>, expected_steps: usize) -> Self {
        let nb = scene.bodies.len();
        EpisodeRecorder {
            meta,
            scene,
            action_dim: None,
            sim_time: Vec::with_capacity(expected_steps),
            body_pos: Vec::with_capacity(expected_steps * 3 * nb),
            body_quat: Vec::with_capacity(expected_steps * 4 * nb),
            eef_pos: Vec::with_capacity(expected_steps * 3),
            action: Vec::with_capacity(expected_steps * 8),
            gripper: Vec::with_capacity(expected_steps),
            reward: Vec::with_capacity(expected_steps),
            progress: Vec::with_capacity(expected_steps),
            success: Vec::with_capacity(expected_steps),
        }
    }

    /// Steps buffered so far.
    pub fn len(&self) -> usize {
        self.sim_time.len()
    }

    pub fn is_empty(&self) -> bool {
        self.sim_time.is_empty()
    }

    /// Appends one step (copied); array lengths are checked against the scene and the first step.
    pub fn push(&mut self, f: &StepFrame) -> Result<()> {
        let nb = self.scene.bodies.len();
        let step = self.len();
        let check = |what: &str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(BenchError::invalid(
                    format!("recording step {step} {what}"),
                    format!("{got} values, expected {want}"),
                ))
            }
        };
        check("body_pos", f.body_pos.len(), 3 * nb)?;
        check("body_quat", f.body_quat.len(), 4 * nb)?;
        check("eef_pos", f.eef_pos.len(), 3)?;
        let dim = *self.action_dim.get_or_insert(f.action.len());
        check("action", f.action.len(), dim)?;
        self.sim_time.push(f.sim_time);
        self.body_pos.extend_from_slice(&f.body_pos);
        self.body_quat.extend_from_slice(&f.body_quat);
        self.eef_pos.extend_from_slice(&f.eef_pos);
        self.action.extend_from_slice(&f.action);
        self.gripper.push(f.gripper);
        self.reward.push(f.reward);
        self.progress.push(f.progress);
        self.success.push(f.success);
        Ok(())
    }

    /// Whether any step reported success.
    pub fn succeeded(&self) -> bool {
        self.success.iter().any(|&s| s)
    }

    /// Sum of rewards.
    pub fn episode_return(&self) -> f64 {
        self.reward.iter().sum()
    }

    /// Writes the episode to `path` atomically (temp file, then rename). `failure` (e.g. a
    /// simulator error or "timeout") goes into the text log.
    pub fn write(&self, path: &Path, failure: Option<&str>) -> Result<EpisodeSummary> {
        let bytes = self.to_rrd_bytes(path, failure)?;
        write_rrd(path, &bytes)?;
        Ok(EpisodeSummary {
            path: path.to_path_buf(),
            bytes: bytes.len() as u64,
            steps: self.len(),
            success: self.succeeded(),
            episode_return: self.episode_return(),
        })
    }

    /// The `.rrd` bytes of the episode (`path` only names the culprit in errors).
    pub fn to_rrd_bytes(&self, path: &Path, failure: Option<&str>) -> Result<Vec<u8>> {
        if self.is_empty() {
            return Err(BenchError::invalid(
                format!("recording {}", path.display()),
                "episode has no steps",
            ));
        }
        let (rec, storage) = new_stream(&self.meta.recording_id(), path)?;
        if let Some(blueprint) = super::blueprint_next_to(path)? {
            super::send_default_blueprint(&rec, blueprint);
        }
        self.log_all(&rec, failure).map_err(|e| rrd_err(path, e))?;
        super::finish(rec, storage, path)
    }

    fn times(&self) -> [TimeColumn; 2] {
        [
            TimeColumn::new_sequence(STEP_TIMELINE, 0..self.len() as i64),
            TimeColumn::new_duration_secs(SIM_TIME_TIMELINE, self.sim_time.iter().copied()),
        ]
    }

    fn log_all(&self, rec: &RecordingStream, failure: Option<&str>) -> RecordingStreamResult<()> {
        rec.log_static("world", &a::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        self.scene.log_static(rec)?;
        self.log_bodies(rec)?;
        self.log_eef(rec)?;
        self.log_scalars(rec)?;
        self.log_text(rec, failure)
    }

    fn log_bodies(&self, rec: &RecordingStream) -> RecordingStreamResult<()> {
        let nb = self.scene.bodies.len();
        let n = self.len();
        for (b, path) in self.scene.body_paths().into_iter().enumerate() {
            let pos = |i: usize| {
                let o = i * 3 * nb + 3 * b;
                [self.body_pos[o], self.body_pos[o + 1], self.body_pos[o + 2]]
            };
            let quat = |i: usize| {
                let o = i * 4 * nb + 4 * b;
                let q = &self.body_quat[o..o + 4];
                rerun::Quaternion::from_wxyz([q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32])
            };
            let fixed = (1..n).all(|i| pos(i) == pos(0) && quat(i) == quat(0));
            if fixed {
                let t = a::Transform3D::from_translation(f32x3(pos(0))).with_quaternion(quat(0));
                rec.log_static(path, &t)?;
                continue;
            }
            let t = a::Transform3D::update_fields()
                .with_many_translation((0..n).map(|i| f32x3(pos(i))))
                .with_many_quaternion((0..n).map(quat));
            rec.send_columns(path, self.times(), t.columns_of_unit_batches()?)?;
        }
        Ok(())
    }

    fn log_eef(&self, rec: &RecordingStream) -> RecordingStreamResult<()> {
        let pts: Vec<[f32; 3]> = self
            .eef_pos
            .chunks_exact(3)
            .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
            .collect();
        let n = pts.len();
        rec.log_static(
            "world/eef/path",
            &a::LineStrips3D::new([pts.clone()])
                .with_radii([0.002])
                .with_colors([rerun::Color::from_rgb(255, 170, 0)]),
        )?;
        let now = a::Points3D::update_fields()
            .with_positions(pts)
            .with_radii(vec![0.012; n])
            .with_colors(vec![rerun::Color::from_rgb(255, 60, 0); n]);
        rec.send_columns(
            "world/eef/position",
            self.times(),
            now.columns_of_unit_batches()?,
        )
    }

    fn scalar_column(
        &self,
        rec: &RecordingStream,
        path: EntityPath,
        values: impl IntoIterator<Item = f64>,
    ) -> RecordingStreamResult<()> {
        let s = a::Scalars::new(values);
        rec.send_columns(path, self.times(), s.columns_of_unit_batches()?)
    }

    fn log_scalars(&self, rec: &RecordingStream) -> RecordingStreamResult<()> {
        let dim = self.action_dim.unwrap_or(0);
        for d in 0..dim {
            let path = EntityPath::new(vec!["plots".into(), "action".into(), d.to_string().into()]);
            let col = self.action.iter().skip(d).step_by(dim).copied();
            self.scalar_column(rec, path, col)?;
        }
        let mut ret = 0.0;
        let cumulative = self.reward.iter().map(|r| {
            ret += r;
            ret
        });
        let cumulative: Vec<f64> = cumulative.collect();
        let success = self.success.iter().map(|&s| f64::from(u8::from(s)));
        self.scalar_column(rec, "plots/gripper".into(), self.gripper.iter().copied())?;
        self.scalar_column(rec, "plots/reward".into(), self.reward.iter().copied())?;
        self.scalar_column(rec, "plots/return".into(), cumulative)?;
        self.scalar_column(rec, "plots/progress".into(), self.progress.iter().copied())?;
        self.scalar_column(rec, "plots/success".into(), success)
    }

    fn log_text(&self, rec: &RecordingStream, failure: Option<&str>) -> RecordingStreamResult<()> {
        let m = &self.meta;
        let header = format!(
            "task={} robot={} method={} seed={} trial={} bodies={} geoms={}",
            m.task,
            m.robot,
            m.method,
            m.seed,
            m.trial,
            self.scene.bodies.len(),
            self.scene.geoms.len()
        );
        let first_success = self.success.iter().position(|&s| s);
        let (outcome, level) = match (first_success, failure) {
            (Some(k), _) => (
                format!("outcome=success at step {k} of {}", self.len()),
                rerun::TextLogLevel::INFO,
            ),
            (None, Some(reason)) => (
                format!("outcome=failure ({reason}) after {} steps", self.len()),
                rerun::TextLogLevel::WARN,
            ),
            (None, None) => (
                format!("outcome=failure after {} steps", self.len()),
                rerun::TextLogLevel::WARN,
            ),
        };
        let outcome = format!(
            "{outcome}; return={:.4}; final progress={:.4}",
            self.episode_return(),
            self.progress.last().copied().unwrap_or(0.0)
        );
        let last = self.len() - 1;
        let times = [
            TimeColumn::new_sequence(STEP_TIMELINE, [0, last as i64]),
            TimeColumn::new_duration_secs(
                SIM_TIME_TIMELINE,
                [self.sim_time[0], self.sim_time[last]],
            ),
        ];
        let log = a::TextLog::update_fields()
            .with_many_text([header, outcome])
            .with_many_level([rerun::TextLogLevel::INFO, level]);
        rec.send_columns("log/episode", times, log.columns_of_unit_batches()?)
    }
}
