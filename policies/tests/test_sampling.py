"""policies.sampling: draw frequencies against binomial intervals (scipy), determinism, index
ranges, weight updates through the bench binary (policies.mixture), the batch counts of Algorithm
1, the error messages, and frames read through our reader and LeRobot's loader."""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch
from scipy import stats
from torch.utils.data import ConcatDataset, DataLoader, Dataset

from envs.collect.lerobot_v3 import EpisodeData, RawDataset, read_frames, write_dataset
from policies import mixture
from policies.sampling import MixtureBatchSampler, MixtureSampler, SamplingError, batch_counts
from policies.tests.lerobot_sampler_probe import draw

ROOT = Path(__file__).resolve().parents[2]
LEROBOT_PY = Path(os.environ.get("PYRAMIDBENCH_LEROBOT_PYTHON")
                  or ROOT / ".venv-lerobot" / "bin" / "python")


class Sized:
    def __init__(self, n: int) -> None:
        self.n = n

    def __len__(self) -> int:
        return self.n


SIZES = [50, 7, 0, 300]  # an empty dataset, with weight 0
W = [0.55, 0.3, 0.0, 0.15]


def dataset_of(indices: np.ndarray, sizes: list[int]) -> np.ndarray:
    """Which dataset a global index belongs to, from the ConcatDataset layout (independent of the
    sampler's own ``locate``)."""
    return np.searchsorted(np.cumsum(sizes), indices, side="right")


def assert_binomial(counts: np.ndarray, n: int, w: list[float]) -> None:
    """Every count inside the 99.9% interval of Binomial(n, w_k) (scipy)."""
    for k, (c, p) in enumerate(zip(counts, w, strict=True)):
        lo, hi = stats.binom.interval(0.999, n, p)
        assert lo <= c <= hi, f"dataset {k}: {c} draws of {n}, 99.9% interval [{lo}, {hi}]"


def test_frequencies_follow_the_weights_and_indices_stay_in_range() -> None:
    n = 200_000
    # seed 0; with three 99.9% intervals about 1 seed in 300 falls outside one of them (seed 3
    # does: dataset 1 at +3.5 sd; over seeds 0..39 the z-scores have mean ~0 and sd ~1)
    s = MixtureSampler([Sized(m) for m in SIZES], W, num_samples=n, seed=0)
    idx = np.array(list(s))
    assert len(s) == n == idx.size
    assert idx.min() >= 0 and idx.max() < sum(SIZES)
    k = dataset_of(idx, SIZES)
    counts = np.bincount(k, minlength=len(SIZES))
    assert counts[2] == 0
    assert_binomial(counts, n, W)
    # uniform inside each dataset: chi-square against equal cell probabilities
    ends = np.cumsum(SIZES)
    for j in (0, 1, 3):
        local = idx[k == j] - (ends[j] - SIZES[j])
        assert local.min() >= 0 and local.max() < SIZES[j]
        cells = np.bincount(local, minlength=SIZES[j])
        assert stats.chisquare(cells).pvalue > 1e-3, j
    # locate agrees with the ConcatDataset layout
    for g in idx[:500]:
        kk, local = s.locate(int(g))
        assert kk == dataset_of(np.array([g]), SIZES)[0] and local == g - (ends[kk] - SIZES[kk])


def test_default_length_and_a_single_dataset() -> None:
    s = MixtureSampler([Sized(4), Sized(6)], [0.5, 0.5])
    assert len(s) == 10
    one = MixtureSampler([Sized(3)], [1.0], num_samples=60)
    assert sorted(set(one)) == [0, 1, 2]


def test_determinism() -> None:
    def make(seed: int) -> MixtureSampler:
        return MixtureSampler([Sized(m) for m in SIZES], W, num_samples=2000, seed=seed)

    a, b, c = make(7), make(7), make(8)
    first = list(a)
    assert first == list(b)
    assert first != list(c)
    second = list(a)  # the next pass draws other indices ...
    assert second != first
    a.set_epoch(0)  # ... and set_epoch replays a pass
    assert list(a) == first and list(a) == second


