"""The committed scipy fixture must equal a fresh regeneration, so it cannot drift silently."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GEN = ROOT / "tests" / "reference" / "gen_stats_reference.py"


def _generator():  # noqa: ANN202
    spec = importlib.util.spec_from_file_location("gen_stats_reference", GEN)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_committed_fixture_equals_regenerated() -> None:
    gen = _generator()
    committed = json.loads(gen.FIXTURE.read_text())
    fresh = json.loads(gen.render())
    assert committed == fresh, "run tests/reference/gen_stats_reference.py and commit the result"


def test_fixture_covers_every_function_the_rust_test_reads() -> None:
    committed = json.loads(_generator().FIXTURE.read_text())
    for key in [
        "welch",
        "t_sf",
        "t_ppf",
        "norm_ppf",
        "norm_cdf",
        "betainc",
        "wilson95",
        "fisher_less",
        "mde_proportions",
        "mde_seeds",
        "msprt",
        "sign_test",
        "mde_drop",
    ]:
        assert committed[key], key
