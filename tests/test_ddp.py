"""Lightning DDP through `trainer=ddp`: two CPU processes (gloo) on the tiny synthetic MPO."""

import json

import pytest

from tests.conftest import run_train

pytestmark = pytest.mark.e2e


def test_two_process_ddp_on_cpu(cache_dir, tmp_path):
    r = run_train("trainer=ddp", "trainer.accelerator=cpu", "trainer.devices=2",
                  "data.batch_size=32", cache_dir=cache_dir, output_root=tmp_path, timeout=400)
    assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]
    out = r.stdout + r.stderr
    assert "distributed_backend=gloo" in out and "All distributed processes registered" in out
    m = json.loads((tmp_path / "default" / "vgg" / "depth" / "fold=0" / "metrics.json").read_text())
    assert m["n_test"] == 24 and sum(map(sum, m["confusion"])) == 24  # both shards counted once
    assert m["config"]["trainer"]["strategy"] == "ddp"
