"""A few labelled real scans as training data (``data=labelled``) and rehearsal
(``data.mix_synthetic``): the folds, the batches' share, the refusals, and that the head keeps
a category the real scans lack."""

import re
import shutil

import numpy as np
import pytest
import torch

from mpo_lightning.core.errors import ConfigError
from mpo_lightning.data.rehearsal import MixedBatches, check_mix, parent_rehearsal
from tests.conftest import real_file


def test_each_batch_holds_the_share_of_simulator_scans_and_an_epoch_every_real_scan():
    batches = MixedBatches(n_real=70, n_sim=500, batch_size=64, share=0.25, seed=3)
    first = list(batches)
    assert len(first) == len(batches) == 2  # 70 real scans at 48 a batch
    for b in first:
        b = np.asarray(b)
        assert len(b) == 64 and (b >= 70).sum() == 16 and b.max() < 570
    real = np.concatenate([np.asarray(b)[np.asarray(b) < 70] for b in first])
    assert set(real.tolist()) == set(range(70))  # every real scan once, 26 drawn again to fill
    assert first != list(batches)  # a new epoch, new draws
    batches.set_epoch(0)
    assert list(batches) == first  # an epoch's draws are its seed's


def test_fewer_real_scans_than_a_batch_holds_are_viewed_again_in_it():
    (b,) = list(MixedBatches(n_real=3, n_sim=240, batch_size=64, share=0.5))
    b = np.asarray(b)
    assert (b < 3).sum() == 32 and set(b[b < 3].tolist()) == {0, 1, 2} and (b >= 3).sum() == 32


@pytest.mark.parametrize("share, source, rehearse, match", [
    (1.0, "labelled", {"preset": "tiny"}, r"data.mix_synthetic=1: the share .* in \[0, 1\)"),
    (-0.1, "labelled", {"preset": "tiny"}, r"data.mix_synthetic=-0.1"),
    (0.5, "synthetic", {"preset": "tiny"}, r"not into data.source=synthetic"),
    (0.5, "labelled", None, r"which simulator scans to rehearse\? .*init_from"),
    (0.5, "labelled", {"preset": "tiny", "seed": 1}, r"data.rehearse.seed: not a key"),
])
def test_a_bad_mix_is_refused_naming_its_key(share, source, rehearse, match):
    with pytest.raises(ConfigError, match=match):
        check_mix(share, source, rehearse)


def test_the_parent_rehearses_its_own_simulator_data_and_nothing_else():
    sim = {"datamodule_hyper_parameters": {"source": "synthetic", "preset": "small", "sim_seed": 2,
                                           "randomize": {"open_streets": 0.5}, "modality": "depth"}}
    assert parent_rehearsal(sim, "init_from=m.ckpt") == {
        "preset": "small", "sim_seed": 2, "randomize": {"open_streets": 0.5}}
    real = {"datamodule_hyper_parameters": {"source": "scans", "root": "/data/mpo"}}
    with pytest.raises(ConfigError, match=r"init_from=m.ckpt: not trained on the embedded simulator"):
        parent_rehearsal(real, "init_from=m.ckpt")


def _labelled(tmp_path, text: str):
    """The shared real scans under a labels CSV of ``text`` (rows: file,category,sensor[,set])."""
    for f in ("hdl32e_indoor.pcd", "nuscenes_n015_lidar_top.pcd.bin", "kitti_seq00_000000.bin"):
        shutil.copy2(real_file(f), tmp_path / f)
    csv = tmp_path / "labels.csv"
    csv.write_text(text)
    return csv


def test_labelled_scans_are_read_as_predict_reads_them_one_scan_a_fold(tmp_path):
    from mpo_lightning.data.datamodule import MPODataModule
    from mpo_lightning.data.inputs import read_input
    from mpo_lightning.data.sensors import make_sensor

    csv = _labelled(tmp_path, "file,category,sensor\nhdl32e_indoor.pcd,parking_in,hdl32e\n"
                    "nuscenes_n015_lidar_top.pcd.bin,urban,\nkitti_seq00_000000.bin,residential,hdl64e\n")
    tests = []
    for fold in range(3):
        dm = MPODataModule(source="labelled", labels=str(csv), cache_dir=str(tmp_path / "cache"),
                           fold=fold, val_split="none")
        dm.prepare_data()
        dm.setup("fit")
        assert dm.counts == {"train": 2, "val": 0, "test": 1}
        tests.append(dm.sources["test"][0])
        x, y = dm.tensors("test")
        hp = {"modality": "depth", "input_sensor": "hdl32e"}
        sensor = make_sensor("hdl64e") if fold == 2 else None  # its row's sensor
        expected = read_input(tmp_path / tests[-1].split("/")[-1], hp, sensor).half()
        assert torch.equal(x[0], expected)  # the cache holds what predict would read
    assert [t.split("/")[-1] for t in tests] == ["hdl32e_indoor.pcd", "nuscenes_n015_lidar_top.pcd.bin",
                                                 "kitti_seq00_000000.bin"]  # leave-one-out


