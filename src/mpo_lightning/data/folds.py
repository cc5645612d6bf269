"""Cross-validation over scanning sets: fold k tests on set k of every category."""

from __future__ import annotations

import numpy as np

from ..core.errors import ConfigError


def fold_split(categories: np.ndarray, sets: np.ndarray, fold: int, val: str = "set",
               val_fraction: float = 0.1, seed: int = 0) -> dict[str, np.ndarray]:
    """Indices of train / val / test for ``fold``.

    ``val="set"`` (the default): set ``fold + 1`` of every category, whole. ``val="random"``: a
    stratified (per category) random ``val_fraction`` of the training scans, seeded. Scans of a
    set are consecutive 2 Hz frames of one drive, so a random split leaks near-duplicates into
    val and early stopping picks its checkpoint on an optimistic loss; the set split does not,
    at the price of one set less for training. ``val="none"``: no validation; training gets
    every set but the test one, as the SVM baselines do (they refit on them), for a fixed
    schedule whose last weights are tested (``train`` turns off what monitors validation).
    """
    n_sets = int(sets.max()) + 1
    if not 0 <= fold < n_sets:
        raise ConfigError(f"fold={fold}: the dataset has sets 0..{n_sets - 1}")
    test = np.flatnonzero(sets == fold)
    if val == "set":
        if n_sets < 3:
            raise ConfigError(f"data.val_split=set needs at least 3 sets (test, val and training); "
                              f"the dataset has {n_sets}: use data.val_split=random")
        val_set = (fold + 1) % n_sets
        val_idx = np.flatnonzero(sets == val_set)
        train = np.flatnonzero((sets != fold) & (sets != val_set))
    elif val == "none":
        val_idx = np.zeros(0, int)
        train = np.flatnonzero(sets != fold)
    elif val == "random":
        rest = np.flatnonzero(sets != fold)
        rng = np.random.default_rng([seed, fold])
        picked = []
        for c in np.unique(categories[rest]):
            members = rest[categories[rest] == c]
            k = int(round(val_fraction * len(members)))
            picked.append(rng.choice(members, size=k, replace=False))
        val_idx = np.sort(np.concatenate(picked)) if picked else np.zeros(0, int)
        train = np.setdiff1d(rest, val_idx)
    else:
        raise ConfigError(f"data.val_split={val!r}: choose 'set', 'random' or 'none'")
    return {"train": train, "val": val_idx, "test": test}
