import json

from mpo_lightning import bench


def test_projection_bench_agrees_with_the_per_point_loop_and_writes_json(tmp_path, capsys):
    out = tmp_path / "b.json"
    bench.main(["--only", "projection", "--json", str(out)])  # exit code: goals, machine-dependent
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
    rate = bench._int8_gemm_per_s(256)
    assert 1e9 < rate < 1e14
