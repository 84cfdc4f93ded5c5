//! Cost of recording: the same synthetic episode loop with and without an [`EpisodeRecorder`]
//! (buffering every step and writing the `.rrd` at the end). For `bench perf`; not a unit test.
use super::{EpisodeMeta, EpisodeRecorder, GeomKind, SceneBody, SceneDescription, SceneGeom};
use super::{StepFrame, SCENE_VERSION};
use crate::errors::{BenchError, Result};
use std::hint::black_box;
use std::sync::Arc;
use std::time::Instant;

/// Bodies (one box each) in the synthetic scene, about a robosuite arm plus objects.
pub const SYNTHETIC_BODIES: usize = 20;
/// Action dimension of the synthetic episode (robosuite OSC_POSE + gripper).
pub const SYNTHETIC_ACTION_DIM: usize = 7;

/// `bodies` boxes, body `i` named `box<i>`, 5 cm cubes of varying colour.
pub fn synthetic_scene(bodies: usize) -> SceneDescription {
    SceneDescription {
        version: SCENE_VERSION,
        bodies: (0..bodies)
            .map(|i| SceneBody {
                id: i as i64 + 1,
                name: format!("box{i}"),
            })
            .collect(),
        geoms: (0..bodies)
            .map(|i| SceneGeom {
                name: format!("geom{i}"),
                kind: GeomKind::Box,
                body: i,
                size: [0.025; 3],
                rgba: [i as f64 / bodies.max(1) as f64, 0.4, 0.8, 1.0],
                pos: [0.0; 3],
                quat: [1.0, 0.0, 0.0, 0.0],
                mesh: None,
            })
            .collect(),
        meshes: Vec::new(),
    }
}

/// Fills `f` for `step`: body `i` circles at radius 0.1 + 0.02 i, turning about z; the eef
/// follows body 0; rewards, progress and success rise with the step.
pub fn synthetic_frame(step: usize, bodies: usize, steps: usize, f: &mut StepFrame) {
    let t = step as f64 * 0.05;
    f.sim_time = t;
    f.body_pos.clear();
    f.body_quat.clear();
    for i in 0..bodies {
        let r = 0.1 + 0.02 * i as f64;
        let a = t + i as f64;
        f.body_pos
            .extend_from_slice(&[r * a.cos(), r * a.sin(), 0.05 * i as f64]);
        f.body_quat
            .extend_from_slice(&[(a / 2.0).cos(), 0.0, 0.0, (a / 2.0).sin()]);
    }
    f.eef_pos.clear();
    f.eef_pos
        .extend_from_slice(&f.body_pos[..3.min(f.body_pos.len())]);
    f.eef_pos.resize(3, 0.0);
    f.action.clear();
    f.action
        .extend((0..SYNTHETIC_ACTION_DIM).map(|d| (t + d as f64).sin()));
    f.gripper = if step * 2 < steps { -1.0 } else { 1.0 };
    f.progress = step as f64 / steps.max(1) as f64;
    f.reward = f.progress;
    f.success = step + 1 == steps;
}

/// Seconds for `steps` synthetic steps with recording (buffer every step, write one `.rrd` into a
/// temporary folder) and without; returns `(secs_with, secs_without)`.
pub fn overhead(steps: usize) -> Result<(f64, f64)> {
    overhead_with_scene(Arc::new(synthetic_scene(SYNTHETIC_BODIES)), steps)
}

/// [`overhead`] with a given scene (e.g. a real task's, from `envs.scene.scene_json`): its bodies
/// move along synthetic paths, so the static scene's share of the write cost is included.
pub fn overhead_with_scene(scene: Arc<SceneDescription>, steps: usize) -> Result<(f64, f64)> {
    if steps == 0 {
        return Err(BenchError::invalid("steps", "must be at least 1"));
    }
    let bodies = scene.bodies.len();
    let dir = std::env::temp_dir().join(format!("pyramidbench-rec-perf-{}", std::process::id()));
    let path = dir.join("overhead.rrd");
    let mut frame = StepFrame::default();

    let start = Instant::now();
    for i in 0..steps {
        synthetic_frame(i, bodies, steps, &mut frame);
        black_box(&frame);
    }
    let without = start.elapsed().as_secs_f64();

    let start = Instant::now();
    let meta = EpisodeMeta {
        task: "synthetic".into(),
        robot: "none".into(),
        method: "perf".into(),
        seed: 0,
        trial: 0,
    };
    let mut rec = EpisodeRecorder::new(meta, scene, steps);
    for i in 0..steps {
        synthetic_frame(i, bodies, steps, &mut frame);
        black_box(&frame);
        rec.push(&frame)?;
    }
    let written = rec.write(&path, None);
    let with = start.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    written?;
    Ok((with, without))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn synthetic_frames_fit_the_synthetic_scene_and_overhead_runs() {
        let scene = Arc::new(synthetic_scene(3));
        let mut rec = EpisodeRecorder::new(EpisodeMeta::default(), scene.clone(), 4);
        let mut f = StepFrame::default();
        for i in 0..4 {
            synthetic_frame(i, 3, 4, &mut f);
            rec.push(&f).unwrap();
        }
        assert!(rec.succeeded());
        // body 1 at the last step (t = 0.15): radius 0.12, angle t + 1 rad
        assert!((f.body_pos[3] - 0.12 * (0.15f64 + 1.0).cos()).abs() < 1e-12);
        let (with, without) = overhead_with_scene(scene, 10).unwrap();
        assert!(with > 0.0 && without >= 0.0);
        assert!(overhead(0).is_err());
    }
}
