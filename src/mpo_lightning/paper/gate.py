"""The adaptive fusion's gate, fold by fold, from its runs' ``metrics.json`` (``gate``): each
member's accuracy and confidence on the data the gate trained on and on the test scans, how
often exactly one member is right there, and whether the gate trusted the right one (the
AUROC of w_reflectance on those scans). ``python -m mpo_lightning.report DIR gate=true``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def _runs(root: Path) -> dict[str, dict[int, dict]]:
    """(variant (None: the table's own row), gate data) -> fold -> metrics, of every adaptive
    fusion run."""
    runs: dict = {}
    for path in sorted(Path(root).rglob("metrics.json")):
        m = json.loads(path.read_text())
        if m.get("model") == "adaptive_fusion" and "gate" in m:
            key = ((m.get("config") or {}).get("variant"), m["gate"]["data"])
            runs.setdefault(key, {})[int(m["fold"])] = m
    return runs


def _members(part: dict) -> str:
    d, r = part["depth"], part["reflectance"]
    return (f"{100 * d['acc']:.1f} ({d['confidence']:.2f}) / "
            f"{100 * r['acc']:.1f} ({r['confidence']:.2f})")


def _auroc(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def gate_table(root: Path) -> str:
    """One Markdown table per variant of the adaptive fusion's runs under ``root``."""
    out = []
    for (variant, _), folds in sorted(_runs(root).items(), key=lambda kv: (kv[0][0] or "", kv[0][1])):
        run = next(iter(folds.values()))
        first = run["gate"]
        views = f", {first['views']} view{'s' if first['views'] > 1 else ''} a scan"
        cross = f", cross-fitted in {first['folds']} groups of sets" if "folds" in first else ""
        shrink = ((run.get("config") or {}).get("model") or {}).get("gate_shrink", 1)
        shrunk = f", its weights shrunk by `gate_shrink={shrink:g}`" if shrink != 1 else ""
        val = all("val" in m["gate"] for m in folds.values())  # runs with a validation set
        typ = all("typicality" in m["gate"]["test"] for m in folds.values())  # gate_typicality
        out += [f"**adaptive_fusion{f' ({variant})' if variant else ''}: the gate trained on "
                f"`gate_data={first['data']}`{cross}{views}{shrunk}**", "",
                "| fold | its data: depth / reflectance right, % (confidence) | exactly one right | "
                + ("validation: depth / reflectance | exactly one right | " if val else "")
                + "test: depth / reflectance right, % (confidence) | exactly one right | "
                "AUROC of w_r | mean w_r | "
                + ("typicality's AUROC for a wrong depth / reflectance | " if typ else "")
                + "fusion, % |", "|---|---|---|---|---|---|---|---|"
                + ("---|---|" if val else "") + ("---|" if typ else "")]
        aurocs, totals = [], []
        for fold in sorted(folds):
            m = folds[fold]
            g, t = m["gate"]["train"], m["gate"]["test"]
            au = t.get("auroc_w_reflectance")
            aurocs += [au] if au is not None else []
            totals.append(m["total"])
            v = m["gate"]["val"] if val else None
            out.append(f"| {fold} | {_members(g)} | {100 * g['one_right']:.1f} % | "
                       + (f"{_members(v)} | {100 * v['one_right']:.1f} % | " if val else "")
                       + f"{_members(t)} | "
                       f"{100 * t['one_right']:.1f} % ({round(t['one_right'] * t['n'])} scans) | "
                       f"{_auroc(au)} | {t['w_reflectance']:.2f} | "
                       + (" / ".join(_auroc(t["typicality"][k]["auroc_wrong"])
                                     for k in ("depth", "reflectance")) + " | " if typ else "")
                       + f"{m['total']:.2f} |")
        out += ["", f"Mean over {len(folds)} folds: fusion {np.mean(totals):.2f} %; AUROC "
                f"{np.mean(aurocs):.2f} over the {len(aurocs)} folds where it is defined (min "
                f"{min(aurocs):.2f})." if aurocs else "", ""]
    return "\n".join(out)
