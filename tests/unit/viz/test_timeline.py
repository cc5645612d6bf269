"""Places along a drive: the sticky HMM filter recovers a place change the raw argmax flickers over."""

import numpy as np
import pytest

from mpo_lightning.core.errors import ConfigError
from mpo_lightning.viz.timeline import ema_filter, hmm_filter, smooth


def flickering_drive(seed=0, n=80, switch=40, k=6):
    """Residential (4) then urban (5); one scan in four, the classifier prefers a random other
    category (0.45 against the true one's 0.3)."""
    rng = np.random.default_rng(seed)
    truth = np.where(np.arange(n) < switch, 4, 5)
    probs = np.full((n, k), 0.4 / (k - 1))
    probs[np.arange(n), truth] = 0.6
    wrong = rng.random(n) < 0.25
    other = (truth + rng.integers(1, k, n)) % k
    probs[wrong] = 0.25 / (k - 2)
    probs[wrong, truth[wrong]] = 0.3
    probs[wrong, other[wrong]] = 0.45
    return probs, truth


def test_the_sticky_filter_recovers_the_one_switch_where_the_argmax_flickers():
    probs, truth = flickering_drive()
    raw = probs.argmax(1)
    assert (raw != truth).sum() >= 10  # the raw argmax flickers
    filtered = hmm_filter(probs, 0.95).argmax(1)
    wrong = np.nonzero(filtered != truth)[0]
    assert len(wrong) <= 3 and all(40 <= i < 44 for i in wrong)  # only just after the switch
    assert np.allclose(hmm_filter(probs).sum(1), 1)
    # causal: the beliefs up to t do not depend on what comes after t
    assert np.allclose(hmm_filter(probs[:30]), hmm_filter(probs)[:30])


def test_ema_and_the_checks():
    probs, truth = flickering_drive(1)
    assert (ema_filter(probs, 0.3).argmax(1) != truth).sum() < (probs.argmax(1) != truth).sum()
    assert smooth(probs, "none") is probs
    for bad in (lambda: smooth(probs, "kalman"), lambda: hmm_filter(probs, 1.0),
                lambda: ema_filter(probs, 0.0)):
        with pytest.raises(ConfigError):
            bad()
