"""Load a dataset with lerobot's own LeRobotDataset (run with the throwaway lerobot venv).

Usage: python lerobot_check.py DATASET_DIR  -> prints one JSON line of what lerobot saw.
"""

import json
import sys
from pathlib import Path

from lerobot.datasets.lerobot_dataset import LeRobotDataset

root = Path(sys.argv[1])
ds = LeRobotDataset(f"local/{root.name}", root=root)
item = ds[7]
ep = ds.meta.episodes[1]
print(
    json.dumps(
        {
            "num_frames": ds.num_frames,
            "num_episodes": ds.num_episodes,
            "fps": ds.fps,
            "features": sorted(ds.features),
            "item7_task": item["task"],
            "item7_embodiment": item["embodiment"],
            "item7_action": item["action"].tolist(),
            "item7_state_shape": list(item["observation.state"].shape),
            "item7_success": bool(item["success"]),
            "episode1": {k: ep[k] for k in ("length", "tasks", "dataset_from_index")},
            "stats_keys": sorted(ds.meta.stats["action"]),
        }
    )
)
