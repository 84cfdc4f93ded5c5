"""Built-in policy models (importing this registers ``mlp`` and ``transformer``)."""

from policies.models import mlp, transformer  # noqa: F401
from policies.models.base import ModelSpec, PolicyModel

__all__ = ["ModelSpec", "PolicyModel"]
