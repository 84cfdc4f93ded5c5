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


FULL_DISK = """
import sys, torch
from policies.files import atomic_torch_save
try:
    atomic_torch_save({"w": torch.zeros(1_000_000)}, sys.argv[1])
except OSError as e:
    print(e)
    sys.exit(3)
"""


def test_a_full_disk_says_no_space_left_on_device(tmp_path: Path) -> None:
    """Issue 33, case 11: on a real full file system (a 256 KiB tmpfs) the one line says so,
    instead of torch's writer internals."""
    import pytest

    mnt = tmp_path / "full"
    mnt.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)],
                             capture_output=True)
    if mounted.returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        target = mnt / "policy.pt"
        out = subprocess.run(
            [sys.executable, "-c", FULL_DISK, str(target)],
            capture_output=True,
            text=True,
            cwd=Path(__file__).resolve().parents[2],
            timeout=120,
        )
        assert out.returncode == 3, out.stderr
        line = out.stdout.strip()
        assert line.startswith(f"cannot write checkpoint {target}: "), line
        assert "No space left on device" in line, line
        assert sorted(p.name for p in mnt.iterdir()) == []
    finally:
        subprocess.run(["umount", str(mnt)], check=False)
