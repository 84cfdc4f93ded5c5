"""Atomic file writes shared by the trainer (checkpoints) and the policy export (policy files)."""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import torch


def atomic_torch_save(obj: Any, path: str | os.PathLike[str]) -> None:
    """``torch.save`` to a temporary sibling, fsync, then rename over ``path``. A failed write
    (disk full...) removes the temporary file and raises one ``OSError`` line naming ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    # Serialised in memory first, then written by Python: a full disk is then an OSError that
    # says "No space left on device" (torch's own writer reports it as an internal error).
    buf = io.BytesIO()
    torch.save(obj, buf)
    try:
        with tmp.open("wb") as f:
            f.write(buf.getbuffer())
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except (OSError, RuntimeError) as e:  # torch's writer reports disk-full as RuntimeError
        tmp.unlink(missing_ok=True)
        reason = " ".join(str(e).split()) or type(e).__name__
        raise OSError(f"cannot write checkpoint {path}: {reason}") from None
