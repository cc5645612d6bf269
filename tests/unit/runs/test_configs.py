"""Every option of every config group composes, and what can be built without training is
built: a config that breaks is found here in seconds, not at the end of a sweep."""


import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import get_class, instantiate
from omegaconf import OmegaConf

from mpo_lightning.models import create, model_spec
from mpo_lightning.runs import config as _resolvers  # noqa: F401  (the config's resolvers)
from tests.helpers import REPO

CONF = REPO / "conf"


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


def composed(*overrides: str, hydra: bool = False):
    with initialize_config_dir(str(CONF), version_base="1.3"):
        return compose("train", overrides=list(overrides), return_hydra_config=hydra)


@pytest.mark.parametrize("name", options("model"))
def test_every_model_config_builds_its_model(name):
    cfg = composed(f"model={name}", "experiment=tiny")
    spec = model_spec(cfg.model.name)
    kwargs = {k: v for k, v in OmegaConf.to_container(cfg.model, resolve=True).items() if k != "name"}
    assert (cfg.data.modality == "both") == spec.multimodal
    if spec.needs_members:  # the members' checkpoints of this fold and experiment
        assert kwargs["members"]["depth"]["ckpt"].endswith("tiny/vgg/depth/fold=0/checkpoints/best.ckpt")
        assert set(kwargs["members"]) == {"depth", "reflectance"}
    else:
        net = create(cfg.model.name, in_channels=2 if spec.multimodal else 1, **kwargs)
        assert kwargs["width"] == 0.125 and sum(p.numel() for p in net.parameters()) > 0


@pytest.mark.parametrize("name", options("experiment"))
def test_every_experiment_profile_composes(name):
    cfg = composed(f"experiment={name}")
    assert cfg.experiment_name == name and cfg.data.preset in ("tiny", "quick", "small", "medium", "full")
    assert cfg.run_dir.startswith(f"outputs/{name}/vgg/depth/fold=0")
    if name == "paper":  # the paper's protocol: early stopping, only a safety cap on epochs
        assert cfg.callbacks.early_stopping.patience == 10 and cfg.trainer.max_epochs >= 100
        assert cfg.model.width == 1.0 and cfg.optim.lr == 1e-4
    if name == "sim2real":  # the quick recipe, the simulated sensor randomised, open streets
        assert cfg.model.width == 0.5 and cfg.optim.schedule == "cosine" and cfg.data.val_split == "none"
        assert set(cfg.data.randomize.sensors) == {"hdl32e", "hdl64e", "vlp32c", "os1-64"}
        assert cfg.data.randomize.open_streets == 0.5 and cfg.data.preset == "small"
        assert cfg.data.randomize.areas_per_set == 6 and cfg.data.augment.ray_drop == 0.15


@pytest.mark.parametrize("name", options("data"))
def test_every_data_config_instantiates_a_datamodule(name, tmp_path):
    needs = {"mpo_sparse": [f"data.root={tmp_path}"], "recordings": [f"data.labels={tmp_path}/l.csv"],
             "labelled": [f"data.labels={tmp_path}/l.csv"]}
    cfg = composed(f"data={name}", f"paths.cache_dir={tmp_path}", *needs.get(name, []))
    dm = instantiate(cfg.data)
    # labelled spans and scans are few sets: no whole one to spare for validation
    assert dm.hparams.cache_dir == str(tmp_path)
    assert dm.hparams.val_split == ("none" if name in ("recordings", "labelled") else "set")
    assert dm.mix_synthetic == 0 and dm.rehearse is None  # rehearsal is asked for, never implied


@pytest.mark.parametrize("name", options("trainer"))
def test_every_trainer_config_instantiates(name, tmp_path):
    cfg = composed(f"trainer={name}", f"paths.output_root={tmp_path}", "trainer.accelerator=cpu")
    trainer = instantiate(cfg.trainer, logger=False, enable_checkpointing=False)
    assert trainer.max_epochs == cfg.trainer.max_epochs


def test_callbacks_and_logger_instantiate(tmp_path):
    cfg = composed(f"paths.output_root={tmp_path}")
    names = {type(instantiate(c)).__name__ for c in cfg.callbacks.values()}
    assert names == {"ModelCheckpoint", "EarlyStopping", "GradCAM", "RotationRobustness"}
    assert type(instantiate(cfg.logger.tensorboard)).__name__ == "TensorBoardLogger"


@pytest.mark.parametrize("name", [*options("hydra/launcher"), "submitit_local"])
def test_every_launcher_composes_to_an_importable_launcher(name):
    cfg = composed(f"hydra/launcher={name}", hydra=True)
    assert get_class(cfg.hydra.launcher._target_).__name__.endswith("Launcher")


def test_optuna_search_composes_over_lr_weight_decay_and_width():
    cfg = composed("hparams_search=optuna", hydra=True)
    sweeper = cfg.hydra.sweeper
    assert get_class(sweeper._target_).__name__ == "OptunaSweeper"
    assert set(sweeper.params) == {"optim.lr", "optim.weight_decay", "model.width"}
    assert cfg.optimized_metric == "best_val_loss" and sweeper.direction == "minimize"


def test_without_validation_nothing_watches_validation():
    from mpo_lightning.core.errors import ConfigError
    from mpo_lightning.train import without_validation

    cfg = composed("data.val_split=none")
    without_validation(cfg)
    assert cfg.trainer.limit_val_batches == 0 and cfg.callbacks.early_stopping is None
    best = cfg.callbacks.model_checkpoint
    assert (best.monitor, best.mode) == ("epoch", "max")
    assert cfg.callbacks.latest_checkpoint.monitor is None  # untouched
    with pytest.raises(ConfigError, match="optimized_metric=best_val_loss"):
        without_validation(composed("hparams_search=optuna", "data.val_split=none"))


@pytest.mark.parametrize("table", options("table"))
def test_tables_name_registered_models_and_sweep_them_first(table):
    from mpo_lightning.paper.tables import load_table
    from mpo_lightning.runs.status import sweep_runs

    spec = load_table(table)
    swept = {o.split("=", 1)[1] for sweep in spec["sweeps"] for run in sweep_runs(list(sweep))
             for o in run if o.startswith("model=")}
    rows = {r[2] for r in spec["rows"]}
    assert rows - swept <= {"spin_image_rbf_svm", "gist_rbf_svm", "lbp_rbf_svm"}
    for name in swept:
        model_spec(name)  # raises for an unknown model


def test_a_tool_given_a_bad_override_refuses_it_in_one_line():
    """``sim2real``, ``reproduce`` and ``baselines`` compose the train config as train does; a
    key the config lacks is one line naming it, not a traceback."""
    from mpo_lightning.core.errors import ConfigError
    from mpo_lightning.data.synthetic.simulator import RANDOMIZE_KEYS
    from mpo_lightning.runs.config import compose_train

    with pytest.raises(ConfigError, match=r"^Could not override 'data.randomize.nope'\. To append") as e:
        compose_train(["data.randomize.nope=1"])
    assert "\n" not in str(e.value)
    # every simulator randomisation is a key of the data config, null (off) by default
    assert dict(compose_train([]).data.randomize) == {k: None for k in RANDOMIZE_KEYS}