def test_set_weights_changes_the_frequencies() -> None:
    n = 100_000
    s = MixtureSampler([Sized(m) for m in SIZES], W, num_samples=n, seed=1)
    new = [0.1, 0.2, 0.0, 0.7]
    s.set_weights(new)
    counts = np.bincount(dataset_of(np.array(list(s)), SIZES), minlength=len(SIZES))
    assert_binomial(counts, n, new)
    with pytest.raises(AssertionError):  # the interval tells the two mixtures apart
        assert_binomial(counts, n, W)


def test_update_goes_through_the_bench_binary() -> None:
    q, sizes = [3.0, 1.5, 0.5], [12, 12, 12]
    mix = mixture.Mixture("pyramidmix", q, sizes=sizes)
    s = MixtureSampler.from_mixture(mix, [Sized(40), Sized(30), Sized(20)], num_samples=100_000)
    assert list(s.weights) == mix.dataset_weights
    w0 = mix.tier_weights
    g = [0.9, 0.2, -0.4]
    got = s.update(g)
    want = mixture.weights("pyramidmix", q, sizes=sizes, tier_weights=w0, alignment=g)
    assert list(got) == list(s.weights) == want["weights"] == mix.dataset_weights
    assert want["updated"] and mix.updates == 1
    counts = np.bincount(dataset_of(np.array(list(s)), [40, 30, 20]), minlength=3)
    assert_binomial(counts, 100_000, want["weights"])
    plain = MixtureSampler([Sized(1)], [1.0])
    with pytest.raises(SamplingError, match="from_mixture"):
        plain.update([0.5])
    with pytest.raises(SamplingError, match="3 weights for 2 datasets"):
        MixtureSampler.from_mixture(mix, [Sized(4), Sized(4)])


def test_batch_counts_by_hand() -> None:
    # w B = 45.2224, 15.7952, 2.9824: floors 45, 15, 2, R = 2, fractional parts .2224 .7952 .9824
    w = [0.7066, 0.2468, 0.0466]
    assert batch_counts(w, 64, 0.3) == [45, 16, 3]  # points 0.3, 1.3 in [.2224,1.0176), [.., 2)
    assert batch_counts(w, 64, 0.1) == [46, 15, 3]  # 0.1 in [0, .2224); 1.1 in [1.0176, 2)
    assert batch_counts(w, 64, 0.0) == [46, 16, 2]  # 0 and 1 fall in datasets 0 and 1
    assert batch_counts([0.5, 0.5, 0.0], 7, 0.99) == [3, 4, 0]
    assert batch_counts([0.25, 0.75], 8, 0.5) == [2, 6]  # no remainder


def test_batch_sampler_counts_are_w_b_in_expectation() -> None:
    w, bsz, nb = [0.7066, 0.2468, 0.0466], 64, 20_000
    sizes = [30, 500, 9]
    s = MixtureBatchSampler([Sized(m) for m in sizes], w, batch_size=bsz, num_batches=nb, seed=5)
    batches = list(s)
    assert len(s) == nb == len(batches)
    per = np.array([np.bincount(dataset_of(np.array(b), sizes), minlength=3) for b in batches])
    assert (per.sum(axis=1) == bsz).all()
    exact = np.array(w) * bsz
    assert ((per == np.floor(exact)) | (per == np.ceil(exact))).all()
    # the extra sample of dataset k is Bernoulli(frac_k) per batch: binomial over nb batches
    extra = (per - np.floor(exact)).sum(axis=0)
    assert_binomial(extra, nb, list(exact - np.floor(exact)))
    flat = np.concatenate(batches)
    assert flat.min() >= 0 and flat.max() < sum(sizes)
    assert [list(b) for b in MixtureBatchSampler([Sized(m) for m in sizes], w, batch_size=bsz,
                                                 num_batches=50, seed=5)] == batches[:50]
    mix = mixture.Mixture("uniform", [1.0, 2.0, 3.0])
    bs = MixtureBatchSampler.from_mixture(mix, [Sized(m) for m in sizes], batch_size=9,
                                          num_batches=3)
    assert all(np.bincount(dataset_of(np.array(b), sizes), minlength=3).tolist() == [3, 3, 3]
               for b in bs)