@pytest.mark.parametrize("sets, match", [
    ("0,1,x", r"labels.csv:4: set 'x' is not an integer >= 0"),
    ("1,1,1", r"labels.csv: every scan is in set 1"),
])
def test_a_bad_set_column_is_refused_naming_its_line(tmp_path, sets, match):
    from mpo_lightning.data.datamodule import MPODataModule

    a, b, c = sets.split(",")
    csv = _labelled(tmp_path, f"file,category,set\nhdl32e_indoor.pcd,parking_in,{a}\n"
                    f"nuscenes_n015_lidar_top.pcd.bin,urban,{b}\nkitti_seq00_000000.bin,residential,{c}\n")
    with pytest.raises(ConfigError, match=match):
        MPODataModule(source="labelled", labels=str(csv), cache_dir=str(tmp_path / "cache")).prepare_data()
    assert not any(p.name.endswith(".partial") or (p / "meta.json").exists() or ".tmp-" in p.name
                   for p in (tmp_path / "cache").iterdir())  # nothing half-written


def test_a_set_column_groups_scans_into_folds(tmp_path):
    from mpo_lightning.data.datamodule import MPODataModule

    csv = _labelled(tmp_path, "file,category,set\nhdl32e_indoor.pcd,parking_in,1\n"
                    "nuscenes_n015_lidar_top.pcd.bin,urban,0\nkitti_seq00_000000.bin,residential,1\n")
    dm = MPODataModule(source="labelled", labels=str(csv), cache_dir=str(tmp_path / "cache"),
                       fold=1, val_split="none")
    dm.prepare_data()
    dm.setup("fit")
    assert dm.counts == {"train": 1, "val": 0, "test": 2}


@pytest.mark.e2e
def test_rehearsal_keeps_the_categories_the_real_scans_lack(cache_dir, tmp_path):
    """The training command, head only, from a tiny simulator model (the fixture: ``train
    experiment=tiny model_width=0.125 trainer.max_epochs=8 optim.lr=1e-2 optim.schedule=cosine
    data.val_split=none data.batch_size=32``, its optimizer state dropped) on three of the shared
    real scans (fold 1 holds out the urban one: parking_in and two residential left). Without
    rehearsal the head forgets coast, forest, outdoor parking and urban: it calls none of the
    simulator's scans of them by their name; with half of each batch rehearsed it keeps them."""
    from mpo_lightning.data.cache import load_cache
    from mpo_lightning.models.inference import load_model
    from mpo_lightning.train import train
    from tests.conftest import SHARED
    from tests.helpers import FIXTURES, NO_TEST_FIGURES, tiny_config

    real_file("kitti_object_000003.bin")  # the CSV's scans are here (skipped where not)
    parent = FIXTURES / "vgg_w0.125_tiny_sim.ckpt"
    sim = load_cache(cache_dir / "synthetic-tiny-seed0")
    x = torch.from_numpy(np.ascontiguousarray(sim.panoramas[:, [0]])).float()
    lacking = np.isin(sim.category, [0, 1, 3, 5])  # coast, forest, parking_out, urban

    def recall(ckpt) -> float:
        net, _ = load_model(ckpt)
        with torch.no_grad():
            pred = net.eval()(x).argmax(1).numpy()
        return float((pred == sim.category)[lacking].mean())

    after = {}
    for mix in (0.0, 0.5):
        out = tmp_path / f"mix{mix}"
        cfg = tiny_config("data=labelled", f"data.labels={SHARED / 'real_places.csv'}",
                          f"init_from='{parent}'", "freeze=features", "model_width=0.125",
                          f"data.mix_synthetic={mix}", "trainer.max_epochs=30", "optim.lr=1e-2",
                          "fold=1", *NO_TEST_FIGURES, cache_dir=cache_dir, output_root=out)
        m = train(cfg)
        assert m["n_train"] == 3 and m["n_test"] == 1  # the real scans: rehearsal adds to batches only
        assert (m["config"]["data"]["rehearse"] is None) == (mix == 0)  # the parent's, when mixing
        after[mix] = recall(out / "default" / "vgg" / "depth" / "fold=1" / "checkpoints" / "last.ckpt")
    before = recall(parent)
    assert before > 0.6  # the simulator model knows them
    assert after[0.0] < 0.1  # fine-tuned on real scans alone, it forgets them
    assert after[0.5] > 0.75 * before  # rehearsed, it keeps them


def test_the_training_command_refuses_a_bad_mix_as_itself(cache_dir, tmp_path):
    """The data module's refusal reaches the command as the ConfigError naming the key (one
    line, exit code 2), not wrapped in Hydra's InstantiationException."""
    from mpo_lightning.train import train
    from tests.helpers import tiny_config

    cfg = tiny_config("data.mix_synthetic=1.5", cache_dir=cache_dir, output_root=tmp_path)
    with pytest.raises(ConfigError, match=r"^data.mix_synthetic=1.5: the share"):
        train(cfg)


def test_an_unreadable_labels_csv_is_refused_naming_the_key_it_came_by(tmp_path):
    """data.labels from training, eval= from sim2real: the one line says which key to fix."""
    from mpo_lightning.data.datamodule import MPODataModule
    from mpo_lightning.data.labels import read_scan_labels

    folder = tmp_path / "not-a-csv"
    folder.mkdir()
    with pytest.raises(ConfigError, match=rf"^data\.labels={re.escape(str(folder))}: cannot read"):
        MPODataModule(source="labelled", labels=str(folder), cache_dir=str(tmp_path / "cache")).prepare_data()
    with pytest.raises(ConfigError, match=r"^probe=.*: cannot read"):
        read_scan_labels(folder, "probe")
