"""Pick-and-place waypoint plans shared by pick_place, bin_sort and stack."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from envs.experts import (
    InHandOffset,
    Waypoint,
    WaypointExpert,
    align_yaw,
    detour_point,
    yaw_rot,
)
from envs.rs_base import TABLE_Z, top_down

CARRY_Z = TABLE_Z + 0.17   # transport height of the grip site: clears trays, cubes, walls
AVOID_RADIUS = 0.16          # neighbours closer than this steer the grasp yaw (grasp_rot)
HOVER = 0.03               # settle this far above the release point before the slow descent


def close_steps(task: Any) -> int:
    return int(task.emb.quirks.get("close_steps", 12))


def start_rot(task: Any) -> np.ndarray:
    return top_down(task.eef_rot())


def grasp_rot(rot0: np.ndarray, col: int, obj_pos: np.ndarray, obj_yaw: float,
              yaw_period: float, avoid: list[np.ndarray] | None) -> np.ndarray:
    """The top-down grasp rotation: the closing axis (column ``col`` of ``rot0``) lined up with
    a face of the object (modulo ``yaw_period``). Of the equivalent yaws (within 3/4 of a turn
    of the smallest wrist turn) it takes the one whose closing axis points most across the
    direction to the nearest object in ``avoid`` closer than ``AVOID_RADIUS``: the open fingers
    then straddle the target along a line that misses the neighbour (wide grippers otherwise
    knock it away on the way down)."""
    face = np.array([np.cos(obj_yaw), np.sin(obj_yaw), 0.0])
    R = align_yaw(rot0, rot0[:, col], face, yaw_period)
    near = [o for o in (avoid or []) if np.linalg.norm(o[:2] - obj_pos[:2]) < AVOID_RADIUS]
    if not near or yaw_period >= np.pi - 1e-9:
        return R
    o = min(near, key=lambda q: float(np.linalg.norm(q[:2] - obj_pos[:2])))
    d = (o[:2] - obj_pos[:2]) / np.linalg.norm(o[:2] - obj_pos[:2])
    base = R @ rot0.T  # the smallest wrist turn (a rotation about world z)
    turn0 = float(np.arctan2(base[1, 0], base[0, 0]))
    best, best_score = R, np.inf
    for j in range(-3, 4):
        turn = turn0 + j * yaw_period
        if abs(turn) > 0.75 * np.pi + 1e-9:
            continue
        Rj = yaw_rot(turn) @ rot0
        a = Rj[:2, col]
        score = abs(float(a @ d)) / max(float(np.linalg.norm(a)), 1e-9) + 0.05 * abs(turn)
        if score < best_score:
            best, best_score = Rj, score
    return best


def pick_place_plan(ex: WaypointExpert, rot0: np.ndarray, obj_pos: np.ndarray, obj_yaw: float,
                    release_center: np.ndarray | Callable[[], np.ndarray],
                    yaw_period: float = np.pi / 2, carry_z: float = CARRY_Z,
                    start: np.ndarray | None = None, drop_height: float = 0.0,
                    body: str | None = None, avoid: list[np.ndarray] | None = None
                    ) -> tuple[list[Waypoint], np.ndarray]:
    """Waypoints that grasp an object whose centre is ``obj_pos`` (yaw ``obj_yaw``, square
    symmetry by default) top-down and release it with its centre at ``release_center``
    (+ ``drop_height``). ``release_center`` may be a function (read while transporting: a target
    that can be pushed, like Stack's cube B). With ``body`` (the object's body name) the transport
    targets correct for where the object actually sits in the hand (it slips or is pushed while
    the fingers close). ``avoid``: positions of other objects the open fingers should miss (see
    :func:`grasp_rot`). Before releasing, the expert settles ``HOVER`` above the release point
    and descends slowly (OSC lags on a fast descent and the object lands off target).
    Returns (waypoints, the nominal final grip-site point)."""
    task, p = ex.task, ex.p
    col = 0 if task.emb.closing_axis == "x" else 1
    R = grasp_rot(rot0, col, obj_pos, obj_yaw, yaw_period, avoid)
    rel = p["grasp_offset"] + np.array([0.0, 0.0, -task.emb.pad_height])
    grasp = obj_pos + rel
    grasp[2] = max(grasp[2], TABLE_Z + 0.002 - min(task.emb.pad_height, 0.0))
    up = np.array([0.0, 0.0, p["approach_height"]])
    drop = rel + np.array([0.0, 0.0, drop_height])

    def release_now() -> np.ndarray:
        c = release_center() if callable(release_center) else release_center
        return np.asarray(c, dtype=np.float64) + drop

    release = release_now()
    lift = np.array([grasp[0], grasp[1], carry_z])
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
        over0 = np.array([release[0], release[1], carry_z])
        wps.append(Waypoint(detour_point(lift, over0, p["detour"], ex.rng), 1.0, tol=0.03,
                            max_steps=60))
    zero = np.zeros(3)
    in_hand: Callable[[], np.ndarray] = (lambda: zero) if body is None else \
        InHandOffset(task, lambda: task.body_pos(body), rel, zero)

    def release_t() -> np.ndarray:
        return release_now() + in_hand()

    def over_t() -> np.ndarray:
        r = release_t()
        return np.array([r[0], r[1], carry_z])

    def hover() -> np.ndarray:
        return release_t() + np.array([0.0, 0.0, HOVER])

    memo = {"p": release}

    def lower() -> np.ndarray:
        memo["p"] = release_t()
        return memo["p"]

    wps += [
        Waypoint(over_t, 1.0, tol=0.012, max_steps=100),
        Waypoint(hover, 1.0, tol=0.005, hold=3, max_steps=40, max_speed=0.5),
        Waypoint(lower, 1.0, tol=0.008, max_steps=60, max_speed=0.25),
        Waypoint(lambda: memo["p"], -1.0, tol=0.03, hold=cs, max_steps=cs + 30),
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
