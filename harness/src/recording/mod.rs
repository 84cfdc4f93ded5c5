//! Rerun recordings (`.rrd`, rerun 0.23 format) of evaluation episodes and training runs.
//!
//! - [`EpisodeRecorder`]: one rollout: the MuJoCo scene ([`SceneDescription`], from
//!   `envs/scene.py`) with its bodies moving over the `step` and `sim_time` timelines, the
//!   end-effector path, actions, gripper, reward, progress, success and a text log.
//! - [`TrainingRecorder`]: one training run: w(t) per tier and per dataset, G_k(t) and the loss
//!   on the `train_step` timeline.
//!
//! Both buffer everything in memory and write one file at the end with one `send_columns` per
//! entity, atomically (temp file, then rename). Open with `.venv/bin/rerun file.rrd`; what each
//! entity holds is in `docs/recordings.md`.
mod episode;
mod scene;
mod training;

pub use episode::{
    EpisodeMeta, EpisodeRecorder, EpisodeSummary, StepFrame, SIM_TIME_TIMELINE, STEP_TIMELINE,
};
pub use scene::{GeomKind, SceneBody, SceneDescription, SceneGeom, SceneMesh, SCENE_VERSION};
/// Every scalar series of `.rrd` bytes (entity path → values), for tests.
#[cfg(test)]
pub(crate) use training::tests::scalars as rrd_scalars;
pub use training::{TrainingMeta, TrainingPoint, TrainingRecorder, TRAIN_STEP_TIMELINE};

use crate::errors::{BenchError, Result};
use std::path::Path;

/// Application id of every recording (the viewer groups recordings by it).
pub const APPLICATION_ID: &str = "pyramidbench";

/// The episode recordings' viewer layout, next to them in their folder (`envs.recording_blueprint`
/// writes it): [`EpisodeRecorder::write`] sends it inside every recording of that folder as the
/// application's default blueprint, so `rerun TRIAL.rrd` alone opens with it.
pub const BLUEPRINT_FILE: &str = "episode.rbl";

/// The blueprint messages of `BLUEPRINT_FILE` next to `path`, if there is one.
fn blueprint_next_to(path: &Path) -> Result<Option<Vec<rerun::log::LogMsg>>> {
    let Some(file) = path.parent().map(|d| d.join(BLUEPRINT_FILE)) else {
        return Ok(None);
    };
    let bytes = match std::fs::read(&file) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(BenchError::io(&file, e)),
    };
    let msgs = re_log_encoding::decoder::decode_bytes(&bytes).map_err(|e| rrd_err(&file, e))?;
    Ok((!msgs.is_empty()).then_some(msgs))
}

/// Sends `blueprint` into `rec` as its application's default layout (the viewer uses it unless
/// the user has an active layout of their own for the application).
fn send_default_blueprint(rec: &rerun::RecordingStream, blueprint: Vec<rerun::log::LogMsg>) {
    if let Some(id) = blueprint.first().map(|m| m.store_id().clone()) {
        let cmd = rerun::external::re_log_types::BlueprintActivationCommand::make_default(id);
        rec.send_blueprint(blueprint, cmd);
    }
}

/// A recording stream into memory, enabled whatever `RERUN` says in the environment; the
/// recording is named by its identity (the viewer's recording list shows it, not `<unknown>`).
fn new_stream(
    recording_id: &str,
    path: &Path,
) -> Result<(rerun::RecordingStream, rerun::sink::MemorySinkStorage)> {
    rerun::RecordingStreamBuilder::new(APPLICATION_ID)
        .recording_id(recording_id)
        .recording_name(recording_id)
        .send_properties(true) // recording_id() turns the properties (the name) off
        .enabled(true)
        .memory()
        .map_err(|e| rrd_err(path, e))
}

/// The encoded bytes of a finished recording. Also ends the stream: rerun's memory sink holds a
/// strong handle to its own stream (a reference cycle), so without the `disconnect` the stream
/// and its two threads (batcher, batcher-to-sink, ticking every few ms) outlived every recording
/// for the life of the worker: 2 threads per recorded trial, measured with `bench eval --record`.
fn finish(
    rec: rerun::RecordingStream,
    storage: rerun::sink::MemorySinkStorage,
    path: &Path,
) -> Result<Vec<u8>> {
    let bytes = storage.drain_as_bytes().map_err(|e| rrd_err(path, e));
    rec.disconnect(); // drops the memory sink and its handle: the cycle is gone
    drop(storage);
    drop(rec); // the last handle: the stream's threads are joined here
    bytes
}

/// A rerun failure while building the recording for `path`.
fn rrd_err(path: &Path, e: impl std::fmt::Display) -> BenchError {
    BenchError::io(path, std::io::Error::other(format!("rerun recording: {e}")))
}

/// Writes the encoded recording atomically.
fn write_rrd(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::paths::write_atomic(path, bytes)
}
