"""What a ``MixtureSampler`` draws, read through a ``DataLoader`` over a ``ConcatDataset``.

``draw(datasets, weights, seed, num_samples)`` is the shared path: ``test_sampling.py`` runs it on
our reader's frames in the project's venv, and, as a script in the LeRobot venv
(``scripts/lerobot-venv``), on LeRobot's own ``LeRobotDataset`` objects:
``python policies/tests/lerobot_sampler_probe.py REQUEST_JSON`` with REQUEST ``{"roots": [[repo_id,
root], ...], "weights": [...], "seed": s, "num_samples": n}`` prints one line ``PROBE_JSON {...}``.
Needs no hub access (``HF_HUB_OFFLINE=1``).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from torch.utils.data import ConcatDataset, DataLoader, Dataset

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:  # run as a script from the LeRobot venv
    sys.path.insert(0, str(ROOT))

from policies.sampling import MixtureSampler  # noqa: E402


def draw(datasets: Sequence[Dataset[Any]], weights: Sequence[float], seed: int,
         num_samples: int) -> dict[str, Any]:
    """The sampler's global indices of pass 0 and, per drawn item, what the loader returned:
    ``index`` (the dataset's own frame index), ``episode_index``, ``action``,
    ``observation.state``."""
    sampler = MixtureSampler(datasets, weights, num_samples=num_samples, seed=seed)
    loader = DataLoader(ConcatDataset(datasets), sampler=sampler, batch_size=64)
    items: dict[str, list[Any]] = {"index": [], "episode_index": [], "action": [],
                                   "observation.state": []}
    for batch in loader:
        for key, values in items.items():
            values.extend(batch[key].tolist())
    sampler.set_epoch(0)
    return {"drawn": list(sampler), "items": items, "offsets": list(sampler.offsets)}


def main() -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    req = json.loads(sys.argv[1])
    datasets = [LeRobotDataset(repo_id, root=root) for repo_id, root in req["roots"]]
    out = draw(datasets, req["weights"], req["seed"], req["num_samples"])
    out["lengths"] = [len(d) for d in datasets]
    print("PROBE_JSON " + json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
