"""``python -m mpo_lightning.heldout``: a checkpoint on every scan of the held-out world."""

import json

import pytest

from mpo_lightning import CATEGORIES
from tests.helpers import FIXTURE

pytestmark = pytest.mark.e2e


def test_the_command_scores_a_checkpoint_on_every_heldout_scan(tmp_path, capsys):
    from mpo_lightning import heldout

    out = tmp_path / "h.json"
    assert heldout.main([f"ckpt={FIXTURE}", "preset=tiny", f"cache_dir={tmp_path}", f"json={out}"]) == 0
    scores = json.loads(out.read_text())
    assert scores["n"] == 6 * 10 * 4 and sum(map(sum, scores["confusion"])) == scores["n"]
    assert 0 <= scores["accuracy"] <= 100 and set(scores["per_category"]) == set(CATEGORIES)
    printed = capsys.readouterr().out
    assert f"held-out world: {scores['n']} scans; accuracy {scores['accuracy']:.2f} %" in printed
    assert (tmp_path / "heldout-tiny-seed0").is_dir()  # the world kept for the next model
