//! Recordings written by `pyramidbench::recording` pass the viewer's own `rerun rrd verify`
//! (the venv's rerun-sdk CLI), and a corrupted file does not.
//!
//! The CLI is `$PYRAMIDBENCH_VENV/bin/rerun` or `<project root>/.venv/bin/rerun`; without it the
//! tests print why and pass (there is nothing to verify against).
use pyramidbench::recording::{
    EpisodeMeta, EpisodeRecorder, SceneDescription, StepFrame, TrainingMeta, TrainingPoint,
    TrainingRecorder,
};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;

fn rerun_cli() -> Option<PathBuf> {
    let venv = pyramidbench::paths::venv_dir(&pyramidbench::paths::project_root().unwrap());
    let cli = venv.join("bin").join("rerun");
    if cli.is_file() {
        Some(cli)
    } else {
        eprintln!(
            "SKIPPED: no rerun CLI at {} (set PYRAMIDBENCH_VENV to a venv with rerun-sdk 0.23)",
            cli.display()
        );
        None
    }
}

fn rerun(cli: &Path, home: &Path, args: &[&str]) -> Output {
    Command::new(cli)
        .args(args)
        .env("XDG_CONFIG_HOME", home.join("config"))
        .env("XDG_DATA_HOME", home.join("data"))
        .env("XDG_CACHE_HOME", home.join("cache"))
        .env("HOME", home)
        .output()
        .expect("the rerun CLI runs")
}

fn verify(cli: &Path, home: &Path, file: &Path) -> Output {
    rerun(cli, home, &["rrd", "verify", &file.to_string_lossy()])
}

/// Three boxes (one a floor-fixed box on the world body), a sphere, a capsule, a cylinder and a
/// tetrahedron mesh, in the JSON form `envs/scene.py` writes.
const SCENE: &str = r#"{"version":1,
 "bodies":[{"id":0,"name":"world"},{"id":1,"name":"cube_a"},{"id":2,"name":"cube_b"}],
 "geoms":[
  {"name":"floor","type":"plane","body":0,"size":[0,0,0.1],"rgba":[0.3,0.3,0.3,1],"pos":[0,0,0],"quat":[1,0,0,0],"mesh":null},
  {"name":"table","type":"box","body":0,"size":[0.4,0.4,0.02],"rgba":[0.6,0.4,0.2,1],"pos":[0,0,0.4],"quat":[1,0,0,0],"mesh":null},
  {"name":"a","type":"box","body":1,"size":[0.02,0.02,0.02],"rgba":[1,0,0,1],"pos":[0,0,0],"quat":[1,0,0,0],"mesh":null},
  {"name":"a_ball","type":"sphere","body":1,"size":[0.01,0,0],"rgba":[1,1,0,1],"pos":[0,0,0.03],"quat":[1,0,0,0],"mesh":null},
  {"name":"b","type":"box","body":2,"size":[0.03,0.02,0.01],"rgba":[0,0,1,1],"pos":[0,0,0],"quat":[1,0,0,0],"mesh":null},
  {"name":"b_cap","type":"capsule","body":2,"size":[0.01,0.03,0],"rgba":[0,1,0,1],"pos":[0.05,0,0],"quat":[0.7071068,0,0.7071068,0],"mesh":null},
  {"name":"b_cyl","type":"cylinder","body":2,"size":[0.01,0.02,0],"rgba":[0,1,1,1],"pos":[-0.05,0,0],"quat":[1,0,0,0],"mesh":null},
  {"name":"b_ell","type":"ellipsoid","body":2,"size":[0.01,0.02,0.03],"rgba":[1,0,1,0.5],"pos":[0,0.05,0],"quat":[1,0,0,0],"mesh":null},
  {"name":"b_tet","type":"mesh","body":2,"size":[0,0,0],"rgba":[0.9,0.9,0.9,1],"pos":[0,-0.05,0],"quat":[1,0,0,0],"mesh":0}],
 "meshes":[{"name":"tetra","vertices":[0,0,0, 0.02,0,0, 0,0.02,0, 0,0,0.02],"faces":[0,2,1, 0,1,3, 0,3,2, 1,2,3]}]}"#;

