"""The native control step: robosuite's BASIC controller (OSC_POSE arm + GRIP gripper) and the
physics substeps of one control step in one call into Rust (crate ``envs/native``).

robosuite runs its controller in Python at each of the 25 substeps of a control step; here the
Rust library runs, per substep, ``mj_step1``, the same OSC torque computation (gains, damping,
input/output scaling and clipping, orientation error, lambda and nullspace terms, bias
compensation, actuator ctrlrange clipping), the gripper actuation and ``mj_step2``, on the very
``mjModel`` / ``mjData`` robosuite built. The gripper's action is formatted once per control step
by robosuite's own ``gripper.format_action`` (it is stateful and carries our ``gripper_speed``
quirk), exactly where robosuite's ``set_goal`` calls it.

The library is loaded with ctypes (``PYRAMIDBENCH_NATIVE_LIB`` or ``<root>/target/release/``), so
``bench``'s embedded interpreter and a plain ``python`` run the same code. It links the mujoco
wheel's own ``libmujoco.so.X.Y.Z`` (one MuJoCo per process) and refuses a library whose
``mj_version()`` differs from the headers it was built against.
"""

from __future__ import annotations

import ctypes
import os
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

MAX_ARM = 8
MAX_GRIP = 8
CONTROLLERS = ("native", "robosuite")
_LIB_NAME = "libpyramidbench_native.so"
_lib: ctypes.CDLL | None = None


class NativeControlError(RuntimeError):
    """The native control step could not be set up or failed."""


class _Arrays(ctypes.Structure):
    _fields_ = [
        ("qpos", ctypes.c_void_p), ("nq", ctypes.c_size_t),
        ("qvel", ctypes.c_void_p), ("nv", ctypes.c_size_t),
        ("ctrl", ctypes.c_void_p), ("nu", ctypes.c_size_t),
        ("qfrc_bias", ctypes.c_void_p),
        ("site_xpos", ctypes.c_void_p), ("site_xmat", ctypes.c_void_p), ("nsite", ctypes.c_size_t),
        ("qm", ctypes.c_void_p), ("nm", ctypes.c_size_t),
        ("actuator_ctrlrange", ctypes.c_void_p),
    ]


class _Params(ctypes.Structure):
    _fields_ = [
        ("kp", ctypes.c_double * 6), ("kd", ctypes.c_double * 6),
        ("input_min", ctypes.c_double * 6), ("input_max", ctypes.c_double * 6),
        ("output_min", ctypes.c_double * 6), ("output_max", ctypes.c_double * 6),
        ("nullspace_kp", ctypes.c_double), ("uncouple", ctypes.c_int), ("substeps", ctypes.c_int),
    ]


class _Layout(ctypes.Structure):
    _fields_ = [
        ("eef_site", ctypes.c_int), ("base_site", ctypes.c_int),
        ("n_arm", ctypes.c_size_t),
        ("qpos_idx", ctypes.c_int * MAX_ARM), ("qvel_idx", ctypes.c_int * MAX_ARM),
        ("arm_act", ctypes.c_int * MAX_ARM),
        ("n_grip", ctypes.c_size_t), ("grip_act", ctypes.c_int * MAX_GRIP),
    ]


def library_path() -> Path:
    env = os.environ.get("PYRAMIDBENCH_NATIVE_LIB")
    if env:
        return Path(env)
    return Path(__file__).resolve().parent.parent / "target" / "release" / _LIB_NAME


