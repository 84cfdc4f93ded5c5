"""policies.mixture returns exactly what `bench weights --json` prints; its update is Eq. 7."""

import json
import subprocess

import numpy as np
import pytest

from policies import mixture


def cli(*args: str) -> dict:
    out = subprocess.run([mixture.bench_binary(), *args, "--json"], capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout)


Q = [0.91, 1.7, 0.35, 2.4, 1.1, 0.62]
SIZES = [120, 40, 300, 25, 80, 200]


@pytest.mark.parametrize("method", ["pyramidmix", "uniform", "temperature", "quality-filter",
                                    "pyramidmix-coverage", "octo-size-weighted"])
def test_helper_equals_the_binary(method: str) -> None:
    got = mixture.weights(method, Q, sizes=SIZES, diversity=[1, 2, 1, 1, 3, 1], beta=0.399)
    want = cli("weights", "--method", method, "--quality", "0.91,1.7,0.35,2.4,1.1,0.62",
               "--sizes", "120,40,300,25,80,200", "--diversity", "1,2,1,1,3,1",
               "--beta", "0.399")
    assert got == want  # every number bit for bit
    assert abs(sum(got["weights"]) - 1.0) < 1e-12


def test_update_is_eq7_and_equals_the_binary() -> None:
    mix = mixture.Mixture("pyramidmix", Q, sizes=SIZES, eta=0.1)
    assert mix.online and mix.k == 3
    w0 = np.array(mix.tier_weights)
    g = [0.42, -0.13, 0.97]
    mix.update(g)
    want = cli("weights", "--method", "pyramidmix", "--quality", "0.91,1.7,0.35,2.4,1.1,0.62",
               "--sizes", "120,40,300,25,80,200", "--eta", "0.1",
               "--tier-weights", ",".join(repr(x) for x in w0), "--alignment", "0.42,-0.13,0.97")
    assert mix.state == want and want["updated"] is True
    # Eq. (7) by hand: w_k exp(eta G_k) / sum_j w_j exp(eta G_j)
    hand = w0 * np.exp(0.1 * np.array(g))
    hand /= hand.sum()
    np.testing.assert_allclose(mix.tier_weights, hand, rtol=1e-14, atol=0)
    # dataset weight = its tier's weight x its (unchanged) share of the tier
    tiers = np.array(mix.tier_of)
    first = mixture.weights("pyramidmix", Q, sizes=SIZES, eta=0.1)
    share = np.array(first["weights"]) / w0[tiers - 1]
    np.testing.assert_allclose(mix.dataset_weights, hand[tiers - 1] * share, rtol=1e-13)
    # a second update starts from the first one's weights
    mix.update([0.0, 0.0, 0.0])
    np.testing.assert_allclose(mix.tier_weights, hand, rtol=1e-15)
    assert mix.updates == 2


def test_static_strategies_keep_their_weights_and_bad_input_is_named() -> None:
    mix = mixture.Mixture("uniform", Q)
    before = mix.dataset_weights
    assert mix.update([0.5] * mix.k) == before and not mix.state["updated"]
    with pytest.raises(mixture.BenchWeightsError, match="G_2"):
        mixture.weights("pyramidmix", [3.0, 2.0, 1.0], alignment=[0.1, 1.5, 0.0])
    with pytest.raises(mixture.BenchWeightsError, match="tier-weights"):
        mixture.weights("pyramidmix", [3.0, 2.0, 1.0], tier_weights=[0.5, 0.5, 0.5])
    with pytest.raises(mixture.BenchWeightsError, match="nosuch"):
        mixture.weights("nosuch", [1.0])
    with pytest.raises(TypeError, match="colour"):
        mixture.weights("uniform", [1.0], colour=1)


def test_anchored_update_stays_within_its_factor() -> None:
    mix = mixture.Mixture("pyramidmix-anchored", [3.0, 2.0, 1.0], anchor_factor=1.5)
    w_star = np.array(mix.tier_weights)
    low = np.array(mix.state["anchor_bounds"]["low"])
    high = np.array(mix.state["anchor_bounds"]["high"])
    np.testing.assert_allclose(low, w_star / 1.5, rtol=1e-12)
    np.testing.assert_allclose(high, w_star * 1.5, rtol=1e-12)
    for _ in range(30):  # Eq. (7) alone would run to Tier 3 under these alignments
        w = np.array(mix.update([-1.0, -1.0, 1.0]))
        tiers = np.array(mix.tier_weights)
        assert np.all(tiers >= low - 1e-12) and np.all(tiers <= high + 1e-12)
        assert abs(w.sum() - 1.0) < 1e-12
    np.testing.assert_allclose(mix.tier_weights[2], high[2], rtol=1e-12)
