"""Ground truth of a collected dataset (issue 28): what the collection knows and the proxy does not.

Every recorded frame is paired with the CLEAN expert's action in the same state: a second expert
(``env.expert(None)``: the scripted expert with its default parameters, no noise, no pauses, no
offsets) is reset with the episode's seed and queried on every observation the degraded run
visits, so it tracks the recorded trajectory (a DAgger-style label; it never acts on the
simulator and draws from its own random stream, so the recorded episode is unchanged).

Per-frame label error = mean absolute difference, over the action dimensions, between the
recorded action (after exploration, latency and label corruption) and the clean action:
``e_t = (1/A) * sum_i |recorded[t, i] - clean[t, i]|`` (both in [-1, 1]; the gripper is one of
the A dimensions). The dataset's label error is the mean of ``e_t`` over all recorded frames.

Files: ``meta/clean_actions.npy`` (float32[N, A], frame order of the dataset) and the summary
under ``"ground_truth"`` in ``meta/pyramidbench.json``. Neither is a parquet file nor a
normaliser file, so the dataset's content hash (``lerobot_v3.content_hash``) and the quality
cache keyed on it are unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

CLEAN_ACTIONS_PATH = "meta/clean_actions.npy"


@dataclass(frozen=True)
class EpisodeTruth:
    """What one kept episode was: its clean-expert labels and its outcome."""

    clean_actions: np.ndarray  # float32[T, A]
    success: bool
    truncated: bool  # the profile cut the attempt's horizon short


def frame_label_error(recorded: np.ndarray, clean: np.ndarray) -> np.ndarray:
    """Per-frame label error: mean over action dims of |recorded - clean| (float64[T])."""
    r = np.asarray(recorded, dtype=np.float64)
    c = np.asarray(clean, dtype=np.float64)
    if r.shape != c.shape or r.ndim != 2:
        raise ValueError(f"recorded {r.shape} and clean {c.shape} actions must be the same [T, A]")
    return np.abs(r - c).mean(axis=1)


def summary(
    recorded: Sequence[np.ndarray],
    truths: Sequence[EpisodeTruth],
    *,
    attempts: int,
    truncated_attempts: int,
    failed_attempts: int,
) -> dict[str, Any]:
    """The ``"ground_truth"`` block of ``meta/pyramidbench.json`` for the kept episodes
    (``recorded[i]`` the recorded actions of episode i) and the attempt counts.

    ``failed_share``: share of attempts that were failed or truncated (kept or discarded)."""
    if len(recorded) != len(truths):
        raise ValueError(f"{len(recorded)} recorded episodes but {len(truths)} truths")
    per_ep = [frame_label_error(r, t.clean_actions) for r, t in zip(recorded, truths, strict=True)]
    frames = np.concatenate(per_ep) if per_ep else np.zeros(0)
    return {
        "label_error_mean": float(frames.mean()) if frames.size else 0.0,
        "label_error_definition": "mean over frames of mean_i |recorded_i - clean_expert_i|",
        "frames": int(frames.size),
        "attempts": int(attempts),
        "failed_or_truncated_attempts": int(failed_attempts),
        "truncated_attempts": int(truncated_attempts),
        "failed_share": failed_attempts / attempts if attempts else 0.0,
        "kept_failed_share": float(np.mean([not t.success for t in truths])) if truths else 0.0,
        "episodes": [
            {"label_error": float(e.mean()), "success": t.success, "truncated": t.truncated,
             "frames": int(e.size)}
            for e, t in zip(per_ep, truths, strict=True)
        ],
    }  # fmt: skip


def write_clean_actions(root: Path | str, truths: Sequence[EpisodeTruth]) -> None:
    """``meta/clean_actions.npy``: the clean labels of every frame, in dataset frame order."""
    arr = np.concatenate([t.clean_actions for t in truths]).astype(np.float32)
    path = Path(root) / CLEAN_ACTIONS_PATH
    path.parent.mkdir(parents=True, exist_ok=True)
    np.save(path, arr, allow_pickle=False)
