import json

import pytest

from mpo_lightning import bench
from mpo_lightning.benches.deploy import bench_deploy
from mpo_lightning.benches.training import int8_gemm_per_s
from tests.conftest import real_file


def test_projection_bench_agrees_with_the_per_point_loop_and_writes_json(tmp_path, capsys):
    out = tmp_path / "b.json"
    bench.main(["only=projection", f"json={out}"])  # exit code: goals, machine-dependent
    printed = capsys.readouterr().out  # the machine, then each bench under its own header
    header = printed.index("# [1/1] projection")
    assert printed.index("cpu ") < header < printed.index("projection_ms_per_scan")
    data = json.loads(out.read_text())
    r = data["results"]
    assert r["projection_points"] == 70_000 and r["cpu"] and r["torch"]
    assert r["projection_max_abs_diff_vs_loop"] < 1e-5  # the fast path is the textbook loop
    assert r["projection_loop_ms"] > r["projection_ms_per_scan"] > 0
    assert data["goals"]["projection_ms_per_scan"] == ["<=", 1.0]


def test_int8_peak_is_onnxruntimes_integer_gemm_at_a_plausible_rate():
    # 2 n^3 multiply-adds in ~ms: a rate far below 1 GFLOP/s is the reference-loop fallback
    # (torch._int_mm without VNNI) that the peak must not measure
    rate = int8_gemm_per_s(256)
    assert 1e9 < rate < 1e14


@pytest.mark.e2e  # a real entry point end to end, or trains
def test_deploy_bench_measures_the_int8_model_beside_the_model_it_replaces(cache_dir, tmp_path):
    """``only=deploy ckpt=M reference=R``: M's int8 export streamed over the bench's drive,
    and what it loses against R on the same test scans and probe. With R = M, R's fp32 figures
    are M's own, so any other scans or options would show; R of another fold is refused."""
    import torch

    from mpo_lightning.core.errors import ConfigError
    from tests.unit.deploy.test_export import FIXTURE

    real_file("hdl32e_road.pcap")  # the bench's drive: skipped where ../shared is not beside

    cache = str(cache_dir / "synthetic-tiny-seed0")
    out = bench_deploy(str(FIXTURE), str(FIXTURE), cache=cache, copies=2, calib_n=32, rounds=1)
    assert out["deploy_reference_fp32_test_accuracy"] == out["deploy_torch_fp32_test_accuracy"]
    assert out["deploy_int8_loss_vs_reference_points"] == pytest.approx(
        out["deploy_torch_fp32_test_accuracy"] - out["deploy_onnx_int8_test_accuracy"])
    assert out["deploy_onnx_int8_stream_scans_per_s"] > 0
    assert out["deploy_reference_fp32_stream_scans_per_s"] > 0
    assert out["deploy_int8_stream_over_reference"] == pytest.approx(
        out["deploy_onnx_int8_stream_scans_per_s"] / out["deploy_reference_fp32_stream_scans_per_s"])
    assert out["deploy_probe_scans"] == 4  # ../shared/real_places.csv
    assert out["deploy_probe_reference_right"] == out["deploy_probe_fp32_right"]
    assert out["deploy_int8_probe_lost_vs_reference"] == out["deploy_int8_probe_lost"]

    other = tmp_path / "fold1.ckpt"
    ckpt = torch.load(FIXTURE, map_location="cpu", weights_only=False)
    ckpt["datamodule_hyper_parameters"]["fold"] = 1
    torch.save(ckpt, other)
    with pytest.raises(ConfigError, match="reference=.*tested on other scans"):
        bench_deploy(str(FIXTURE), str(other), cache=cache)  # refused before measuring


def test_a_failing_bench_is_a_failed_figure_and_the_others_are_still_written(tmp_path, capsys):
    """``only=deploy,projection`` with a checkpoint that is not there: deploy's failure is
    recorded with its reason, projection is measured, the JSON holds both, and the exit is 1."""
    out = tmp_path / "b.json"
    code = bench.main(["only=deploy,projection", f"ckpt={tmp_path / 'none.ckpt'}", f"json={out}"])
    r = json.loads(out.read_text())["results"]
    assert code == 1
    assert "none.ckpt: no such file" in r["deploy_failed"]
    assert r["projection_points"] == 70_000
    assert "deploy_failed" in capsys.readouterr().out


@pytest.mark.e2e  # a real entry point end to end, or trains
def test_a_refused_int8_export_leaves_the_deploy_bench_measuring_the_rest(cache_dir, monkeypatch):
    from mpo_lightning.deploy import quantize
    from tests.unit.deploy.test_export import FIXTURE

    real_file("hdl32e_road.pcap")  # the bench's drive
    monkeypatch.setattr(quantize, "AGREEMENT", 1.01)  # no int8 model agrees that well
    out = bench_deploy(str(FIXTURE), cache=str(cache_dir / "synthetic-tiny-seed0"),
                             copies=2, calib_n=32, rounds=1)
    assert "int8 picks fp32's category on only" in out["deploy_int8_refused"]
    assert out["deploy_onnx_fp32_test_accuracy"] >= 0 and out["deploy_onnx_fp32_stream_scans_per_s"] > 0
    assert not any(k.startswith("deploy_onnx_int8") for k in out)
