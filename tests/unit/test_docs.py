"""The documentation: the site builds with every link and page in place (``mkdocs build
--strict``), and every command the README and the pages show exists."""

from __future__ import annotations

import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest

from tests.conftest import REPO

PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


def _shown(pattern: str) -> set[str]:
    return {m for page in PAGES for m in re.findall(pattern, page.read_text())}


@pytest.mark.e2e  # a real entry point end to end, or trains
def test_the_site_builds_strictly(tmp_path):
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(site)],
                       cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "site" / "sim-to-real" / "index.html").is_file()


@pytest.mark.e2e  # a real entry point end to end, or trains
def test_every_module_the_docs_run_answers_help():
    modules = _shown(r"python -m (mpo_lightning(?:\.[a-z0-9_]+)*)")
    assert {"mpo_lightning.train", "mpo_lightning.predict", "mpo_lightning.sim2real"} <= modules

    def helps(module):
        r = subprocess.run([sys.executable, "-m", module, "--help"], cwd=REPO, capture_output=True,
                           text=True, timeout=120)
        return module, r.returncode, (r.stdout + r.stderr)[-300:]

    with ThreadPoolExecutor(4) as pool:
        failed = [(m, rc, out) for m, rc, out in pool.map(helps, sorted(modules)) if rc != 0]
    assert not failed, failed


def test_every_make_target_the_docs_show_is_in_the_makefile():
    targets = set(re.findall(r"^([a-z][a-z0-9-]*):", (REPO / "Makefile").read_text(), re.M))
    shown = _shown(r"\bmake ([a-z][a-z0-9-]+)")
    assert shown and not shown - targets, sorted(shown - targets)


def test_no_tracked_text_file_names_a_development_machines_folder():
    """Only paths a user has, or placeholders (``OUTPUTS=DIR``); the results ledger too, whose
    runs ``keep-results`` makes placeless (``OUTPUTS/...``)."""
    files = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True,
                           check=True).stdout.split()
    found = []
    for name in files:
        if name == "tests/unit/test_docs.py":  # this test names them
            continue
        try:
            text = (REPO / name).read_text()
        except (UnicodeDecodeError, IsADirectoryError, FileNotFoundError):
            continue  # binary (figures, the fixture checkpoint)
        found += [f"{name}: {m}" for m in re.findall(r"/work/\S*|/home/\w+|scratch/\w+", text)]
    assert not found, found[:10]
