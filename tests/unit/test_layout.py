"""The package's layout: commands at the top and only there, and docs/developing.md's picture of
the tree matching the tree."""

import ast
import re
from pathlib import Path

from tests.helpers import REPO

ROOT = REPO
PACKAGE = ROOT / "src" / "mpo_lightning"


def _is_command(path: Path) -> bool:
    """A module that runs as ``python -m``: a ``main`` and a ``__main__`` guard."""
    tree = ast.parse(path.read_text())
    guard = any(isinstance(n, ast.If) and "__main__" in ast.unparse(n.test) for n in tree.body)
    return guard and any(isinstance(n, ast.FunctionDef) and n.name == "main" for n in tree.body)


def test_every_top_level_module_is_a_command_and_no_other_is():
    top = [p for p in PACKAGE.glob("*.py") if p.name != "__init__.py"]
    assert top and [p.name for p in top if not _is_command(p)] == []
    below = [p for p in PACKAGE.rglob("*.py") if p.parent != PACKAGE]
    assert [str(p.relative_to(PACKAGE)) for p in below if _is_command(p) or p.name == "__main__.py"] == []


def test_every_command_parses_its_arguments_one_way():
    """key=value through core.cli (train: Hydra), never a parser of its own."""
    top = [p for p in PACKAGE.glob("*.py") if p.name != "__init__.py"]
    own = [p.name for p in top if re.search(r"^import argparse|^from argparse", p.read_text(), re.M)]
    assert own == []
    parsed = {p.stem for p in top if re.search(r"parse_options\(|parse_key_values\(", p.read_text())}
    assert {p.stem for p in top} - parsed == {"train"}  # Hydra's


def test_no_source_file_reaches_500_lines():
    long = {str(p.relative_to(PACKAGE)): n for p in PACKAGE.rglob("*.py")
            if (n := len(p.read_text().splitlines())) >= 500}
    assert long == {}


def _layout_block() -> str:
    text = (ROOT / "docs" / "developing.md").read_text()
    return re.search(r"## Layout\n\n```\n(.*?)```", text, re.S).group(1)


def test_developing_md_lists_every_command_package_and_module():
    block = _layout_block()
    commands = block.split("src/mpo_lightning/", 1)[1].split("(each", 1)[0]
    listed = set(re.findall(r"\b[a-z_0-9]+\b", commands.split(":", 1)[1]))
    assert listed == {p.stem for p in PACKAGE.glob("*.py") if p.name != "__init__.py"}
    # each package as "  name/" (sub-packages deeper), its modules named in its description
    entries = re.findall(r"^( {2}| {4})([a-z_]+)/ +(.*?)(?=^ {0,4}[a-z_]+/ |\Z)", block, re.S | re.M)
    packages = {(len(indent) // 2, name): text for indent, name, text in entries}
    found = {p.parent for p in PACKAGE.rglob("__init__.py")} - {PACKAGE}
    found |= {p for p in PACKAGE.rglob("*") if p.is_dir() and any(p.glob("*.py"))} - {PACKAGE}
    want = {(len(p.relative_to(PACKAGE).parts), p.name) for p in found if "__pycache__" not in p.parts}
    assert want <= set(packages)  # every package; and a listed folder without code exists
    assert all((PACKAGE / name).is_dir() for depth, name in set(packages) - want if depth == 1)
    for path in found:
        text = packages[(len(path.relative_to(PACKAGE).parts), path.name)]
        words = set(re.findall(r"[a-z_0-9]+", text))
        missing = [p.stem for p in path.glob("*.py") if p.stem != "__init__" and p.stem not in words]
        assert missing == [], f"docs/developing.md: {path.name}/ does not name {missing}"
