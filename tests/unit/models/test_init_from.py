"""``train init_from=<ckpt>`` starts from a parent's weights, ``freeze=features`` trains only
the head; the run records its parent and keys on it; a parent that does not fit is refused."""

from __future__ import annotations

import json

import pytest
import torch
import torch.nn.functional as F

from mpo_lightning.core.errors import ConfigError
from tests.helpers import NO_TEST_FIGURES, FirstBatchLoss, tiny_config

RUN = ("default", "vgg", "depth", "fold=0")


@pytest.fixture(scope="module")
def parent(cache_dir, tmp_path_factory):
    from mpo_lightning.train import train

    out = tmp_path_factory.mktemp("parent")
    train(tiny_config(*NO_TEST_FIGURES, cache_dir=cache_dir, output_root=out))
    return out.joinpath(*RUN, "checkpoints", "best.ckpt")


@pytest.mark.e2e
def test_a_child_starts_at_its_parents_loss_and_freeze_keeps_every_convolution(parent, cache_dir,
                                                                               tmp_path):
    from mpo_lightning.models import load_checkpoint_model
    from mpo_lightning.runs.resume import config_key
    from mpo_lightning.train import train

    FirstBatchLoss.seen.clear()
    cfg = tiny_config(f"init_from='{parent}'", "freeze=features", "fold=1",
                      "+callbacks.first._target_=tests.helpers.FirstBatchLoss", *NO_TEST_FIGURES,
                      cache_dir=cache_dir, output_root=tmp_path)
    plain_key = config_key(tiny_config("fold=1", *NO_TEST_FIGURES, cache_dir=cache_dir,
                                       output_root=tmp_path))
    m = train(cfg)
    # the first batch: the child's loss is the parent's, on the same batch
    pnet, _ = load_checkpoint_model(parent)
    seen = FirstBatchLoss.seen
    with torch.no_grad():
        theirs = float(F.cross_entropy(pnet.eval()(seen["x"].float()), seen["y"]))
    assert seen["loss"] == pytest.approx(theirs, abs=1e-5)
    # after training: every convolution and its batch norm as the parent had them; the head moved
    assert m["best_checkpoint"] == "checkpoints/best.ckpt"  # relative to the run folder
    cnet, hp = load_checkpoint_model(tmp_path.joinpath(*RUN[:3], "fold=1", m["best_checkpoint"]))
    child, mother = cnet.state_dict(), pnet.state_dict()
    convs = [k for k in mother if k.startswith("features.")]
    assert convs and all(torch.equal(child[k], mother[k]) for k in convs)
    assert not torch.equal(child["fc2.weight"], mother["fc2.weight"])
    assert hp["freeze"] == "features"
    # the run records its parent, and its key is not the key of the same run from scratch
    record = json.loads(tmp_path.joinpath(*RUN[:3], "fold=1", "metrics.json").read_text())
    assert record["init_from"]["path"] == str(parent.resolve())
    assert record["init_from"]["config_key"] == torch.load(parent, weights_only=False)["config_key"]
    assert record["config_key"] != plain_key


@pytest.mark.parametrize("override, match", [
    ("model=vgg_hcc", "a vgg checkpoint, but model=vgg_hcc"),
    ("model_width=0.25", "width 0.125, but this run's model.width is 0.25"),
    ("data.modality=both", r"1 input channel\(s\) \(depth\), but data.modality gives 2"),
])
def test_a_parent_that_does_not_fit_is_refused_saying_which(parent, cache_dir, tmp_path, override, match):
    from mpo_lightning.train import train

    with pytest.raises(ConfigError, match=match):
        train(tiny_config(f"init_from='{parent}'", override, *NO_TEST_FIGURES, cache_dir=cache_dir,
                          output_root=tmp_path))


def test_init_from_and_freeze_refuse_what_they_cannot_use(parent, cache_dir, tmp_path):
    from mpo_lightning.train import train

    with pytest.raises(ConfigError, match="init_from=.*nowhere.ckpt: no such checkpoint"):
        train(tiny_config(f"init_from='{tmp_path / 'nowhere.ckpt'}'", cache_dir=cache_dir,
                          output_root=tmp_path))
    with pytest.raises(ConfigError, match="freeze=convs: features"):
        train(tiny_config("freeze=convs", *NO_TEST_FIGURES, cache_dir=cache_dir, output_root=tmp_path))
