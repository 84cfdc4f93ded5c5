//! Binds the MuJoCo C API of the locked mujoco wheel (the one in the project's venv): checks that
//! every function this crate declares appears with the same prototype in the wheel's own
//! `mujoco.h`, exports the header's `mjVERSION_HEADER` for the run-time `mj_version()` check, and
//! links the wheel's versioned `libmujoco.so.X.Y.Z` (so the process holds one MuJoCo: the dynamic
//! loader matches the soname already loaded by `import mujoco`).
use std::path::{Path, PathBuf};

/// The prototypes `src/mujoco.rs` declares, as they appear in `mujoco.h` (whitespace-normalised).
const PROTOTYPES: &[&str] = &[
    "MJAPI void mj_step(const mjModel* m, mjData* d);",
    "MJAPI void mj_step1(const mjModel* m, mjData* d);",
    "MJAPI void mj_step2(const mjModel* m, mjData* d);",
    "MJAPI void mj_jacSite(const mjModel* m, const mjData* d, mjtNum* jacp, mjtNum* jacr, int site);",
    "MJAPI void mj_fullM(const mjModel* m, mjtNum* dst, const mjtNum* M);",
    "MJAPI int mj_version(void);",
];

fn fail(msg: String) -> ! {
    eprintln!("pyramidbench-native build: {msg}");
    std::process::exit(1)
}

fn mujoco_dir(root: &Path) -> PathBuf {
    if let Ok(d) = std::env::var("PYRAMIDBENCH_MUJOCO_DIR") {
        return PathBuf::from(d);
    }
    let venv = std::env::var("PYRAMIDBENCH_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|_| root.join(".venv"));
    let lib = venv.join("lib");
    let entries = std::fs::read_dir(&lib).unwrap_or_else(|e| {
        fail(format!(
            "no virtual environment at {} ({e}): run scripts/setup first",
            venv.display()
        ))
    });
    for e in entries.flatten() {
        let cand = e.path().join("site-packages").join("mujoco");
        if cand.join("include/mujoco/mujoco.h").is_file() {
            return cand;
        }
    }
    fail(format!(
        "the mujoco wheel is not installed in {} (no site-packages/mujoco/include/mujoco/mujoco.h): run scripts/setup",
        venv.display()
    ))
}

fn normalise(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn main() {
    let manifest =
        PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let root = manifest
        .ancestors()
        .nth(2)
        .map(Path::to_path_buf)
        .unwrap_or_else(|| fail("crate is not at <root>/envs/native".into()));
    let dir = mujoco_dir(&root);
    let header = dir.join("include/mujoco/mujoco.h");
    let text = std::fs::read_to_string(&header)
        .unwrap_or_else(|e| fail(format!("cannot read {}: {e}", header.display())));
    let flat = normalise(&text);
    for p in PROTOTYPES {
        if !flat.contains(&normalise(p)) {
            fail(format!(
                "{} does not declare `{p}`: the locked mujoco changed its API; update src/mujoco.rs",
                header.display()
            ));
        }
    }
    let version = text
        .lines()
        .find_map(|l| l.strip_prefix("#define mjVERSION_HEADER"))
        .map(str::trim)
        .and_then(|v| v.parse::<i32>().ok())
        .unwrap_or_else(|| fail(format!("no mjVERSION_HEADER in {}", header.display())));
    let lib = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| fail(format!("cannot list {}: {e}", dir.display())))
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .find(|n| n.starts_with("libmujoco.so."))
        .unwrap_or_else(|| fail(format!("no libmujoco.so.X.Y.Z in {}", dir.display())));
    println!("cargo:rustc-env=PBN_MJ_VERSION_HEADER={version}");
    println!("cargo:rustc-env=PBN_MUJOCO_LIB={lib}");
    println!("cargo:rustc-link-search=native={}", dir.display());
    println!("cargo:rustc-link-lib=dylib:+verbatim={lib}");
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
    println!("cargo:rerun-if-changed={}", header.display());
    println!("cargo:rerun-if-env-changed=PYRAMIDBENCH_MUJOCO_DIR");
    println!("cargo:rerun-if-env-changed=PYRAMIDBENCH_VENV");
}
