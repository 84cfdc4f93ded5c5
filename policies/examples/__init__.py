"""Example outside policies for ``bench eval`` (policies/outside.py documents the protocol)."""