fn synthetic_episode(steps: usize) -> EpisodeRecorder {
    let scene = Arc::new(SceneDescription::from_json(SCENE).expect("scene parses"));
    let meta = EpisodeMeta {
        task: "lift".into(),
        robot: "Panda".into(),
        method: "pyramidmix".into(),
        seed: 7,
        trial: 3,
    };
    let mut rec = EpisodeRecorder::new(meta, scene, steps);
    let mut f = StepFrame::default();
    for i in 0..steps {
        let t = i as f64 * 0.05;
        let z = 0.44 + 0.002 * i as f64;
        // world fixed; cube_a rises; cube_b slides along x and turns about z
        f.sim_time = t;
        f.body_pos = vec![0.0, 0.0, 0.0, 0.0, 0.0, z, 0.1 + 0.01 * t, 0.1, 0.43];
        let (c, s) = ((t / 2.0).cos(), (t / 2.0).sin());
        f.body_quat = vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, c, 0.0, 0.0, s];
        f.eef_pos = vec![0.0, 0.0, z + 0.05];
        f.action = (0..7).map(|d| (t + d as f64).sin()).collect();
        f.gripper = if i < steps / 2 { -1.0 } else { 1.0 };
        f.reward = if i + 5 >= steps { 1.0 } else { 0.0 };
        f.progress = i as f64 / (steps - 1) as f64;
        f.success = i + 5 >= steps;
        rec.push(&f).expect("frame has the scene's shape");
    }
    rec
}

#[test]
fn episode_recording_passes_rrd_verify_and_corruption_fails() {
    let Some(cli) = rerun_cli() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec/episode.rrd");
    let rec = synthetic_episode(60);
    let summary = rec.write(&path, None).expect("episode written");
    assert_eq!(summary.steps, 60);
    assert!(summary.success);
    assert_eq!(summary.episode_return, 5.0);
    assert_eq!(summary.bytes, std::fs::metadata(&path).unwrap().len());
    let left: Vec<_> = std::fs::read_dir(path.parent().unwrap()).unwrap().collect();
    assert_eq!(left.len(), 1, "only the .rrd, no temporary file");

    let ok = verify(&cli, dir.path(), &path);
    assert!(
        ok.status.success(),
        "rrd verify failed: {}",
        String::from_utf8_lossy(&ok.stderr)
    );

    // what the viewer will find in it: every entity the docs promise
    let printed = rerun(&cli, dir.path(), &["rrd", "print", &path.to_string_lossy()]);
    let text = String::from_utf8_lossy(&printed.stdout).to_string()
        + &String::from_utf8_lossy(&printed.stderr);
    for entity in [
        "/world/scene/cube_b",
        "/world/scene/cube_b/b_tet",
        "/world/scene/world/floor",
        "/world/eef/path",
        "/world/eef/position",
        "/plots/action/6",
        "/plots/gripper",
        "/plots/progress",
        "/plots/success",
        "/log/episode",
        "/__properties/recording", // the recording's name (its trial identity)
    ] {
        assert!(
            text.contains(entity),
            "{entity} missing from rrd print:\n{text}"
        );
    }
    // one chunk of all 60 steps per moving entity (send_columns), the fixed world body static
    let rows = |entity: &str| -> Vec<String> {
        text.lines()
            .filter(|l| l.ends_with(']') && l.contains(&format!(" - {entity} - ")))
            .filter_map(|l| {
                l.split(" with ")
                    .nth(1)?
                    .split(' ')
                    .next()
                    .map(str::to_owned)
            })
            .collect()
    };
    for moving in [
        "/world/scene/cube_a",
        "/world/scene/cube_b",
        "/plots/action/0",
    ] {
        assert!(
            rows(moving).contains(&"60".to_owned()),
            "{moving}: {:?}",
            rows(moving)
        );
    }
    let world = rows("/world/scene/world");
    assert!(
        !world.is_empty() && world.iter().all(|r| r == "1"),
        "{world:?}"
    );

    // garbage in the middle of the file: decoding must fail
    let mut bytes = std::fs::read(&path).unwrap();
    let mid = bytes.len() / 2;
    for b in &mut bytes[mid..mid + 64] {
        *b ^= 0xA5;
    }
    let bad = dir.path().join("corrupt.rrd");
    std::fs::write(&bad, &bytes).unwrap();
    let out = verify(&cli, dir.path(), &bad);
    assert!(
        !out.status.success(),
        "rrd verify accepted a corrupted file"
    );
    // (a file cut short still verifies: rerun reads it as a stream that ended early, which is why
    // the recorder writes atomically)
}

