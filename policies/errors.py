"""One error type for the policies package: one-line messages naming the culprit."""

from __future__ import annotations


class PolicyError(ValueError):
    """Bad input to the policies package (a malformed dataset, a bad config key, ...)."""
