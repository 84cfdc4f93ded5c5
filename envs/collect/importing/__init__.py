"""Checks for ``bench data import``: an external dataset is held to what a manifest entry is held
to (see ``validate``). A sub-package on purpose: it decides nothing about how a demonstration is
collected, so it stays outside the corpus code hash (``envs/collect/*.py``)."""
