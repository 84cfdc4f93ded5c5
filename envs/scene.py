"""Static scene description and per-step body poses of a MuJoCo model, for rerun recordings.

The Rust recorder (``harness/src/recording``) draws MuJoCo geoms as boxes, ellipsoids, capsules and
meshes under their bodies and moves the bodies over time, so no rendering is needed. This module
extracts what it needs, with numpy and mujoco only:

* :func:`extract_scene` (or :func:`scene_json`) once per environment: bodies, visual geoms with
  their local pose relative to their body, and the vertices/faces of the meshes they use.
* :func:`body_poses` (or :class:`BodyPoser`) every step: world position ``xpos`` [n, 3] and
  orientation ``xquat`` [n, 4] (w, x, y, z) of the scene's bodies, in the order of
  ``scene["bodies"]``, as contiguous float64 arrays.

Which geoms are drawn (``VISIBILITY_RULE``):
  1. geoms in groups 0-2 only (MuJoCo's viewer hides groups 3-5 by default);
  2. fully transparent geoms (rgba alpha 0) are skipped;
  3. height fields and SDF geoms are skipped (no primitive for them);
  4. per body: if it has at least one visual-only geom (``contype == conaffinity == 0``), its
     collision geoms are skipped as duplicates of the visual ones (robosuite and MetaWorld model
     every part twice); a body with collision geoms only keeps them.

Colour: the geom's rgba, or its material's rgba when the geom keeps MuJoCo's default rgba
(0.5, 0.5, 0.5, 1) and has a material (MuJoCo's own rule).
"""

from __future__ import annotations

import json
from typing import Any

import mujoco
import numpy as np

SCENE_VERSION = 1

VISIBILITY_RULE = (
    "groups 0-2; alpha > 0; no hfield/sdf; per body, visual-only geoms "
    "(contype == conaffinity == 0) replace its collision geoms when it has any"
)

_TYPE_NAMES: dict[int, str] = {
    int(mujoco.mjtGeom.mjGEOM_PLANE): "plane",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_MESH): "mesh",
}
_DEFAULT_RGBA = np.array([0.5, 0.5, 0.5, 1.0], dtype=np.float32)
_MAX_VISIBLE_GROUP = 2
_DECIMALS = 6


