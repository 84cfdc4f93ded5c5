"""Collection profiles: recipes that turn a clean scripted expert into a data source.

A profile is data (``corpus/profiles.toml``). Each one acts at four places of the episode loop:

* ``expert``   parameters handed to ``TaskEnv.expert(params)`` (speed, noise, pauses, grasp offset,
  gripper delay, detours, approach height): how the demonstrator behaves;
* ``physics``  the simulator the data is collected in: ``mass_scale``, ``friction_scale``,
  ``size_scale`` go to ``make(..., physics=...)``; ``action_latency`` (control steps) is applied by
  the collection loop itself, between the expert's command and ``env.step``;
* ``explore``  undirected random-walk segments interleaved with the expert, and attempts cut short;
* ``labels``   corruption of the RECORDED action only (what a bad logging pipeline or a lagging
  human leaves in the data): lag, bias, scale, noise, late gripper labels, flipped gripper labels.

``keep_failures`` says whether failed and unfinished attempts are stored.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

EXPERT_PARAMS = (
    "speed",
    "noise",
    "grasp_offset",
    "pause_prob",
    "pause_len",
    "approach_height",
    "gripper_delay",
    "detour",
)
ENV_PHYSICS = ("mass_scale", "friction_scale", "size_scale")
DEFAULT_PROFILES_PATH = Path(__file__).resolve().parent / "corpus" / "profiles.toml"


class ProfileError(ValueError):
    """A malformed profile file; the message is one line naming the profile and key."""


@dataclass(frozen=True)
class LabelCorruption:
    """Applied to the recorded action sequence of one episode, after it was executed."""

    lag: int = 0  # recorded[t] = executed[t - lag] (first action repeated at the start)
    bias: tuple[float, ...] = ()  # added to the first len(bias) action dims
    scale: float = 1.0  # multiplies the translation dims (0..2)
    noise_std: float = 0.0  # i.i.d. Gaussian label noise on all dims but the gripper
    gripper_shift: int = 0  # gripper label recorded this many steps late
    gripper_flip_prob: float = 0.0  # per-step probability that the gripper label is flipped

    def is_identity(self) -> bool:
        return (
            self.lag == 0
            and not any(self.bias)
            and self.scale == 1.0
            and self.noise_std == 0.0
            and self.gripper_shift == 0
            and self.gripper_flip_prob == 0.0
        )


@dataclass(frozen=True)
class Exploration:
    segment_prob: float = 0.0  # per-step probability of starting an undirected segment
    segment_len: int = 0  # control steps per segment
    step_std: float = 0.0  # random-walk increment std (action units) per step
    truncate_prob: float = 0.0  # probability that an attempt is abandoned part-way


@dataclass(frozen=True)
class Physics:
    mass_scale: float = 1.0
    friction_scale: float = 1.0
    size_scale: float = 1.0
    action_latency: int = 0  # control steps between command and actuation

    def env_options(self) -> dict[str, float]:
        """The part handed to ``make(..., physics=...)``; empty when nominal."""
        opts = {k: float(getattr(self, k)) for k in ENV_PHYSICS}
        return {} if all(v == 1.0 for v in opts.values()) else opts


@dataclass(frozen=True)
class Profile:
    name: str
    description: str
    intended_tier: int
    keep_failures: bool
    cost_factor: float  # planning estimate: control steps per kept episode vs. the clean expert
    expert: dict[str, Any] = field(default_factory=dict)
    labels: LabelCorruption = LabelCorruption()
    explore: Exploration = Exploration()
    physics: Physics = Physics()

    def fingerprint(self) -> dict[str, Any]:
        """Everything that changes the collected data (for stale-build detection)."""
        return {
            "name": self.name,
            "keep_failures": self.keep_failures,
            "expert": dict(sorted(self.expert.items())),
            "labels": self.labels.__dict__ | {"bias": list(self.labels.bias)},
            "explore": dict(self.explore.__dict__),
            "physics": dict(self.physics.__dict__),
        }


def corrupt_labels(
    executed: np.ndarray, labels: LabelCorruption, rng: np.random.Generator
) -> np.ndarray:
    """Recorded actions for one episode from the executed ones (float32[T, A], gripper last)."""
    a = np.asarray(executed, dtype=np.float64).copy()
    t, dim = a.shape
    if t == 0 or labels.is_identity():
        return a.astype(np.float32)
    if labels.lag > 0:
        a = _delay(a, labels.lag)
    if labels.gripper_shift > 0:
        a[:, -1] = _delay(a[:, -1:], labels.gripper_shift)[:, 0]
    if labels.scale != 1.0:
        a[:, : min(3, dim - 1)] *= labels.scale
    if labels.bias:
        n = min(len(labels.bias), dim)
        a[:, :n] += np.asarray(labels.bias[:n])
    if labels.noise_std > 0:
        a[:, : dim - 1] += rng.normal(0.0, labels.noise_std, size=(t, dim - 1))
    if labels.gripper_flip_prob > 0:
        flip = rng.random(t) < labels.gripper_flip_prob
        a[flip, -1] = -a[flip, -1]
    return np.clip(a, -1.0, 1.0).astype(np.float32)


def _delay(a: np.ndarray, k: int) -> np.ndarray:
    k = min(k, len(a))
    return np.concatenate([np.repeat(a[:1], k, axis=0), a[: len(a) - k]], axis=0)


def load_profiles(path: Path | str = DEFAULT_PROFILES_PATH) -> dict[str, Profile]:
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ProfileError(f"{path}: profiles file not found") from None
    except tomllib.TOMLDecodeError as e:
        raise ProfileError(f"{path}: invalid TOML: {e}") from None
    table = raw.get("profiles")
    if not isinstance(table, dict) or not table:
        raise ProfileError(f"{path}: no [profiles.<name>] tables")
    return {name: _parse_profile(path, name, body) for name, body in table.items()}


def _parse_profile(path: Path, name: str, body: Any) -> Profile:
    where = f"{path.name}: profile '{name}'"
    if not isinstance(body, dict):
        raise ProfileError(f"{where}: must be a table")
    known = {"description", "intended_tier", "keep_failures", "cost_factor"} | {
        "expert",
        "labels",
        "explore",
        "physics",
    }
    _no_unknown(where, body, known)
    desc = body.get("description")
    if not isinstance(desc, str) or not desc.strip():
        raise ProfileError(f"{where}: needs a non-empty 'description'")
    tier = body.get("intended_tier")
    if not isinstance(tier, int) or tier < 1:
        raise ProfileError(f"{where}: 'intended_tier' must be an integer >= 1")
    keep = body.get("keep_failures", False)
    if not isinstance(keep, bool):
        raise ProfileError(f"{where}: 'keep_failures' must be true or false")
    cost = _num(where, "cost_factor", body.get("cost_factor", 1.0), lo=0.1)

    expert_raw = _table(where, body, "expert")
    _no_unknown(f"{where} [expert]", expert_raw, set(EXPERT_PARAMS))
    expert = {k: _expert_value(f"{where} [expert]", k, v) for k, v in expert_raw.items()}

    lab = _table(where, body, "labels")
    lw = f"{where} [labels]"
    _no_unknown(lw, lab, set(LabelCorruption.__dataclass_fields__))
    bias = lab.get("bias", [])
    if not isinstance(bias, list) or not all(isinstance(b, int | float) for b in bias):
        raise ProfileError(f"{lw}: 'bias' must be a list of numbers")
    labels = LabelCorruption(
        lag=_int(lw, "lag", lab.get("lag", 0)),
        bias=tuple(float(b) for b in bias),
        scale=_num(lw, "scale", lab.get("scale", 1.0), lo=0.0),
        noise_std=_num(lw, "noise_std", lab.get("noise_std", 0.0), lo=0.0),
        gripper_shift=_int(lw, "gripper_shift", lab.get("gripper_shift", 0)),
        gripper_flip_prob=_num(lw, "gripper_flip_prob", lab.get("gripper_flip_prob", 0.0), 0, 1),
    )

    ex = _table(where, body, "explore")
    xw = f"{where} [explore]"
    _no_unknown(xw, ex, set(Exploration.__dataclass_fields__))
    explore = Exploration(
        segment_prob=_num(xw, "segment_prob", ex.get("segment_prob", 0.0), 0, 1),
        segment_len=_int(xw, "segment_len", ex.get("segment_len", 0)),
        step_std=_num(xw, "step_std", ex.get("step_std", 0.0), lo=0.0),
        truncate_prob=_num(xw, "truncate_prob", ex.get("truncate_prob", 0.0), 0, 1),
    )
    if explore.segment_prob > 0 and explore.segment_len == 0:
        raise ProfileError(f"{xw}: 'segment_prob' > 0 needs 'segment_len' >= 1")

    ph = _table(where, body, "physics")
    pw = f"{where} [physics]"
    _no_unknown(pw, ph, set(Physics.__dataclass_fields__))
    physics = Physics(
        mass_scale=_num(pw, "mass_scale", ph.get("mass_scale", 1.0), lo=0.01),
        friction_scale=_num(pw, "friction_scale", ph.get("friction_scale", 1.0), lo=0.01),
        size_scale=_num(pw, "size_scale", ph.get("size_scale", 1.0), lo=0.01),
        action_latency=_int(pw, "action_latency", ph.get("action_latency", 0)),
    )
    return Profile(
        name=name,
        description=" ".join(desc.split()),
        intended_tier=tier,
        keep_failures=keep,
        cost_factor=cost,
        expert=expert,
        labels=labels,
        explore=explore,
        physics=physics,
    )


def _expert_value(where: str, key: str, v: Any) -> Any:
    """Units follow envs/experts.py: grasp_offset is metres [x, y, z]; pause_len and
    gripper_delay are integer steps; the rest are non-negative numbers."""
    if key == "grasp_offset":
        if isinstance(v, int | float) and not isinstance(v, bool):
            return [float(v), 0.0, 0.0]
        if (
            not isinstance(v, list)
            or len(v) != 3
            or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
        ):
            raise ProfileError(f"{where}: 'grasp_offset' must be [x, y, z] metres")
        return [float(x) for x in v]
    if key in ("pause_len", "gripper_delay"):
        return _int(where, key, v)
    if key == "pause_prob":
        return _num(where, key, v, 0.0, 1.0)
    return _num(where, key, v, lo=0.0)


def _table(where: str, body: dict[str, Any], key: str) -> dict[str, Any]:
    t = body.get(key, {})
    if not isinstance(t, dict):
        raise ProfileError(f"{where}: '{key}' must be a table")
    return t


def _no_unknown(where: str, body: dict[str, Any], known: set[str]) -> None:
    extra = sorted(set(body) - known)
    if extra:
        raise ProfileError(f"{where}: unknown key '{extra[0]}' (known: {', '.join(sorted(known))})")


def _num(where: str, key: str, v: Any, lo: float | None = None, hi: float | None = None) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ProfileError(f"{where}: '{key}' must be a number")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ProfileError(f"{where}: '{key}' = {v} out of range [{lo}, {hi}]")
    return float(v)


def _int(where: str, key: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise ProfileError(f"{where}: '{key}' must be a non-negative integer")
    return v
