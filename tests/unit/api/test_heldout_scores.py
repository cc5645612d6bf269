"""The held-out world's figures (api/heldout.py) and the command that prints them."""

import json

import numpy as np

from mpo_lightning.api.heldout import summarize

NAMES = ["a", "b", "c"]


def test_summary_counts_right_wrong_and_confident_wrong():
    p = np.array([[0.9, 0.05, 0.05],   # a, right
                  [0.85, 0.1, 0.05],   # b called a at 0.85: confident and wrong
                  [0.2, 0.5, 0.3],     # b, right
                  [0.3, 0.3, 0.4]])    # c, right
    s = summarize(p, np.array([0, 1, 1, 2]), NAMES)
    assert s["n"] == 4 and s["accuracy"] == 75.0
    assert s["per_category"] == {"a": 100.0, "b": 50.0, "c": 100.0}
    assert s["confusion"] == [[1, 0, 0], [1, 1, 0], [0, 0, 1]]
    assert s["wrong_confident"] == 1 and s["mean_p_wrong"] == 0.85
    assert s["mean_p_true"] == round((0.9 + 0.1 + 0.5 + 0.4) / 4, 3)
    json.dumps(s)  # what json= writes


def test_no_wrong_answer_has_no_mean_p_of_the_wrong():
    s = summarize(np.eye(3), np.arange(3), NAMES)
    assert s["accuracy"] == 100.0 and s["wrong_confident"] == 0 and s["mean_p_wrong"] is None


def test_the_calibration_error_is_the_gap_between_confidence_and_accuracy():
    from mpo_lightning.api.heldout import calibration_error

    rng = np.random.default_rng(0)
    top = rng.uniform(0.4, 1.0, 20_000)
    calibrated = rng.random(20_000) < top  # right as often as it says
    assert calibration_error(top, calibrated) < 0.01
    assert abs(calibration_error(top, rng.random(20_000) < top - 0.2) - 0.2) < 0.01  # 0.2 too sure
    # by hand: at 0.95 right 1 of 2 (gap 0.45), at 0.55 right 2 of 2 (gap 0.45): 0.45
    s = summarize(np.array([[0.95, 0.05, 0], [0.95, 0.05, 0], [0.55, 0.45, 0], [0.55, 0.45, 0]]),
                  np.array([0, 1, 0, 0]), NAMES)
    assert s["ece"] == 0.45 and s["mean_confidence"] == 0.75


def test_the_heldout_world_sensed_by_other_sensors_keeps_its_areas_and_refuses_scene_options():
    """``heldout randomize=``: each scan sensed with a sensor, mount and roof of its own; the
    areas stay the held-out world's, so the embedded world's scene options are refused."""
    import pytest

    from mpo_lightning import heldout
    from mpo_lightning.api.heldout import check_sensing
    from mpo_lightning.core.errors import ConfigError
    from mpo_lightning.data.projection import HDL32E
    from mpo_lightning.data.synthetic.build import _simulate_set

    spec = check_sensing({"sensors": ["hdl64e"], "roof_rings": [0, 0]})
    assert spec == {"sensors": ["hdl64e"], "roof_rings": [0, 0]}
    for bad in ({"variety": 0.5}, {"open_streets": 0.5}):
        with pytest.raises(ConfigError, match=f"randomize.{next(iter(bad))}: a scene option"):
            check_sensing(bad)
    for text, message in (("[hdl64e]", "a mapping"), ("{sensors: [", "not YAML"),
                          ("{sensors: [nope]}", "not a preset")):
        with pytest.raises(ConfigError, match=message):
            heldout.main(["ckpt=unused.ckpt", f"randomize={text}"])
    plain, _, _ = _simulate_set("urban", 0, 1, 0, HDL32E, world="heldout")
    sensed, rows, _ = _simulate_set("urban", 0, 1, 0, HDL32E, spec, world="heldout")
    assert sensed.shape == plain.shape == (1, 2, 32, 384) and rows[0][3].startswith("heldout:")
    # the same area seen by an HDL-64E (resampled to the model's 32 rows, as predict reads one)
    assert (sensed[0, 0] > 0).mean() > 0.5 and not np.allclose(sensed, plain)
