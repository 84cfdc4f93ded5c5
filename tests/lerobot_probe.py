"""Loads exported datasets with LeRobot itself; run by ``tests/test_data_export.py`` with the
LeRobot venv's interpreter (``scripts/lerobot-venv``), never imported by the project's tests.

Usage: ``python tests/lerobot_probe.py REQUEST_JSON``; REQUEST is ``{"datasets": {repo_id: root},
"multi_root": OUT, "indices": [...], "chunk": K}``. Prints one line ``PROBE_JSON {...}`` with what
LeRobot read: per dataset its length, episodes, fps, features, tasks, episode frame ranges, the
items at ``indices`` (and the last one), an action chunk of K steps at the first frame and at the
last frame of episode 0 (``delta_timestamps``), the one-episode subset ``episodes=[1]``; and the
length of a ``MultiLeRobotDataset`` over all of them. Needs no hub access (``HF_HUB_OFFLINE=1``).
"""

from __future__ import annotations

import json
import sys
from typing import Any

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.datasets.multi_dataset import MultiLeRobotDataset


def _plain(v: Any) -> Any:
    if isinstance(v, torch.Tensor):
        return v.tolist()
    return v


def _item(x: dict[str, Any]) -> dict[str, Any]:
    return {k: _plain(v) for k, v in x.items()}


def probe(repo_id: str, root: str, indices: list[int], chunk: int) -> dict[str, Any]:
    ds = LeRobotDataset(repo_id, root=root)
    n = len(ds)
    eps = ds.meta.episodes
    frm = [int(v) for v in eps["dataset_from_index"]]
    to = [int(v) for v in eps["dataset_to_index"]]
    items = {str(i): _item(ds[i]) for i in [*indices, n - 1] if 0 <= i < n}
    dt = [k / ds.fps for k in range(chunk)]
    chunked = LeRobotDataset(repo_id, root=root, delta_timestamps={"action": dt})
    first, last0 = chunked[0], chunked[to[0] - 1]
    one = LeRobotDataset(repo_id, root=root, episodes=[1])
    return {
        "len": n,
        "num_episodes": ds.num_episodes,
        "fps": ds.fps,
        "features": sorted(ds.meta.features),
        "tasks": [str(t) for t in ds.meta.tasks.index],
        "from": frm,
        "to": to,
        "items": items,
        "stats_action_mean": _plain(torch.as_tensor(ds.meta.stats["action"]["mean"])),
        "chunk_first": _plain(first["action"]),
        "chunk_first_pad": _plain(first["action_is_pad"]),
        "chunk_last0": _plain(last0["action"]),
        "chunk_last0_pad": _plain(last0["action_is_pad"]),
        "episode1_len": len(one),
        "episode1_first": _item(one[0]),
    }


def main() -> None:
    req = json.loads(sys.argv[1])
    out: dict[str, Any] = {
        repo_id: probe(repo_id, root, req["indices"], req["chunk"])
        for repo_id, root in req["datasets"].items()
    }
    multi = MultiLeRobotDataset(list(req["datasets"]), root=req["multi_root"])
    out["__multi__"] = {"len": len(multi), "last_dataset_index": _plain(multi[len(multi) - 1]
                                                                        ["dataset_index"])}
    print("PROBE_JSON " + json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
