"""``python -m mpo_lightning.heldout``: a checkpoint on every scan of the held-out world."""

import json

import pytest

from mpo_lightning import CATEGORIES
from tests.helpers import FIXTURE

pytestmark = pytest.mark.e2e


def test_the_command_scores_a_checkpoint_on_every_heldout_scan(cache_dir, tmp_path, capsys):
    from mpo_lightning import heldout

    out = tmp_path / "h.json"
    # the session's cache folder: the world is simulated once there for every test that needs it
    assert heldout.main([f"ckpt={FIXTURE}", "preset=tiny", f"cache_dir={cache_dir}", f"json={out}"]) == 0
    scores = json.loads(out.read_text())
    assert scores["n"] == 6 * 10 * 4 and sum(map(sum, scores["confusion"])) == scores["n"]
    assert 0 <= scores["accuracy"] <= 100 and set(scores["per_category"]) == set(CATEGORIES)
    printed = capsys.readouterr().out
    assert f"held-out world: {scores['n']} scans; accuracy {scores['accuracy']:.2f} %" in printed
    assert (cache_dir / "heldout-tiny-seed0" / "meta.json").is_file()  # kept for the next model
