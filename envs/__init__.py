"""PyramidBench simulator side: tasks, scripted experts, data collection."""

import logging

# robosuite announces at import time that it has no private macro file and no optional extras
# (robosuite_models, mink IK); none of that matters here and it buried `bench`'s own output.
# Its other warnings still get through.
_IMPORT_NOISE = ("private macro file", "setup_macros.py", "robosuite_models", "mink-based")


class _DropImportNoise(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        return not any(s in text for s in _IMPORT_NOISE)


logging.getLogger("robosuite_logs").addFilter(_DropImportNoise())