def load() -> ctypes.CDLL:
    """The native library (loaded once per process), after its MuJoCo version check."""
    global _lib
    if _lib is not None:
        return _lib
    path = library_path()
    if not path.is_file():
        raise NativeControlError(
            f"native control step not built ({path} missing): run scripts/setup, or use "
            f"controller='robosuite'")
    lib = ctypes.CDLL(str(path))
    vp, dp, ip = ctypes.c_void_p, ctypes.POINTER(ctypes.c_double), ctypes.c_int
    lib.pbn_last_error.restype = ctypes.c_char_p
    lib.pbn_header_version.restype = ip
    lib.pbn_check_version.restype = ip
    lib.pbn_osc_new.restype = vp
    lib.pbn_osc_new.argtypes = [vp, vp, ctypes.POINTER(_Arrays), ctypes.POINTER(_Params),
                                ctypes.POINTER(_Layout)]
    lib.pbn_osc_free.argtypes = [vp]
    lib.pbn_osc_set_initial_joint.argtypes = [vp, dp, ctypes.c_size_t]
    lib.pbn_osc_step.argtypes = [vp, dp, dp, ctypes.c_size_t]
    lib.pbn_osc_torques.argtypes = [vp, dp, dp]
    lib.pbn_raw_steps.argtypes = [vp, vp, ip]
    if lib.pbn_check_version() != 0:
        raise NativeControlError(lib.pbn_last_error().decode())
    if lib.pbn_header_version() != mujoco.mj_version():
        raise NativeControlError(
            f"the native control step was built for MuJoCo {lib.pbn_header_version()}, the "
            f"mujoco package is {mujoco.mj_version()}: rebuild it (scripts/setup)")
    _lib = lib
    return lib


def _error(lib: ctypes.CDLL) -> str:
    msg = lib.pbn_last_error()
    return msg.decode() if msg else "unknown error"


def _ptr(a: np.ndarray) -> ctypes.POINTER:  # type: ignore[valid-type]
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def _fill(dst: Any, values: Any) -> None:
    for i, v in enumerate(np.asarray(values, dtype=np.float64).reshape(-1)):
        dst[i] = float(v)


def check_supported(osc: Any) -> None:
    """Refuses a robosuite arm controller configuration the native step does not implement."""
    name = type(osc).__name__
    if name != "OperationalSpaceController" or not osc.use_ori:
        raise NativeControlError(f"native control supports OSC_POSE arms only, got {name}")
    checks = {
        "impedance_mode": (osc.impedance_mode, "fixed"),
        "input_type": (osc.input_type, "delta"),
        "input_ref_frame": (osc.input_ref_frame, "base"),
        "goal update mode": (osc._goal_update_mode, "achieved"),
        "lite_physics": (osc.lite_physics, True),
    }
    for what, (got, want) in checks.items():
        if got != want:
            raise NativeControlError(f"native control needs OSC {what} {want!r}, got {got!r}")
    if osc.interpolator_pos is not None or osc.interpolator_ori is not None:
        raise NativeControlError("native control does not implement OSC interpolators")
    if osc.position_limits is not None or osc.orientation_limits is not None:
        raise NativeControlError("native control does not implement OSC pose limits")