#[test]
fn training_recording_passes_rrd_verify() {
    let Some(cli) = rerun_cli() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("train.rrd");
    let mut rec = TrainingRecorder::new(TrainingMeta {
        method: "pyramidmix".into(),
        seed: 1,
        label: "smoke".into(),
        tiers: vec!["teleop".into(), "play".into(), "sim".into()],
        datasets: vec!["d0".into(), "d1".into(), "d2".into(), "d3".into()],
    })
    .unwrap();
    for t in 0..50i64 {
        let x = t as f64 / 50.0;
        let w = [0.5 + 0.2 * x, 0.3, 0.2 - 0.2 * x];
        rec.push(&TrainingPoint {
            train_step: t * 10,
            loss: Some(2.0 * (-x).exp()),
            w_tier: w.to_vec(),
            w_dataset: vec![w[0], w[1], w[2] / 2.0, w[2] / 2.0],
            g_tier: if t % 5 == 0 {
                vec![0.9, 0.4 - x, -0.2]
            } else {
                vec![]
            },
            gram: if t % 5 == 0 {
                vec![1.0, 0.5, 0.0, 0.5, 4.0, 0.1, 0.0, 0.1, 2.0]
            } else {
                vec![]
            },
            collapse: (t == 40).then_some((0, 0.96)),
        })
        .unwrap();
    }
    let bytes = rec.write(&path).unwrap();
    assert_eq!(bytes, std::fs::metadata(&path).unwrap().len());
    let ok = verify(&cli, dir.path(), &path);
    assert!(
        ok.status.success(),
        "rrd verify failed: {}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let printed = rerun(&cli, dir.path(), &["rrd", "print", &path.to_string_lossy()]);
    let text = String::from_utf8_lossy(&printed.stdout).to_string()
        + &String::from_utf8_lossy(&printed.stderr);
    for entity in [
        "/train/loss",
        "/train/w_tier/teleop",
        "/train/w_dataset/d3",
        "/train/g_tier/sim",
        "/train/gram/cos/teleop_play",
        "/train/gram/norm/sim",
        "/train/collapse/teleop",
    ] {
        assert!(
            text.contains(entity),
            "{entity} missing from rrd print:\n{text}"
        );
    }
}

#[test]
fn mismatched_frames_are_rejected_with_the_culprit() {
    let scene = Arc::new(SceneDescription::from_json(SCENE).unwrap());
    let mut rec = EpisodeRecorder::new(EpisodeMeta::default(), scene, 1);
    let f = StepFrame {
        body_pos: vec![0.0; 6],
        body_quat: vec![0.0; 12],
        eef_pos: vec![0.0; 3],
        ..Default::default()
    };
    let e = rec.push(&f).unwrap_err().to_string();
    assert!(
        e.contains("step 0 body_pos") && e.contains("expected 9"),
        "{e}"
    );
    assert!(rec.is_empty());
    assert!(rec.write(Path::new("/nonexistent/x.rrd"), None).is_err());
}

/// `x.y.z` of the first token of `text` that is a version number.
fn version_in(text: &str) -> Option<[u8; 3]> {
    text.split_whitespace().find_map(|tok| {
        let parts: Vec<u8> = tok
            .trim_start_matches('v')
            .split('.')
            .map(|p| p.parse().ok())
            .collect::<Option<_>>()?;
        <[u8; 3]>::try_from(parts).ok()
    })
}

/// A user opening our recordings with the viewer the lock installs gets no version warning: the
/// writer version in the file's header (bytes 4..8 after the `RRF2` magic: major, minor, patch)
/// is the version of the venv's rerun CLI (`rerun --version`) and of its Python SDK
/// (`rerun.__version__`), the SDK reads the recording back (`rerun.dataframe.load_recording`), and
/// neither the viewer's decoder (`rerun rrd print`) nor the SDK says "newer than the local Rerun
/// version".
#[test]
fn recordings_carry_the_viewers_version_and_open_without_a_version_warning() {
    let Some(cli) = rerun_cli() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode.rrd");
    synthetic_episode(12)
        .write(&path, None)
        .expect("episode written");
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..4], b"RRF2", "not an rrd file");
    let written = [bytes[4], bytes[5], bytes[6]];

    let v = rerun(&cli, dir.path(), &["--version"]);
    let v_text = String::from_utf8_lossy(&v.stdout).to_string();
    let viewer = version_in(&v_text).unwrap_or_else(|| panic!("no version in {v_text:?}"));
    assert_eq!(
        written, viewer,
        "the file was written by rerun {written:?}, the venv's viewer is {viewer:?} ({v_text})"
    );

    let printed = rerun(&cli, dir.path(), &["rrd", "print", &path.to_string_lossy()]);
    let all = String::from_utf8_lossy(&printed.stdout).to_string()
        + &String::from_utf8_lossy(&printed.stderr);
    assert!(printed.status.success(), "{all}");
    assert!(!all.contains("newer than the local"), "{all}");

    let python = cli.with_file_name("python");
    let script = "import sys, rerun as rr\n\
                  rec = rr.dataframe.load_recording(sys.argv[1])\n\
                  print(rr.__version__, rec.application_id())\n";
    let out = Command::new(&python)
        .args(["-c", script, &path.to_string_lossy()])
        .env("HOME", dir.path())
        .output()
        .expect("the venv's python runs");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout).to_string(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    );
    assert!(out.status.success(), "{stderr}");
    let sdk = version_in(&stdout).unwrap_or_else(|| panic!("no version in {stdout:?}"));
    assert_eq!(written, sdk, "file {written:?}, Python SDK {stdout}");
    assert!(stdout.contains("pyramidbench"), "application id: {stdout}");
    assert!(!stderr.contains("newer than the local"), "{stderr}");
}

