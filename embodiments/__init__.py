"""Declarative robot embodiments (one TOML per robot) and the seen/unseen split.

``load(name)`` returns an :class:`Embodiment`; ``names()`` lists every defined robot;
``load_split(path=None)`` reads ``split.toml`` (or another file) into a :class:`Split`.
The split is configuration: code asks ``load_split().is_unseen(robot)`` instead of naming robots.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
SPLIT_FILE = HERE / "split.toml"


@dataclass(frozen=True)
class Embodiment:
    name: str
    robosuite_id: str
    controller: str
    gripper: str
    gripper_open_qpos: tuple[float, ...]
    gripper_closed_qpos: tuple[float, ...]
    closing_axis: str
    pad_height: float
    horizon_scale: float
    quirks: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Split:
    seen: tuple[str, ...]
    unseen: tuple[str, ...]

    def is_unseen(self, robot: str) -> bool:
        return robot in self.unseen

    def require_seen(self, robot: str) -> None:
        """Raises ValueError for a held-out robot: training data must never contain it."""
        if self.of(robot) == "unseen":
            raise ValueError(f"robot {robot!r} is held out (unseen) and may not be used for "
                             f"training data")

    def of(self, robot: str) -> str:
        if robot in self.unseen:
            return "unseen"
        if robot in self.seen:
            return "seen"
        raise ValueError(f"robot {robot!r} is in neither list of the split")


def _files() -> dict[str, Path]:
    out: dict[str, Path] = {}
    for p in sorted(HERE.glob("*.toml")):
        if p.name == "split.toml":
            continue
        with p.open("rb") as f:
            out[tomllib.load(f)["name"]] = p
    return out


def names() -> list[str]:
    """Every robot that has a definition, in a fixed order (file name order)."""
    return list(_files())


@cache
def load(name: str) -> Embodiment:
    files = _files()
    if name not in files:
        raise ValueError(f"unknown robot {name!r}; known: {', '.join(files)}")
    with files[name].open("rb") as f:
        d = tomllib.load(f)
    req = ["robosuite_id", "controller", "gripper", "gripper_open_qpos", "gripper_closed_qpos",
           "closing_axis", "pad_height", "horizon_scale"]
    missing = [k for k in req if k not in d]
    if missing:
        raise ValueError(f"{files[name]}: missing keys {', '.join(missing)}")
    if d["closing_axis"] not in ("x", "y"):
        raise ValueError(f"{files[name]}: closing_axis must be 'x' or 'y'")
    if len(d["gripper_open_qpos"]) != len(d["gripper_closed_qpos"]):
        raise ValueError(f"{files[name]}: gripper_open_qpos and gripper_closed_qpos lengths differ")
    return Embodiment(
        name=d["name"], robosuite_id=d["robosuite_id"], controller=d["controller"],
        gripper=d["gripper"], gripper_open_qpos=tuple(d["gripper_open_qpos"]),
        gripper_closed_qpos=tuple(d["gripper_closed_qpos"]), closing_axis=d["closing_axis"],
        pad_height=float(d["pad_height"]), horizon_scale=float(d["horizon_scale"]),
        quirks=dict(d.get("quirks", {})),
    )


def load_split(path: str | Path | None = None) -> Split:
    """Reads the split; rejects unknown robots and robots listed as both seen and unseen."""
    p = Path(path) if path is not None else SPLIT_FILE
    with p.open("rb") as f:
        d = tomllib.load(f)
    seen = tuple(d.get("seen", []))
    unseen = tuple(d.get("unseen", []))
    both = sorted(set(seen) & set(unseen))
    if both:
        raise ValueError(f"{p}: robot(s) {', '.join(both)} listed as both seen and unseen")
    known = set(names())
    bad = sorted((set(seen) | set(unseen)) - known)
    if bad:
        raise ValueError(f"{p}: unknown robot(s) {', '.join(bad)}; "
                         f"known: {', '.join(sorted(known))}")
    return Split(seen=seen, unseen=unseen)
