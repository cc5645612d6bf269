"""Property-based: the readers return a valid array or raise ScanError, never anything else."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mpo_lightning.data import ScanError, read_panorama, read_scan
from mpo_lightning.data.synthetic.generate import write_pcd

SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def _valid_or_scan_error(fn, path):
    try:
        out = fn(path)
    except ScanError as exc:
        assert str(path) in str(exc)
        return
    assert isinstance(out, np.ndarray) and out.dtype == np.float32 and np.isfinite(out).all()
    if fn is read_scan:
        assert out.ndim == 2 and out.shape[1] == 4
    else:
        assert out.ndim == 3 and out.shape[1:] == (32, 384)


@pytest.mark.parametrize("suffix", [".pcd", ".ply", ".bin", ".npy"])
@SETTINGS
@given(data=st.binary(max_size=4096))
def test_random_bytes(tmp_path, suffix, data):
    path = tmp_path / f"scan{suffix}"
    path.write_bytes(data)
    _valid_or_scan_error(read_scan, path)


def _valid_files(tmp_path):
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.normal(0, 10, (300, 3)), rng.uniform(0, 255, 300)]).astype(np.float32)
    write_pcd(tmp_path / "ok.pcd", pts)
    pts.tofile(tmp_path / "ok.bin")
    np.save(tmp_path / "ok.npy", pts)
    np.save(tmp_path / "pano.npy", rng.random((32, 384, 1)))
    return {s: (tmp_path / f"ok{s}").read_bytes() for s in (".pcd", ".bin", ".npy")} | {
        "pano": (tmp_path / "pano.npy").read_bytes()}


@pytest.mark.parametrize("kind", [".pcd", ".bin", ".npy", "pano"])
@SETTINGS
@given(cut=st.floats(0, 1, exclude_max=True), flip=st.integers(0, 10**6))
def test_random_truncations_and_bit_flips(tmp_path, kind, cut, flip):
    blob = bytearray(_valid_files(tmp_path)[kind])
    blob = blob[: int(len(blob) * cut)] if flip % 2 else blob
    if blob and flip % 3 == 0:
        blob[flip % len(blob)] ^= 0xFF
    path = tmp_path / ("x.npy" if kind == "pano" else f"x{kind}")
    path.write_bytes(bytes(blob))
    _valid_or_scan_error(read_panorama if kind == "pano" else read_scan, path)
