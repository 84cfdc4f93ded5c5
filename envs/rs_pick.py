"""Pick-and-place waypoint plans shared by pick_place, bin_sort and stack."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from envs.experts import Waypoint, WaypointExpert, align_yaw, detour_point
from envs.rs_base import TABLE_Z, top_down

CARRY_Z = TABLE_Z + 0.17   # transport height of the grip site: clears trays, cubes, walls


def close_steps(task: Any) -> int:
    return int(task.emb.quirks.get("close_steps", 12))


def start_rot(task: Any) -> np.ndarray:
    return top_down(task.eef_rot())


def pick_place_plan(ex: WaypointExpert, rot0: np.ndarray, obj_pos: np.ndarray, obj_yaw: float,
                    release_center: np.ndarray, yaw_period: float = np.pi / 2,
                    carry_z: float = CARRY_Z, start: np.ndarray | None = None,
                    drop_height: float = 0.0, body: str | None = None
                    ) -> tuple[list[Waypoint], np.ndarray]:
    """Waypoints that grasp an object whose centre is ``obj_pos`` (yaw ``obj_yaw``, square
    symmetry by default) top-down and release it with its centre at ``release_center``
    (+ ``drop_height``). With ``body`` (the object's body name) the transport targets correct
    for where the object actually sits in the hand (it slips or is pushed while the fingers
    close). Returns (waypoints, the nominal final grip-site point)."""
    task, p = ex.task, ex.p
    axis = rot0[:, 0 if task.emb.closing_axis == "x" else 1]
    face = np.array([np.cos(obj_yaw), np.sin(obj_yaw), 0.0])
    R = align_yaw(rot0, axis, face, yaw_period)
    rel = p["grasp_offset"] + np.array([0.0, 0.0, -task.emb.pad_height])
    grasp = obj_pos + rel
    grasp[2] = max(grasp[2], TABLE_Z + 0.002 - min(task.emb.pad_height, 0.0))
    up = np.array([0.0, 0.0, p["approach_height"]])
    release = release_center + rel + np.array([0.0, 0.0, drop_height])
    lift = np.array([grasp[0], grasp[1], carry_z])
    over = np.array([release[0], release[1], carry_z])
    cs = close_steps(task)
    wps: list[Waypoint] = []
    if start is not None and start[2] < carry_z - 0.05:
        wps.append(Waypoint(np.array([start[0], start[1], TABLE_Z + 0.12 + p["approach_height"]]),
                            -1.0, rot=R, tol=0.03, max_steps=40))
    wps += [
        Waypoint(grasp + up, -1.0, rot=R, tol=0.012, max_steps=100),
        Waypoint(grasp, -1.0, tol=0.006, max_steps=60, max_speed=0.5),
        Waypoint(grasp, 1.0, tol=0.02, hold=cs, max_steps=cs + 30),
        Waypoint(lift, 1.0, tol=0.02, max_steps=80),
    ]
    if p["detour"] > 0:
        wps.append(Waypoint(detour_point(lift, over, p["detour"], ex.rng), 1.0, tol=0.03,
                            max_steps=60))
    over_t: Any = over
    release_t: Any = release
    if body is not None:
        held = {"off": np.zeros(3)}

        def in_hand() -> np.ndarray:
            off = task.eef_pos() - task.body_pos(body) - rel
            if np.linalg.norm(off) < 0.05:  # only while the object is really in the hand
                held["off"] = off
            return held["off"]

        def over_t() -> np.ndarray:
            o = in_hand()
            return over + np.array([o[0], o[1], 0.0])

        def release_t() -> np.ndarray:
            return release + in_hand()

    memo = {"p": release}

    def stay() -> np.ndarray:
        return memo["p"]

    def lower() -> np.ndarray:
        memo["p"] = release_t() if callable(release_t) else release_t
        return memo["p"]

    wps += [
        Waypoint(over_t, 1.0, tol=0.012, max_steps=100),
        Waypoint(lower, 1.0, tol=0.01, max_steps=60, max_speed=0.5),
        Waypoint(stay, -1.0, tol=0.03, hold=cs, max_steps=cs + 30),
        Waypoint(lambda: memo["p"] + np.array([0.0, 0.0, 0.10]), -1.0, tol=0.02, max_steps=40),
    ]
    return wps, release + np.array([0.0, 0.0, 0.10])


def in_box(pos: np.ndarray, center: np.ndarray, half: float, z_max: float) -> bool:
    return bool(abs(pos[0] - center[0]) < half and abs(pos[1] - center[1]) < half
                and pos[2] < z_max)


def sample_separated(rng: np.random.Generator, n: int, lo: np.ndarray, hi: np.ndarray,
                     min_dist: float, avoid: list[np.ndarray] | None = None) -> list[np.ndarray]:
    """``n`` xy points uniform in [lo, hi] at least ``min_dist`` apart (rejection sampling with
    a fixed number of tries, so the draw count does not depend on anything but the rng)."""
    pts: list[np.ndarray] = []
    others = list(avoid or [])
    for _ in range(n):
        for _try in range(200):
            q = rng.uniform(lo, hi)
            if all(np.linalg.norm(q - o) >= min_dist for o in pts + others):
                break
        pts.append(q)
    return pts


PlanFn = Callable[[WaypointExpert], list[Waypoint]]