@pytest.mark.parametrize(("weights", "sizes", "message"), [
    ([0.5, 0.5], [3, 3, 3], "2 weights for 3 datasets"),
    ([0.5, -0.1, 0.6], [3, 3, 3], "weight of dataset 1 is -0.1"),
    ([0.5, math.nan, 0.5], [3, 3, 3], "weight of dataset 1 is nan"),
    ([0.5, 0.5, math.inf], [3, 3, 3], "weight of dataset 2 is inf"),
    ([0.5, 0.3, 0.1], [3, 3, 3], "weights sum to 0.9"),
    ([0.0, 0.0, 0.0], [3, 3, 3], "weights sum to 0.0"),
    ([0.5, 0.2, 0.3], [3, 0, 3], "dataset 1 is empty but has weight 0.2"),
    ([], [], "no datasets"),
])
def test_bad_weights_are_named_in_one_line(weights: list[float], sizes: list[int],
                                           message: str) -> None:
    with pytest.raises(SamplingError, match=message) as e:
        MixtureSampler([Sized(m) for m in sizes], weights)
    assert "\n" not in str(e.value)
    if sizes:  # the same checks guard set_weights, and leave the old weights in place
        ok = [1.0 / len(sizes)] * len(sizes) if 0 not in sizes else [0.5, 0.0, 0.5]
        s = MixtureSampler([Sized(m) for m in sizes], ok)
        with pytest.raises(SamplingError, match=message):
            s.set_weights(weights)
        assert list(s.weights) == ok


def test_other_bad_input_is_named() -> None:
    with pytest.raises(SamplingError, match=r"dataset 1 \(noisy\) is empty"):
        MixtureSampler([Sized(2), Sized(0)], [0.5, 0.5], names=["clean", "noisy"])
    with pytest.raises(SamplingError, match="num_samples is 0"):
        MixtureSampler([Sized(2)], [1.0], num_samples=0)
    with pytest.raises(SamplingError, match="batch_size is 0"):
        MixtureBatchSampler([Sized(2)], [1.0], batch_size=0, num_batches=1)
    with pytest.raises(SamplingError, match="1 names for 2 datasets"):
        MixtureSampler([Sized(2), Sized(2)], [0.5, 0.5], names=["a"])
    with pytest.raises(SamplingError, match="index 4 outside 0..3"):
        MixtureSampler([Sized(2), Sized(2)], [0.5, 0.5]).locate(4)
    assert sum([0.7, 0.2, 0.1]) != 1.0  # float sums: accepted within the tolerance
    MixtureSampler([Sized(1)] * 3, [0.7, 0.2, 0.1])


# ------------------------------------------------------------- real datasets (LeRobot v3.0)

SHAPES = (39, 4)  # MetaWorld-shaped frames: other shapes than the robosuite corpus's 40 / 7
LENGTHS = ([20, 25, 18], [30, 30], [12, 15, 9, 14])


def write_metaworld_like(root: Path, k: int, lengths: list[int]) -> Path:
    rng = np.random.default_rng(k)
    eps = [EpisodeData("push", "Sawyer", rng.normal(size=(t, SHAPES[0])).astype(np.float32),
                       rng.uniform(-1, 1, (t, SHAPES[1])).astype(np.float32),
                       np.ones(t, bool), seed=i) for i, t in enumerate(lengths)]
    return write_dataset(root / f"mw{k}", eps, fps=80, profile="synthetic", robot_type="Sawyer")


@pytest.fixture(scope="module")
def lerobot_dirs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    root = tmp_path_factory.mktemp("sampling")
    return [write_metaworld_like(root, k, list(lens)) for k, lens in enumerate(LENGTHS)]


