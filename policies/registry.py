"""Policy models by name: ``@register("name")`` on a class, or ``"package.module:Class"`` in config.

A registered class is built as ``cls(spec: ModelSpec, **model_params)`` and must provide
``loss(batch)``, ``act(batch)``, ``state_dict()``, ``load_state_dict()`` and ``parameters()``
(see ``policies.models.base``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any, TypeVar

from policies.errors import PolicyError

T = TypeVar("T", bound=type)

_REGISTRY: dict[str, type] = {}


def register(name: str) -> Callable[[T], T]:
    """Class decorator: make the class trainable and loadable as ``model = name``."""

    def wrap(cls: T) -> T:
        prev = _REGISTRY.get(name)
        if prev is not None and prev is not cls and (
            prev.__module__, prev.__qualname__) != (cls.__module__, cls.__qualname__):
            raise PolicyError(f"policy name {name!r} is already registered by {prev.__module__}")
        _REGISTRY[name] = cls
        return cls

    return wrap


def names() -> list[str]:
    _builtins()
    return sorted(_REGISTRY)


def _builtins() -> None:
    importlib.import_module("policies.models")


def resolve(name: str) -> type:
    """The class for a registered name or a ``module:Class`` path (importing the module, which
    also runs any ``@register`` in it)."""
    _builtins()
    if name in _REGISTRY:
        return _REGISTRY[name]
    if ":" in name:
        mod_name, _, attr = name.partition(":")
        try:
            mod = importlib.import_module(mod_name)
        except ImportError as e:
            raise PolicyError(f"policy {name!r}: cannot import {mod_name!r} ({e})") from None
        cls = getattr(mod, attr, None)
        if not isinstance(cls, type):
            raise PolicyError(f"policy {name!r}: {mod_name!r} has no class {attr!r}")
        return cls
    raise PolicyError(f"policy {name!r}: not registered (known: {', '.join(sorted(_REGISTRY))})")


def build(name: str, spec: Any, params: dict[str, Any]) -> Any:
    cls = resolve(name)
    try:
        model = cls(spec, **params)
    except TypeError as e:
        raise PolicyError(f"policy {name!r}: bad model_params ({e})") from None
    for attr in ("loss", "act", "state_dict", "load_state_dict", "parameters"):
        if not callable(getattr(model, attr, None)):
            raise PolicyError(f"policy {name!r}: class {cls.__qualname__} has no {attr}()")
    return model