def mujoco_handles(env: Any) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The (MjModel, MjData) behind a robosuite env (``env.sim``), a gymnasium/MetaWorld env
    (``env.unwrapped.model``/``.data``) or any object with ``model``/``data`` attributes."""
    sim = getattr(env, "sim", None)
    if sim is not None and hasattr(sim, "model") and hasattr(sim.model, "_model"):
        return sim.model._model, sim.data._data
    base = getattr(env, "unwrapped", env)
    model = getattr(base, "model", None)
    data = getattr(base, "data", None)
    if isinstance(model, mujoco.MjModel) and isinstance(data, mujoco.MjData):
        return model, data
    raise TypeError(
        f"scene: {type(env).__name__} exposes no MuJoCo model/data "
        "(expected env.sim.model._model, env.unwrapped.model or env.model)"
    )


def _name(model: mujoco.MjModel, obj: mujoco.mjtObj, idx: int, prefix: str) -> str:
    name = mujoco.mj_id2name(model, obj, idx)
    return name if name else f"{prefix}{idx}"


def _floats(values: np.ndarray) -> list[float]:
    out: list[float] = np.round(np.asarray(values, dtype=np.float64), _DECIMALS).ravel().tolist()
    return out


def _rgba(model: mujoco.MjModel, g: int) -> np.ndarray:
    rgba = np.asarray(model.geom_rgba[g], dtype=np.float32)
    mat = int(model.geom_matid[g])
    if mat >= 0 and np.array_equal(rgba, _DEFAULT_RGBA):
        return np.asarray(model.mat_rgba[mat], dtype=np.float32)
    return rgba


def _is_visual_only(model: mujoco.MjModel, g: int) -> bool:
    return int(model.geom_contype[g]) == 0 and int(model.geom_conaffinity[g]) == 0


def _candidates(model: mujoco.MjModel, skipped: dict[str, int]) -> list[int]:
    """Geoms passing rules 1-3 of the visibility rule."""
    keep: list[int] = []
    for g in range(model.ngeom):
        if int(model.geom_group[g]) > _MAX_VISIBLE_GROUP:
            skipped["hidden_group"] += 1
        elif float(_rgba(model, g)[3]) <= 0.0:
            skipped["transparent"] += 1
        elif int(model.geom_type[g]) not in _TYPE_NAMES:
            skipped["unsupported_type"] += 1
        else:
            keep.append(g)
    return keep


def visible_geoms(model: mujoco.MjModel) -> tuple[list[int], dict[str, int]]:
    """Geom ids drawn under ``VISIBILITY_RULE`` and the count skipped by each rule."""
    skipped = {"hidden_group": 0, "transparent": 0, "unsupported_type": 0, "collision_duplicate": 0}
    cands = _candidates(model, skipped)
    has_visual = {int(model.geom_bodyid[g]) for g in cands if _is_visual_only(model, g)}
    keep: list[int] = []
    for g in cands:
        if int(model.geom_bodyid[g]) in has_visual and not _is_visual_only(model, g):
            skipped["collision_duplicate"] += 1
        else:
            keep.append(g)
    return keep, skipped


def _mesh(model: mujoco.MjModel, m: int) -> dict[str, Any]:
    v0, nv = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
    f0, nf = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
    faces = np.asarray(model.mesh_face[f0 : f0 + nf], dtype=np.int64)
    if faces.size and (faces.min() < 0 or faces.max() >= nv):
        raise ValueError(
            f"scene: mesh {_name(model, mujoco.mjtObj.mjOBJ_MESH, m, 'mesh')} "
            f"has face indices outside its {nv} vertices"
        )
    return {
        "name": _name(model, mujoco.mjtObj.mjOBJ_MESH, m, "mesh"),
        "vertices": _floats(model.mesh_vert[v0 : v0 + nv]),
        "faces": faces.ravel().tolist(),
    }


def extract_scene(model: mujoco.MjModel) -> dict[str, Any]:
    """The static scene: bodies carrying drawn geoms, the geoms, and their meshes.

    ``bodies[i]`` = {id, name}; ``geoms[j]`` = {name, type, body (index into bodies), size[3]
    (MuJoCo's geom_size), rgba[4], pos[3], quat[4] (w, x, y, z; relative to the body), mesh
    (index into meshes or None)}; ``meshes[k]`` = {name, vertices (flat x,y,z in the geom frame),
    faces (flat triangle vertex indices)}."""
    if not isinstance(model, mujoco.MjModel):
        raise TypeError(f"scene: expected mujoco.MjModel, got {type(model).__name__}")
    geom_ids, skipped = visible_geoms(model)
    body_ids = sorted({int(model.geom_bodyid[g]) for g in geom_ids})
    body_index = {b: i for i, b in enumerate(body_ids)}
    mesh_index: dict[int, int] = {}
    meshes: list[dict[str, Any]] = []
    geoms: list[dict[str, Any]] = []
    for g in geom_ids:
        gtype = _TYPE_NAMES[int(model.geom_type[g])]
        mesh: int | None = None
        if gtype == "mesh":
            m = int(model.geom_dataid[g])
            if m not in mesh_index:
                mesh_index[m] = len(meshes)
                meshes.append(_mesh(model, m))
            mesh = mesh_index[m]
        geoms.append(
            {
                "name": _name(model, mujoco.mjtObj.mjOBJ_GEOM, g, "geom"),
                "type": gtype,
                "body": body_index[int(model.geom_bodyid[g])],
                "size": _floats(model.geom_size[g]),
                "rgba": _floats(_rgba(model, g)),
                "pos": _floats(model.geom_pos[g]),
                "quat": _floats(model.geom_quat[g]),
                "mesh": mesh,
            }
        )
    bodies = [
        {"id": b, "name": _name(model, mujoco.mjtObj.mjOBJ_BODY, b, "body")} for b in body_ids
    ]
    return {
        "version": SCENE_VERSION,
        "rule": VISIBILITY_RULE,
        "bodies": bodies,
        "geoms": geoms,
        "meshes": meshes,
        "skipped": skipped,
    }


def scene_json(model: mujoco.MjModel) -> str:
    """:func:`extract_scene` as a JSON string (what the Rust ``SceneDescription`` parses)."""
    return json.dumps(extract_scene(model), separators=(",", ":"))


def scene_body_ids(scene: dict[str, Any]) -> np.ndarray:
    """MuJoCo body ids of ``scene["bodies"]``, in order, as int64."""
    return np.asarray([int(b["id"]) for b in scene["bodies"]], dtype=np.int64)


def body_poses(data: mujoco.MjData, body_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World poses of ``body_ids``: xpos float64[n, 3] and xquat float64[n, 4] (w, x, y, z),
    copied and C-contiguous (valid after mj_step/mj_forward)."""
    ids = np.asarray(body_ids, dtype=np.int64)
    if ids.size and (ids.min() < 0 or ids.max() >= data.xpos.shape[0]):
        raise ValueError(f"scene: body ids {ids.tolist()} outside 0..{data.xpos.shape[0] - 1}")
    xpos = np.ascontiguousarray(data.xpos[ids], dtype=np.float64)
    xquat = np.ascontiguousarray(data.xquat[ids], dtype=np.float64)
    return xpos, xquat


class BodyPoser:
    """Per-step poses of one scene's bodies: ``BodyPoser(scene)(data) -> (xpos, xquat)``."""

    def __init__(self, scene: dict[str, Any]) -> None:
        self.body_ids = scene_body_ids(scene)

    def __call__(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        return body_poses(data, self.body_ids)
