"""Lightning DDP through `trainer=ddp`: two CPU processes (gloo) on the tiny synthetic MPO."""

import json

import pytest

from tests.helpers import run_train

pytestmark = pytest.mark.e2e


def test_two_process_ddp_on_cpu_counts_each_test_scan_once(cache_dir, tmp_path):
    # 23 test scans (one set of coast is a scan short): two ranks cannot split them evenly,
    # and a DistributedSampler would pad the shards with a repeated scan (24 counted).
    from mpo_lightning import CATEGORIES
    from mpo_lightning.data.synthetic.generate import write_pcd
    from mpo_lightning.data.synthetic.simulator import simulate_scan

    root = tmp_path / "scans"
    for c in CATEGORIES:
        for s in range(3):
            (root / c / f"set{s}").mkdir(parents=True)
            for i in range(3 if (c, s) == ("coast", 0) else 4):
                write_pcd(root / c / f"set{s}" / f"scan{i}.pcd", simulate_scan(c, s, i))
    r = run_train("trainer=ddp", "trainer.accelerator=cpu", "trainer.devices=2",
                  "data.batch_size=32", "data=mpo_sparse", f"data.root={root}", "data.workers=1",
                  cache_dir=tmp_path / "cache", output_root=tmp_path, timeout=400)
    assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]
    out = r.stdout + r.stderr
    assert "distributed_backend=gloo" in out and "All distributed processes registered" in out
    m = json.loads((tmp_path / "default" / "vgg" / "depth" / "fold=0" / "metrics.json").read_text())
    assert m["n_test"] == 23 and sum(map(sum, m["confusion"])) == 23  # both shards, once each
    assert sum(m["confusion"][0]) == 3  # coast's short set
    assert m["config"]["trainer"]["strategy"] == "ddp"
