//! The few MuJoCo C functions the control step calls, bound to the locked wheel's library.
//! `build.rs` checks each prototype against that wheel's `mujoco.h` and links its
//! `libmujoco.so.X.Y.Z`; [`check_version`] compares the library's `mj_version()` with the header.
//! `mjModel` / `mjData` stay opaque: the arrays the controller reads and writes are passed in as
//! the pointers that the mujoco Python bindings expose, so no struct layout is assumed here.
use std::os::raw::c_int;

/// `mjModel` (opaque).
#[repr(C)]
pub struct MjModel {
    _private: [u8; 0],
}

/// `mjData` (opaque).
#[repr(C)]
pub struct MjData {
    _private: [u8; 0],
}

extern "C" {
    pub fn mj_step(m: *const MjModel, d: *mut MjData);
    pub fn mj_step1(m: *const MjModel, d: *mut MjData);
    pub fn mj_step2(m: *const MjModel, d: *mut MjData);
    pub fn mj_jacSite(
        m: *const MjModel,
        d: *const MjData,
        jacp: *mut f64,
        jacr: *mut f64,
        site: c_int,
    );
    pub fn mj_fullM(m: *const MjModel, dst: *mut f64, mass: *const f64);
    pub fn mj_version() -> c_int;
}

/// `mjVERSION_HEADER` of the header this crate was built against.
pub const HEADER_VERSION: i32 = parse_version(env!("PBN_MJ_VERSION_HEADER"));
/// The file name of the library this crate links (e.g. `libmujoco.so.3.3.0`).
pub const LIBRARY: &str = env!("PBN_MUJOCO_LIB");

const fn parse_version(s: &str) -> i32 {
    let b = s.as_bytes();
    let mut v = 0i32;
    let mut i = 0;
    while i < b.len() {
        v = v * 10 + (b[i] - b'0') as i32;
        i += 1;
    }
    v
}

/// The running library's version, or an error naming both versions.
pub fn check_version() -> Result<i32, String> {
    // SAFETY: mj_version takes no arguments and only returns a constant.
    let lib = unsafe { mj_version() };
    if lib == HEADER_VERSION {
        Ok(lib)
    } else {
        Err(format!(
            "MuJoCo library version {lib} differs from the headers the native control step was built against ({HEADER_VERSION}): rebuild it (scripts/setup)"
        ))
    }
}
