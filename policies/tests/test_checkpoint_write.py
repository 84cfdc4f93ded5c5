"""A checkpoint write that hits a real short write (RLIMIT_FSIZE, the kernel's EFBIG, as a full
disk gives ENOSPC) fails in one line naming the checkpoint's path and leaves no temporary file."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPT = """
import resource, signal, sys, torch
from policies.files import atomic_torch_save
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
try:
    atomic_torch_save({"w": torch.zeros(100_000)}, sys.argv[1])
except OSError as e:
    print(e)
    sys.exit(3)
"""


def test_a_short_write_names_the_checkpoint_path(tmp_path: Path) -> None:
    target = tmp_path / "run" / "policy.pt"
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(target)],
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parents[2],
        timeout=120,
    )
    assert out.returncode == 3, out.stderr
    line = out.stdout.strip()
    assert line.startswith(f"cannot write checkpoint {target}: "), line
    assert "\n" not in line
    assert sorted(p.name for p in target.parent.iterdir()) == []
