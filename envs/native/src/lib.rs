//! PyramidBench's native control step for robosuite tasks.
//!
//! robosuite 1.5 runs its OSC_POSE controller in Python at each of the 25 substeps of a control
//! step; this crate runs the same controller (see [`osc`]) and MuJoCo's `mj_step1` / `mj_step2`
//! in one call per control step, on the `mjModel` / `mjData` that robosuite itself built. It is a
//! C-ABI shared library loaded by `envs/native_control.py` (ctypes), so the embedded interpreter
//! of `bench` and a plain `python` use the same code. Every function returns 0 on success or a
//! negative code with a message for [`pbn_last_error`].
pub mod linalg;
pub mod mujoco;
pub mod osc;
pub mod rotation;

use std::cell::RefCell;
use std::ffi::{c_char, CString};
use std::os::raw::c_int;

use mujoco::{MjData, MjModel};
use osc::{Arrays, Layout, Osc, Params};

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn set_error(msg: String) -> c_int {
    let c = CString::new(msg.replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = c);
    -1
}

/// The message of the last failed call on this thread (valid until the next failing call).
#[no_mangle]
pub extern "C" fn pbn_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}

/// `mjVERSION_HEADER` of the headers this library was built against.
#[no_mangle]
pub extern "C" fn pbn_header_version() -> c_int {
    mujoco::HEADER_VERSION
}

/// 0 when the loaded MuJoCo library's `mj_version()` equals the header version, else -1.
#[no_mangle]
pub extern "C" fn pbn_check_version() -> c_int {
    match mujoco::check_version() {
        Ok(_) => 0,
        Err(e) => set_error(e),
    }
}

/// A controller for one arm. Returns null on error (see [`pbn_last_error`]).
///
/// # Safety
/// `model` / `data` must be a live `mjModel` / `mjData` pair and `arrays` must describe that
/// pair's buffers; all must outlive the controller.
#[no_mangle]
pub unsafe extern "C" fn pbn_osc_new(
    model: *const MjModel,
    data: *mut MjData,
    arrays: *const Arrays,
    params: *const Params,
    layout: *const Layout,
) -> *mut Osc {
    if let Err(e) = mujoco::check_version() {
        set_error(e);
        return std::ptr::null_mut();
    }
    if arrays.is_null() || params.is_null() || layout.is_null() {
        set_error("null configuration pointer".into());
        return std::ptr::null_mut();
    }
    match Osc::new(model, data, *arrays, *params, *layout) {
        Ok(o) => Box::into_raw(Box::new(o)),
        Err(e) => {
            set_error(format!("native controller: {e}"));
            std::ptr::null_mut()
        }
    }
}

/// Frees a controller made by [`pbn_osc_new`].
///
/// # Safety
/// `h` is null or a pointer returned by `pbn_osc_new`, not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn pbn_osc_free(h: *mut Osc) {
    if !h.is_null() {
        drop(Box::from_raw(h));
    }
}

/// Sets the nullspace target (`n_arm` joint positions).
///
/// # Safety
/// `h` from `pbn_osc_new`; `q` holds the arm's joint count of values.
#[no_mangle]
pub unsafe extern "C" fn pbn_osc_set_initial_joint(h: *mut Osc, q: *const f64, n: usize) -> c_int {
    let Some(o) = h.as_mut() else {
        return set_error("null controller".into());
    };
    if q.is_null() {
        return set_error("null joint vector".into());
    }
    o.set_initial_joint(std::slice::from_raw_parts(q, n.min(osc::MAX_ARM)));
    0
}

/// One control step: `action` = 6 arm values (delta position, delta axis-angle in [-1, 1]),
/// `gripper` = robosuite's formatted gripper action (one value per gripper actuator).
///
/// # Safety
/// `h` from `pbn_osc_new`; `action` holds 6 values, `gripper` holds `n_grip`.
#[no_mangle]
pub unsafe extern "C" fn pbn_osc_step(
    h: *mut Osc,
    action: *const f64,
    gripper: *const f64,
    n_grip: usize,
) -> c_int {
    let Some(o) = h.as_mut() else {
        return set_error("null controller".into());
    };
    if action.is_null() || (gripper.is_null() && n_grip > 0) {
        return set_error("null action".into());
    }
    let mut a = [0.0; 6];
    a.copy_from_slice(std::slice::from_raw_parts(action, 6));
    let g = if n_grip == 0 {
        &[][..]
    } else {
        std::slice::from_raw_parts(gripper, n_grip)
    };
    match o.step(&a, g) {
        Ok(()) => 0,
        Err(e) => set_error(e),
    }
}

/// The controller's torques (before actuator clipping) at the current state for `action`,
/// without stepping: what robosuite's `set_goal` + `run_controller` compute.
///
/// # Safety
/// `h` from `pbn_osc_new`; `action` holds 6 values; `out` has room for the arm's joint count.
#[no_mangle]
pub unsafe extern "C" fn pbn_osc_torques(h: *mut Osc, action: *const f64, out: *mut f64) -> c_int {
    let Some(o) = h.as_mut() else {
        return set_error("null controller".into());
    };
    if action.is_null() || out.is_null() {
        return set_error("null argument".into());
    }
    let mut a = [0.0; 6];
    a.copy_from_slice(std::slice::from_raw_parts(action, 6));
    match o.torques_at(&a) {
        Ok(t) => {
            std::ptr::copy_nonoverlapping(t.as_ptr(), out, t.len());
            0
        }
        Err(e) => set_error(e),
    }
}

/// `n` raw `mj_step` calls (the physics-only rate that `bench perf env` compares against).
///
/// # Safety
/// `model` / `data` must be a live pair.
#[no_mangle]
pub unsafe extern "C" fn pbn_raw_steps(
    model: *const MjModel,
    data: *mut MjData,
    n: c_int,
) -> c_int {
    if model.is_null() || data.is_null() {
        return set_error("null mjModel or mjData".into());
    }
    for _ in 0..n {
        mujoco::mj_step(model, data);
    }
    0
}

#[cfg(test)]
mod tests {
    #[test]
    fn linked_library_matches_headers() {
        // The library build.rs linked is the wheel's own; its version equals the header's.
        assert_eq!(
            super::mujoco::check_version(),
            Ok(super::mujoco::HEADER_VERSION)
        );
        assert!(super::mujoco::LIBRARY.starts_with("libmujoco.so."));
        assert_eq!(super::pbn_check_version(), 0);
    }
}
