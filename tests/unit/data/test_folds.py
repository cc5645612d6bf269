import numpy as np
import pytest

from mpo_lightning.core.errors import ConfigError
from mpo_lightning.data import fold_split


def index(n_per_set=20, n_sets=10, n_cat=6):
    cat, sets = np.meshgrid(np.arange(n_cat), np.arange(n_sets), indexing="ij")
    return np.repeat(cat.ravel(), n_per_set), np.repeat(sets.ravel(), n_per_set)


@pytest.mark.parametrize("val", ["random", "set"])
def test_folds_disjoint_by_set_and_cover_everything(val):
    cat, sets = index()
    tested = []
    for k in range(10):
        s = fold_split(cat, sets, k, val=val)
        parts = [s["train"], s["val"], s["test"]]
        assert sum(map(len, parts)) == len(cat)
        assert len(np.unique(np.concatenate(parts))) == len(cat)
        assert set(sets[s["test"]]) == {k}
        assert k not in set(sets[s["train"]]) | set(sets[s["val"]])
        assert set(cat[s["test"]]) == set(range(6))
        if val == "set":
            assert set(sets[s["val"]]) == {(k + 1) % 10}
            assert not set(sets[s["train"]]) & set(sets[s["val"]])
        tested.append(s["test"])
    np.testing.assert_array_equal(np.sort(np.concatenate(tested)), np.arange(len(cat)))


def test_random_val_is_stratified_and_seeded():
    cat, sets = index()
    s = fold_split(cat, sets, 0, val="random", val_fraction=0.1, seed=3)
    assert np.bincount(cat[s["val"]]).tolist() == [18] * 6  # 10 % of 180 per category
    np.testing.assert_array_equal(s["val"], fold_split(cat, sets, 0, val="random", seed=3)["val"])
    assert not np.array_equal(s["val"], fold_split(cat, sets, 0, val="random", seed=4)["val"])


def test_no_validation_trains_on_every_set_but_the_test_one():
    cat, sets = index()
    s = fold_split(cat, sets, 4, val="none")
    assert len(s["val"]) == 0 and set(sets[s["train"]]) == set(range(10)) - {4}
    assert len(s["train"]) + len(s["test"]) == len(sets)


def test_the_default_validation_is_a_whole_set():
    cat, sets = index()
    s = fold_split(cat, sets, 9)
    assert set(sets[s["val"]]) == {0} and set(cat[s["val"]]) == set(range(6))


def test_bad_fold_and_mode():
    cat, sets = index()
    with pytest.raises(ConfigError, match="fold=10"):
        fold_split(cat, sets, 10)
    with pytest.raises(ConfigError, match="val_split"):
        fold_split(cat, sets, 0, val="leaky")
