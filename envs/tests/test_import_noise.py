"""robosuite's import-time notices are dropped; its other warnings are not."""

import logging

import pytest

import envs  # noqa: F401  (installs the filter)


def test_import_notices_are_dropped_and_other_warnings_kept(
    caplog: pytest.LogCaptureFixture,
) -> None:
    log = logging.getLogger("robosuite_logs")
    with caplog.at_level(logging.WARNING, logger="robosuite_logs"):
        log.warning("No private macro file found!")
        log.warning("Could not import robosuite_models. Some robots may not be available.")
        log.warning("joint limit reached")
    assert [r.getMessage() for r in caplog.records] == ["joint limit reached"]
