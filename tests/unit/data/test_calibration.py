"""The simulator held against real HDL-32E scans (``../shared/real/``): intensity / 255 over a
panorama's returns, median, 90th and 99th percentiles, within a factor of 1.5 of the real
scans of the same kind (the street scans' mean for urban, residential and parking_out; the
indoor scan for parking_in). coast and forest have no counterpart: their median stays below
2.5 times the streets'."""

import numpy as np
import pytest

from mpo_lightning import CATEGORIES
from mpo_lightning.data import SENSORS, load_scan, read_sequence, simulate_scan, to_panorama
from mpo_lightning.data.inputs import scan_panorama
from mpo_lightning.data.inspect import hole_figures
from tests.conftest import real_file

QUANTILES = (50, 90, 99)
KIND = {"urban": "street", "residential": "street", "parking_out": "street", "parking_in": "indoor"}


def reflectance_quantiles(panorama: np.ndarray) -> np.ndarray:
    return np.percentile(panorama[1][panorama[0] > 0], QUANTILES)


@pytest.fixture(scope="module")
def real_quantiles():
    hdl32e = SENSORS["hdl32e"]
    nuscenes = real_file("nuscenes_n015_lidar_top.pcd.bin")
    pcap = real_file("hdl32e_road.pcap")
    indoor = real_file("hdl32e_indoor.pcd")
    streets = [scan_panorama(load_scan(nuscenes), hdl32e, nuscenes),
               scan_panorama(next(iter(read_sequence(pcap))), hdl32e, pcap)]
    return {"street": np.mean([reflectance_quantiles(p) for p in streets], axis=0),
            "indoor": reflectance_quantiles(scan_panorama(load_scan(indoor), hdl32e, indoor))}


def simulated_quantiles(category: str) -> np.ndarray:
    panoramas = [to_panorama(simulate_scan(category, s, i, 0)) for s in range(3) for i in range(2)]
    return np.percentile(np.concatenate([p[1][p[0] > 0] for p in panoramas]), QUANTILES)


@pytest.mark.parametrize("category", sorted(KIND))
def test_simulated_intensity_matches_the_real_scans_of_its_kind(real_quantiles, category):
    ratio = simulated_quantiles(category) / real_quantiles[KIND[category]]
    assert ((ratio > 1 / 1.5) & (ratio < 1.5)).all(), f"{category}: sim / real = {np.round(ratio, 2)}"


@pytest.mark.parametrize("category", ["coast", "forest"])
def test_categories_without_a_real_counterpart_stay_plausible(real_quantiles, category):
    q = simulated_quantiles(category)
    assert q[0] < 2.5 * real_quantiles["street"][0]
    assert q[2] > 2 * q[0]  # a tail: retro-reflectors and near returns, as real scans have


def test_real_streets_are_dark_with_a_long_tail(real_quantiles):
    """What the calibration aims at, measured on the files (../shared/real/README.md)."""
    median, p90, p99 = real_quantiles["street"]
    assert 0.02 < median < 0.06 and 0.08 < p90 < 0.2 and p99 > 5 * median


def hole_shares(panoramas: list[np.ndarray]) -> tuple[float, float]:
    """Missing pixels and isolated one-pixel holes, as shares of the pixels."""
    figures = hole_figures(np.stack([p[0] for p in panoramas]))
    return figures["empty"], figures["isolated_holes"]


@pytest.fixture(scope="module")
def real_holes():
    hdl32e = SENSORS["hdl32e"]
    nuscenes, pcap, indoor = (real_file(n) for n in
                              ("nuscenes_n015_lidar_top.pcd.bin", "hdl32e_road.pcap", "hdl32e_indoor.pcd"))
    streets = [hole_shares([scan_panorama(load_scan(nuscenes), hdl32e, nuscenes)]),
               hole_shares([scan_panorama(next(iter(read_sequence(pcap))), hdl32e, pcap)])]
    return {"street": np.mean(streets, axis=0),
            "indoor": np.array(hole_shares([scan_panorama(load_scan(indoor), hdl32e, indoor)]))}


@pytest.mark.parametrize("category", CATEGORIES)
def test_simulated_holes_match_the_real_scans(real_holes, category):
    """Isolated one-pixel holes within a factor of 1.5 of the real scans' (the indoor scan for
    parking_in, the streets' mean for the rest); urban's missing share too (simulator v5: v4
    had forest at 3.3 times the streets' isolated holes and urban missing 1.7 times theirs)."""
    missing, isolated = hole_shares([to_panorama(simulate_scan(category, s, i, 0))
                                     for s in range(3) for i in range(2)])
    real_missing, real_isolated = real_holes["indoor" if category == "parking_in" else "street"]
    ratio = isolated / real_isolated
    assert 1 / 1.5 < ratio < 1.5, f"{category}: isolated sim / real = {ratio:.2f}"
    if category == "urban":
        assert 1 / 1.5 < missing / real_missing < 1.5, f"missing sim / real = {missing / real_missing:.2f}"
