from __future__ import annotations

from pathlib import Path

import pytest

from policies.synthetic import write_synthetic


@pytest.fixture(scope="session")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """Tiny synthetic datasets: two clean ones (one with two embodiments), one noisy-label one, a
    clean held-out one collected with another seed."""
    root: Path = tmp_path_factory.mktemp("corpus")
    tasks = ("lift", "stack")
    out = {
        "clean": write_synthetic(root / "clean", 12, 30, seed=1, embodiments=("Panda", "Sawyer"),
                                 tasks=tasks),
        "clean2": write_synthetic(root / "clean2", 8, 25, seed=2, embodiments=("Panda",),
                                  tasks=("lift",), all_tasks=tasks),
        "noisy": write_synthetic(root / "noisy", 12, 30, seed=3, embodiments=("Panda", "Sawyer"),
                                 tasks=tasks, label_noise=0.4, corrupt_fraction=0.4),
        "heldout": write_synthetic(root / "heldout", 10, 30, seed=99,
                                   embodiments=("Panda", "Sawyer"), tasks=tasks),
    }
    return {k: str(v) for k, v in out.items()}
