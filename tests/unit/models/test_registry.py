"""The model registry: what each model declares, a model added in its two places, and a
checkpoint written before the package was reorganised."""

import json

import pytest
import torch
from torch import nn

from mpo_lightning.models import create, list_models, model_spec, register_model, unregister_model
from tests.helpers import FIXTURES, REPO, assert_picture

OLD_CKPT = FIXTURES / "vgg_w0.0625_e9bf703.ckpt"  # written by e9bf703


def test_every_model_config_names_a_registered_model_and_back():
    import yaml

    names = set()
    for path in (REPO / "conf" / "model").glob("*.yaml"):
        cfg = yaml.safe_load(path.read_text())
        names.add((cfg.get("model") or cfg)["name"])
    assert names == set(list_models())


def test_specs_say_what_the_code_asks():
    assert model_spec("adaptive_fusion").needs_members and model_spec("adaptive_fusion").gate_weights
    assert model_spec("softmax_average").log_probs and not model_spec("softmax_average").gate_weights
    assert model_spec("late_fusion").multimodal and not model_spec("late_fusion").needs_members
    assert not model_spec("vgg").multimodal and not model_spec("vgg").log_probs
    assert set(list_models(trainable_from_scratch=False)) == {"softmax_average", "adaptive_fusion"}


@pytest.mark.parametrize("name", list_models(trainable_from_scratch=True))
def test_every_model_declares_its_gradcam_layers(name):
    from mpo_lightning.viz.gradcam import gradcam_layers

    net = create(name, in_channels=2 if model_spec(name).multimodal else 1, width=0.125)
    layers = gradcam_layers(net)
    assert layers and all(isinstance(m, nn.Module) for m in layers.values())
    assert set(layers) == ({"depth", "reflectance"} if name == "late_fusion" else {""})


def test_a_checkpoint_from_before_the_reorganisation_still_loads(real_panorama):
    from mpo_lightning.data.inputs import read_input
    from mpo_lightning.models import load_checkpoint_model

    net, hp = load_checkpoint_model(OLD_CKPT)
    assert hp["model_name"] == "vgg" and hp["model_kwargs"] == {"width": 0.0625}
    assert "fold" not in hp  # older than the fold check: a fusion lets it through with a warning
    state = torch.load(OLD_CKPT, map_location="cpu", weights_only=False)["state_dict"]
    torch.testing.assert_close(net.features.conv1[0].weight, state["net.features.conv1.0.weight"])
    with torch.no_grad():
        p = net(read_input(real_panorama, hp)[None]).softmax(-1)
    assert p.shape == (1, 6) and torch.isfinite(p).all()


class _Tiny(nn.Module):
    def __init__(self, in_channels: int = 1, num_classes: int = 6, width: float = 1.0):
        super().__init__()
        self.conv = nn.Conv2d(in_channels, max(1, int(4 * width)), 3, padding=1)
        self.head = nn.Linear(max(1, int(4 * width)), num_classes)

    def forward(self, x):
        return self.head(self.conv(x).amax((2, 3)))

    def gradcam_layers(self, layer: str = "pool5"):
        return {"": self.conv}


@pytest.fixture
def throwaway():
    """A model added the README's way: a registered builder and a config for it."""
    from hydra.core.config_store import ConfigStore

    register_model("throwaway")(lambda **kw: _Tiny(**kw))
    ConfigStore.instance().store(group="model", name="throwaway",
                                 node={"name": "throwaway", "width": 1.0})
    yield "throwaway"
    unregister_model("throwaway")


@pytest.mark.e2e
def test_a_registered_model_trains_through_the_entry_point(throwaway, cache_dir, tmp_path):
    from hydra import compose, initialize_config_dir

    from mpo_lightning.train import train

    with initialize_config_dir(str(REPO / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=[
            "model=throwaway", "data.preset=tiny", "trainer.max_epochs=1",
            "+trainer.limit_train_batches=1", f"paths.cache_dir={cache_dir}",
            f"paths.output_root={tmp_path}", "~callbacks.rotation"])
    metrics = train(cfg)
    run = tmp_path / "default" / "throwaway" / "depth" / "fold=0"
    written = json.loads((run / "metrics.json").read_text())
    assert metrics["model"] == written["model"] == "throwaway" and written["n_test"] == 24
    assert written["start_epoch"] == 0 and sum(map(sum, written["confusion"])) == 24
    assert_picture(run / "figures" / "test_gradcam_average.png")  # drawn from its gradcam_layers
