"""The paper's tables from runs: mean ± std test accuracy over folds from the ``metrics.json``
of any set of runs, beside the paper's numbers (Markdown, CSV, LaTeX). Missing folds show as
missing. The command is ``python -m mpo_lightning.report``."""

from __future__ import annotations

import csv
import io
import json
from importlib import resources
from pathlib import Path

import numpy as np

from .. import CATEGORIES
from ..core.errors import ConfigError
from ..core.io import atomic_write_text

TABLES_DIR = Path(__file__).resolve().parents[1] / "conf" / "table"


def load_table(name: str) -> dict:
    """``conf/table/<name>.yaml``: the table's sweeps (for the driver) and rows (for the report):
    each row (paper's table, input, approach = our model, our modality, variant), the variant
    (None where the row does not name one) the runs' ``variant``: the same model under other
    settings, in its own folder."""
    from omegaconf import OmegaConf

    path = TABLES_DIR / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(f"table={name!r}: no {path} (tables: "
                          f"{', '.join(sorted(p.stem for p in TABLES_DIR.glob('*.yaml')))})")
    spec = OmegaConf.to_container(OmegaConf.load(path))
    spec["rows"] = [(*r, None) if len(r) == 4 else tuple(r) for r in spec["rows"]]
    return spec


def table_names() -> list[str]:
    return sorted(p.stem for p in TABLES_DIR.glob("*.yaml"))


COLUMNS = [*CATEGORIES, "total"]
SHORT = {"coast": "Coast", "forest": "Forest", "parking_in": "In. P.", "parking_out": "Out. P.",
         "residential": "Res.", "urban": "Urban", "total": "Total"}


def paper_results() -> dict:
    text = resources.files("mpo_lightning").joinpath("resources/paper_results.csv").read_text()
    return {(r["table"], r["input"], r["approach"]): {c: float(r[c]) for c in COLUMNS}
            for r in csv.DictReader(io.StringIO(text))}


def collect(root: Path) -> dict:
    """(model, modality, variant) -> {fold: metrics} from every metrics.json under ``root``."""
    runs: dict = {}
    for path in sorted(Path(root).rglob("metrics.json")):
        try:
            m = json.loads(path.read_text())
            variant = (m.get("config") or {}).get("variant")
            runs.setdefault((m["model"], m["modality"], variant), {})[int(m["fold"])] = m
        except (OSError, ValueError, KeyError):
            continue  # an unreadable file is a missing fold, reported as such
    return runs


def build(root: Path, table: str = "table3", n_folds: int = 10) -> list[dict]:
    paper = paper_results()
    runs = collect(root)
    rows = []
    for key_table, inp, approach, modality, variant in load_table(table)["rows"]:
        folds = runs.get((approach, modality, variant), {})
        present = sorted(f for f in folds if f < n_folds)
        label = f"{approach} ({variant})" if variant else approach
        row = {"input": inp, "approach": label, "n_folds": len(present),
               "missing": [f for f in range(n_folds) if f not in folds],
               "paper": paper.get((key_table, inp, approach), {})}
        for c in COLUMNS:
            vals = [folds[f]["total"] if c == "total" else folds[f]["per_category"][c]
                    for f in present]
            row[c] = (float(np.mean(vals)), float(np.std(vals)) if len(vals) > 1 else 0.0) if vals else None
        rows.append(row)
    return rows


def _cell(row: dict, c: str, latex: bool = False) -> str:
    v, p = row[c], row["paper"].get(c)
    pm = r"$\pm$" if latex else "±"
    if v is None:
        return "missing" + (f" ({p:.2f})" if p is not None else "")
    s = f"{v[0]:.2f} {pm} {v[1]:.2f}"
    if p is not None:
        s += f" ({p:.2f}, {v[0] - p:+.2f})"
    return s


def _folds(row: dict, n: int) -> str:
    return f"{row['n_folds']}/{n}" + (f" (missing {','.join(map(str, row['missing']))})"
                                      if row["missing"] else "")


def to_markdown(rows: list[dict], title: str, n: int) -> str:
    head = ["Input", "Approach", "Folds", *[SHORT[c] for c in COLUMNS]]
    out = [f"### {title}", "",
           "Cells: mean ± population std (ddof 0) over folds (paper, ours − paper). Test accuracy in %.", "",
           "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        out.append("| " + " | ".join([r["input"], r["approach"], _folds(r, n),
                                      *[_cell(r, c) for c in COLUMNS]]) + " |")
    return "\n".join(out) + "\n"


def to_csv(rows: list[dict], n: int) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")  # LF, as keep-results copies it (as text)
    w.writerow(["input", "approach", "category", "mean", "std", "n_folds", "missing_folds",
                "paper", "diff"])
    for r in rows:
        for c in COLUMNS:
            v, p = r[c], r["paper"].get(c)
            w.writerow([r["input"], r["approach"], c, "" if v is None else f"{v[0]:.4f}",
                        "" if v is None else f"{v[1]:.4f}", r["n_folds"],
                        " ".join(map(str, r["missing"])), "" if p is None else p,
                        "" if v is None or p is None else f"{v[0] - p:.4f}"])
    return buf.getvalue()


def to_latex(rows: list[dict], title: str, n: int) -> str:
    lines = [r"\begin{table}[t]", r"\centering", rf"\caption{{{title}}}",
             r"\begin{tabular}{ll" + "c" * (len(COLUMNS) + 1) + "}", r"\toprule",
             "Input & Approach & Folds & " + " & ".join(SHORT[c].replace(".", r".\,") for c in COLUMNS)
             + r" \\", r"\midrule"]
    for r in rows:
        cells = [_cell(r, c, latex=True) for c in COLUMNS]
        lines.append(f"{r['input']} & {r['approach'].replace('_', chr(92) + '_')} & "
                     f"{r['n_folds']}/{n} & " + " & ".join(cells) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(lines) + "\n"


def write_tables(root: Path, table: str = "table3", out: Path | None = None, title: str = "",
                 n_folds: int = 10) -> Path:
    rows = build(root, table, n_folds)
    out = Path(out or root)
    title = title or f"{table}: accuracy over {n_folds} folds, runs under {root}"
    md = to_markdown(rows, title, n_folds)
    atomic_write_text(out / f"{table}.md", md)
    atomic_write_text(out / f"{table}.csv", to_csv(rows, n_folds))
    atomic_write_text(out / f"{table}.tex", to_latex(rows, title, n_folds))
    print(md)
    return out / f"{table}.md"
