"""``report DIR gate=true``: the gate's diagnosis fold by fold, from the runs' metrics.json."""

import json

from mpo_lightning.paper.gate import gate_table


def _part(d, r, one, n=120):
    return {"depth": {"acc": d, "confidence": 0.9}, "reflectance": {"acc": r, "confidence": 0.8},
            "one_right": one, "n": n}


def _run(root, fold, total, auroc, typicality=None, variant=None, shrink=None):
    test = {**_part(0.9, 0.95, 0.1), "auroc_w_reflectance": auroc, "w_reflectance": 0.4}
    if typicality:
        test["typicality"] = typicality
    run = root / (variant or "") / "adaptive_fusion" / "both" / f"fold={fold}"
    run.mkdir(parents=True)
    (run / "metrics.json").write_text(json.dumps({
        "model": "adaptive_fusion", "fold": fold, "total": total,
        "config": {"variant": variant, "model": {} if shrink is None else {"gate_shrink": shrink}},
        "gate": {"data": "train", "views": 1, "train": _part(0.99, 0.98, 0.01, 1080), "test": test}}))


def test_the_gate_table_gives_every_fold_and_the_typicality_column_where_the_runs_have_it(tmp_path):
    typ = {"depth": {"mean": 0.8, "auroc_wrong": 0.79}, "reflectance": {"mean": 0.6, "auroc_wrong": None}}
    _run(tmp_path, 0, 99.17, 0.7, typ, variant="lean")
    _run(tmp_path, 6, 91.94, None, typ, variant="lean")
    _run(tmp_path, 0, 98.33, 0.9)
    _run(tmp_path, 0, 98.33, 0.9, variant="shrunk", shrink=0.25)
    text = gate_table(tmp_path)
    plain, lean = text.split("**adaptive_fusion (lean)")
    lean, shrunk = lean.split("**adaptive_fusion (shrunk)")
    assert "typicality" not in plain and "| 0 |" in plain and "98.33 |" in plain
    assert "shrunk" not in plain + lean
    assert shrunk.startswith(": the gate trained on `gate_data=train`, 1 view a scan, its weights shrunk "
                             "by `gate_shrink=0.25`**")
    assert "typicality's AUROC for a wrong depth / reflectance" in lean
    rows = [line for line in lean.splitlines() if line.startswith("| 6 |")]
    assert rows and "| n/a | 0.40 | 0.79 / n/a | 91.94 |" in rows[0]
    header = next(line for line in lean.splitlines() if line.startswith("| fold"))
    rule = next(line for line in lean.splitlines() if line.startswith("|---"))
    assert header.count("|") == rows[0].count("|") == rule.count("|")  # a cell per column
    assert "Mean over 2 folds: fusion 95.56 %; AUROC 0.70 over the 1 folds" in lean