class NativeController:
    """The native control step bound to one robosuite env (single arm, BASIC controller)."""

    def __init__(self, env: Any) -> None:
        self._lib = load()
        self.env = env
        self._h: int | None = None
        self.bind()

    def bind(self) -> None:
        """(Re)binds to the env's current model, data and controllers; call after every reset
        (robosuite rebuilds its controllers, and with them the nullspace target, at reset)."""
        env = self.env
        rob = env.robots[0]
        osc = rob.part_controllers["right"]
        check_supported(osc)
        grip_ctl = rob.part_controllers.get("right_gripper")
        if grip_ctl is None or type(grip_ctl).__name__ != "SimpleGripController":
            raise NativeControlError("native control needs robosuite's GRIP gripper controller")
        m, d = env.sim.model._model, env.sim.data._data
        if self._h is not None and (m._address, d._address) == self._addr:
            self._set_initial_joint(osc.initial_joint)
            return
        self.close()
        self._keep = (d.qpos, d.qvel, d.ctrl, d.qfrc_bias, d.site_xpos, d.site_xmat, d.qM,
                      m.actuator_ctrlrange)
        arrays = _Arrays(
            d.qpos.ctypes.data, m.nq, d.qvel.ctypes.data, m.nv, d.ctrl.ctypes.data, m.nu,
            d.qfrc_bias.ctypes.data, d.site_xpos.ctypes.data, d.site_xmat.ctypes.data, m.nsite,
            d.qM.ctypes.data, d.qM.shape[0], m.actuator_ctrlrange.ctypes.data)
        for arr in self._keep:
            if not (arr.flags["C_CONTIGUOUS"] and arr.dtype == np.float64):
                raise NativeControlError("mujoco arrays are not contiguous float64")
        params = _Params()
        _fill(params.kp, osc.kp)
        _fill(params.kd, osc.kd)
        _fill(params.input_min, osc.input_min)
        _fill(params.input_max, osc.input_max)
        _fill(params.output_min, osc.output_min)
        _fill(params.output_max, osc.output_max)
        params.nullspace_kp = 10.0  # control_utils.nullspace_torques' default joint_kp
        params.uncouple = int(bool(osc.uncoupling))
        params.substeps = int(env.control_timestep / env.model_timestep)
        self.substeps = params.substeps
        lay = _Layout()
        model = env.sim.model
        lay.eef_site = model.site_name2id(osc.ref_name)
        lay.base_site = model.site_name2id(f"{osc.naming_prefix}{osc.part_name}_center")
        qpos_idx, qvel_idx = list(osc.qpos_index), list(osc.qvel_index)
        arm_act = list(rob._ref_actuators_indexes_dict["right"])
        grip_act = list(rob._ref_actuators_indexes_dict["right_gripper"])
        if not (len(qpos_idx) == len(qvel_idx) == len(arm_act)) or len(arm_act) > MAX_ARM:
            raise NativeControlError(f"unsupported arm layout: {len(qpos_idx)} joints, "
                                     f"{len(arm_act)} actuators")
        if len(grip_act) > MAX_GRIP:
            raise NativeControlError(f"{len(grip_act)} gripper actuators (max {MAX_GRIP})")
        lay.n_arm = len(arm_act)
        lay.n_grip = len(grip_act)
        for i, (a, b, c) in enumerate(zip(qpos_idx, qvel_idx, arm_act, strict=True)):
            lay.qpos_idx[i], lay.qvel_idx[i], lay.arm_act[i] = int(a), int(b), int(c)
        for i, g in enumerate(grip_act):
            lay.grip_act[i] = int(g)
        self.n_arm, self.n_grip = lay.n_arm, lay.n_grip
        h = self._lib.pbn_osc_new(m._address, d._address, ctypes.byref(arrays),
                                  ctypes.byref(params), ctypes.byref(lay))
        if not h:
            raise NativeControlError(_error(self._lib))
        self._h = h
        self._addr = (m._address, d._address)
        self._action = np.zeros(6)
        self._grip = np.zeros(self.n_grip)
        self._torques = np.zeros(self.n_arm)
        self._set_initial_joint(osc.initial_joint)

    def _set_initial_joint(self, q: Any) -> None:
        q = np.ascontiguousarray(q, dtype=np.float64)
        if q.shape[0] != self.n_arm:
            raise NativeControlError(f"initial joint has {q.shape[0]} values, arm {self.n_arm}")
        self._q0 = q
        self._lib.pbn_osc_set_initial_joint(self._h, _ptr(q), q.shape[0])

    def step(self, action: np.ndarray) -> None:
        """One control step of a 7-D action (arm 6 + gripper 1) in [-1, 1], with robosuite's
        bookkeeping (timestep, cur_time, done) kept as its own ``step`` keeps it."""
        env = self.env
        gripper = env.robots[0].gripper["right"]
        self._action[:] = action[:6]
        self._grip[:] = gripper.format_action(action[6:])
        if self._lib.pbn_osc_step(self._h, _ptr(self._action), _ptr(self._grip), self.n_grip):
            raise NativeControlError(_error(self._lib))
        env.timestep += 1
        env.cur_time += env.control_timestep
        env.done = (env.timestep >= env.horizon) and not env.ignore_done

    def torques(self, arm_action: np.ndarray) -> np.ndarray:
        """OSC torques (before clipping) at the current, forwarded state: robosuite's
        ``set_goal`` + ``run_controller`` for the same state (fidelity tests)."""
        a = np.ascontiguousarray(arm_action[:6], dtype=np.float64)
        if self._lib.pbn_osc_torques(self._h, _ptr(a), _ptr(self._torques)):
            raise NativeControlError(_error(self._lib))
        return self._torques.copy()

    def close(self) -> None:
        if self._h is not None:
            self._lib.pbn_osc_free(self._h)
            self._h = None


def raw_steps(env: Any, n: int) -> None:
    """``n`` raw ``mj_step`` calls on the env's model/data, from Rust (physics-only rate)."""
    lib = load()
    if lib.pbn_raw_steps(env.sim.model._model._address, env.sim.data._data._address, int(n)):
        raise NativeControlError(_error(lib))
