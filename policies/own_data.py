"""A user's own LeRobot v3.0 datasets, with their own float state and action features (``bench
mix``): which features are state and action.

The frames are read by the format module's one reader, ``envs.collect.lerobot_v3.read_frames(root,
state_key, action_key)`` (what a dataset of another tool lacks, and what stands in for it: its
docstring). ``resolve_keys`` picks the keys when the user gives none, by the rule of
``harness/src/own_data.rs`` (which resolves them for ``bench mix`` and passes them on);
``reader(state_key, action_key)`` is ``read_frames`` with the keys bound (the trainer's
``reader``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any

from envs.collect.lerobot_v3 import (
    ACTION,
    STATE,
    DatasetError,
    RawDataset,
    float_features,
    read_frames,
)


def resolve_keys(
    info: dict[str, Any], state_key: str | None = None, action_key: str | None = None
) -> tuple[str, str]:
    """(state key, action key): the given ones, else ``observation.state`` (without it, the only
    1-D float ``observation.*`` feature) and ``action``; each must be a 1-D float feature of
    ``info`` (the rule of ``harness/src/own_data.rs``)."""
    floats = float_features(info)
    have = ", ".join(floats) or "none"
    if state_key is None:
        obs = [k for k in floats if k.startswith("observation.")]
        if STATE in floats:
            state_key = STATE
        elif len(obs) == 1:
            state_key = obs[0]
        else:
            raise DatasetError(
                f"no {STATE!r} and {len(obs)} other observation.* float features "
                f"(float features: {have}); name the state key"
            )
    keys = (state_key, action_key or ACTION)
    for what, key in zip(("state", "action"), keys, strict=True):
        if key not in floats:
            raise DatasetError(
                f"{what} key {key!r} is no 1-D float feature (float features: {have})"
            )
    return keys


def reader(state_key: str, action_key: str) -> Callable[[str | Path], RawDataset]:
    """``read_frames`` with the keys bound (the trainer's ``reader``)."""
    return functools.partial(read_frames, state_key=state_key, action_key=action_key)