class ReaderFrames(Dataset[dict[str, Any]]):
    """Frames of one dataset through our reader, keyed like LeRobot's items."""

    def __init__(self, raw: RawDataset) -> None:
        self.raw = raw

    def __len__(self) -> int:
        return self.raw.n_frames

    def __getitem__(self, i: int) -> dict[str, Any]:
        return {"index": i, "episode_index": int(self.raw.episode[i]),
                "action": torch.tensor(self.raw.action[i]),
                "observation.state": torch.tensor(self.raw.state[i])}


def parquet_rows(root: Path) -> dict[str, np.ndarray]:
    """The data files as written, straight from pyarrow (not through our reader), by ``index``."""
    t = pq.read_table(next((root / "data").rglob("*.parquet")))
    order = np.argsort(t.column("index").to_numpy())
    return {"episode_index": t.column("episode_index").to_numpy()[order],
            "action": np.asarray(t.column("action").to_pylist(), np.float32)[order],
            "observation.state": np.asarray(t.column("observation.state").to_pylist(),
                                            np.float32)[order]}


WEIGHTS = [0.5, 0.15, 0.35]


def check_items(got: dict[str, Any], dirs: list[Path]) -> None:
    """What the loader returned for each drawn index is that dataset's row (pyarrow's view); the
    datasets are drawn by their weights."""
    sizes = [sum(lens) for lens in LENGTHS]
    drawn = np.array(got["drawn"])
    assert got["offsets"] == list(np.cumsum([0, *sizes[:-1]]))
    k = dataset_of(drawn, sizes)
    local = drawn - np.array(got["offsets"])[k]
    rows = [parquet_rows(d) for d in dirs]
    items = got["items"]
    assert len(items["index"]) == drawn.size
    for j, (kk, i) in enumerate(zip(k, local, strict=True)):
        assert items["index"][j] == i and 0 <= i < sizes[kk]
        assert items["episode_index"][j] == rows[kk]["episode_index"][i]
        assert np.array_equal(np.asarray(items["action"][j], np.float32), rows[kk]["action"][i])
        assert np.array_equal(np.asarray(items["observation.state"][j], np.float32),
                              rows[kk]["observation.state"][i])
    assert_binomial(np.bincount(k, minlength=3), drawn.size, WEIGHTS)


def test_frames_through_our_reader(lerobot_dirs: list[Path]) -> None:
    frames = [ReaderFrames(read_frames(d)) for d in lerobot_dirs]
    assert [len(f) for f in frames] == [sum(lens) for lens in LENGTHS]
    assert frames[0].raw.action.shape[1] == SHAPES[1]
    check_items(draw(frames, WEIGHTS, seed=11, num_samples=3000), lerobot_dirs)
    # the batch variant through a DataLoader: per-batch counts of each dataset by its weights
    bs = MixtureBatchSampler(frames, WEIGHTS, batch_size=20, num_batches=5, seed=2)
    for batch in DataLoader(ConcatDataset(frames), batch_sampler=bs):
        assert batch["action"].shape == (20, SHAPES[1])


@pytest.mark.skipif(not LEROBOT_PY.is_file(),
                    reason=f"no LeRobot venv at {LEROBOT_PY}: make it with scripts/lerobot-venv "
                    "(lerobot 0.6.1 needs Python >= 3.12 and numpy >= 2, so it cannot join the "
                    "project's venv)")
def test_lerobot_loads_what_the_sampler_draws(lerobot_dirs: list[Path], tmp_path: Path) -> None:
    req = {"roots": [[f"local/{d.name}", str(d)] for d in lerobot_dirs], "weights": WEIGHTS,
           "seed": 11, "num_samples": 3000}
    hf = tmp_path / "hf-home"
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1", "HF_HOME": str(hf),
           "HF_LEROBOT_HOME": str(hf / "lerobot")}
    r = subprocess.run([str(LEROBOT_PY), str(ROOT / "policies/tests/lerobot_sampler_probe.py"),
                        json.dumps(req)], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-4000:]
    line = [x for x in r.stdout.splitlines() if x.startswith("PROBE_JSON ")][-1]
    got = json.loads(line[len("PROBE_JSON "):])
    assert got["lengths"] == [sum(lens) for lens in LENGTHS]
    check_items(got, lerobot_dirs)
