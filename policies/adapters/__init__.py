"""Adapters that bring policies made elsewhere to ``bench eval --policy`` (``lerobot_policy``:
LeRobot's saved policy folders)."""
