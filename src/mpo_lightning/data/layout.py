"""The dataset's layout on disk: the scans of each category and set under ``data.root``, in the
Sparse MPO's folders (``<category>/<set>/<scan>``, the categories' names as found in the wild)
or its flat release (``class{c}_set{sss}_scan{nnnnn}.npy``); a set may be one recording."""

from __future__ import annotations

import re
from pathlib import Path

from .. import CATEGORIES
from ..core.errors import DatasetError
from .io import PANORAMA_SUFFIXES, SCAN_SUFFIXES
from .recordings import RECORDING_SUFFIXES, is_recording

# Folder names of the categories as found in the wild (the real distribution capitalises).
DEFAULT_CATEGORY_DIRS = {
    "coast": ["coast", "Coast"],
    "forest": ["forest", "Forest"],
    "parking_in": ["parking_in", "ParkingIn", "parkingin", "Parking_in", "indoor_parking"],
    "parking_out": ["parking_out", "ParkingOut", "parkingout", "Parking_out", "outdoor_parking"],
    "residential": ["residential", "Residential", "ResidentialArea"],
    "urban": ["urban", "Urban", "UrbanArea"],
}
_FLAT = re.compile(r"class(\d+)_set(\d+)_scan(\d+)\.npy$")


def _natural_key(name: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def list_dataset(root: Path, category_dirs: dict | None = None) -> list[tuple]:
    """(category, set, scan, file) of every scan under ``root``, in either layout:
    ``<root>/<category>/<set>/<scan>`` or flat ``class{c}_set{sss}_scan{nnnnn}.npy`` files.
    A set that is one recording is one entry (category, set, None, recording)."""
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"data.root={root}: no such directory")
    flat = sorted(p for p in root.iterdir() if p.is_file() and _FLAT.search(p.name))
    if flat:
        return _list_flat(root, flat)
    names = {**DEFAULT_CATEGORY_DIRS, **(category_dirs or {})}
    entries = []
    for category in CATEGORIES:
        found = [root / n for n in names[category] if (root / n).is_dir()]
        if not found:
            raise DatasetError(
                f"{root}: category {category!r} is missing (looked for a folder named "
                f"{' or '.join(names[category])}; map other names with data.category_dirs)")
        cat_dir = found[0]
        # a set is a folder of scans, or one recording (a bag, a pcap: one drive)
        set_dirs = sorted((p for p in cat_dir.iterdir() if p.is_dir() or is_recording(p)),
                          key=lambda p: _natural_key(p.name))
        if not set_dirs:
            raise DatasetError(f"{cat_dir}: no sets (expected <category>/<set>/<scan> folders, or "
                               f"recordings: {', '.join(RECORDING_SUFFIXES)})")
        for s, set_dir in enumerate(set_dirs):
            if is_recording(set_dir):
                entries.append((category, s, None, set_dir))  # its rotations are found at ingest
                continue
            scans = sorted((p for p in set_dir.iterdir()
                            if p.is_file() and p.suffix.lower() in SCAN_SUFFIXES + PANORAMA_SUFFIXES),
                           key=lambda p: _natural_key(p.name))
            if not scans:
                raise DatasetError(f"{set_dir}: empty set (no .pcd/.ply/.bin/.npy/.npz scans)")
            stems = [p.stem for p in scans]
            if len(set(stems)) != len(stems):
                dup = next(p for p in scans if stems.count(p.stem) > 1)
                raise DatasetError(f"{dup}: duplicate scan id {dup.stem!r} in {set_dir} "
                                   "(two files for one scan)")
            entries += [(category, s, i, p) for i, p in enumerate(scans)]
    _check_sets(root, entries)
    return entries


def _list_flat(root: Path, files: list[Path]) -> list[tuple]:
    parsed = [(tuple(int(g) for g in _FLAT.search(p.name).groups()), p) for p in files]
    classes = sorted({c for (c, _, _), _ in parsed})
    if len(classes) != len(CATEGORIES):
        raise DatasetError(f"{root}: flat layout has classes {classes}, expected {len(CATEGORIES)}")
    # Set numbers are ranked within each category: a release that numbers sets across
    # categories (coast 1-10, forest 11-20, ...) still gives fold k set k of every category.
    sets = {c: sorted({s for (ci, s, _), _ in parsed if ci == c}) for c in classes}
    seen = set()
    entries = []
    for (c, s, n), p in parsed:
        if (c, s, n) in seen:
            raise DatasetError(f"{p}: duplicate scan id class{c} set{s} scan{n}")
        seen.add((c, s, n))
        entries.append((CATEGORIES[classes.index(c)], sets[c].index(s), n, p))
    _check_sets(root, entries)
    return entries


def _check_sets(root: Path, entries: list[tuple]) -> None:
    per_cat = {c: {e[1] for e in entries if e[0] == c} for c in CATEGORIES}
    n_sets = max(len(s) for s in per_cat.values())
    for c, sets in per_cat.items():
        if len(sets) != n_sets:
            raise DatasetError(f"{root}: category {c!r} has {len(sets)} sets, others {n_sets}; "
                               "every category needs the same sets for the folds")