/// With the folder's `episode.rbl` (written by `envs.recording_blueprint`, as `bench run` does
/// before recording), the episode recording carries that layout inside: a blueprint store with
/// the promised views, so `rerun TRIAL.rrd` alone opens with it; without one, none.
#[test]
fn an_episode_recording_carries_its_folders_blueprint_inside() {
    let Some(cli) = rerun_cli() else { return };
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("recordings");
    let root = pyramidbench::paths::project_root().unwrap();
    let python = pyramidbench::paths::venv_dir(&root).join("bin/python");
    let made = Command::new(&python)
        .current_dir(&root)
        .args([
            "-c",
            "import sys; from envs import recording_blueprint as b; b.save(sys.argv[1])",
        ])
        .arg(folder.join(pyramidbench::recording::BLUEPRINT_FILE))
        .output()
        .expect("the venv's python runs");
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    let with = folder.join("with.rrd");
    synthetic_episode(20).write(&with, None).unwrap();
    let bare_dir = dir.path().join("bare");
    let bare = bare_dir.join("bare.rrd");
    synthetic_episode(20).write(&bare, None).unwrap();
    let print = |p: &Path| {
        let o = rerun(
            &cli,
            dir.path(),
            &["rrd", "print", "-vvv", &p.to_string_lossy()],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr)
    };
    let text = print(&with);
    assert!(
        text.contains("Blueprint"),
        "no blueprint store in the recording"
    );
    for view in [
        "robot + table",
        "actions",
        "gripper",
        "reward / progress",
        "/world/scene/world/**",
    ] {
        assert!(
            text.contains(view),
            "{view} missing from the embedded blueprint"
        );
    }
    assert!(
        text.contains("/world/eef/path"),
        "the recording itself is still there"
    );
    assert!(verify(&cli, dir.path(), &with).status.success());
    assert!(
        !print(&bare).contains("Blueprint"),
        "no blueprint file, no blueprint"
    );
}

fn threads_of_this_process() -> usize {
    std::fs::read_dir("/proc/self/task").unwrap().count()
}

/// Writing a recording leaves no thread behind: rerun's memory sink holds its own stream (a
/// reference cycle), which used to keep 2 threads per recorded trial alive for the life of the
/// worker. 20 recordings would leave 40; other tests of this binary running meanwhile start at
/// most a few threads of their own.
#[test]
fn writing_recordings_leaves_no_thread_behind() {
    let dir = tempfile::tempdir().unwrap();
    let before = threads_of_this_process();
    for i in 0..20 {
        synthetic_episode(10)
            .write(&dir.path().join(format!("e{i}.rrd")), None)
            .unwrap();
    }
    let after = threads_of_this_process();
    assert!(
        after < before + 8,
        "{before} threads before 20 recordings, {after} after"
    );
}
