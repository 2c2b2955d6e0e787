"""The import layers of ``pyproject.toml`` ([tool.importlinter]) hold, and the check can fail.

import-linter counts function-level imports too, so a cycle cannot come back through a lazy
import. The list of ignored imports (known violations, each removed by a step of the engine
redesign) may only shrink.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).with_name("lint-imports")
#: the most ignored imports the contract may carry; lower it when a step removes one
MAX_IGNORED = 0


def _lint(src: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(src)}
    return subprocess.run([str(LINT), "--config", str(ROOT / "pyproject.toml"), "--no-cache"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def contract():
    if not LINT.exists():
        pytest.fail(f"{LINT} missing: install the test extras (pip install -e '.[test]')")
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]


def test_the_layers_hold(contract):
    run = _lint(ROOT / "src")
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert "1 kept, 0 broken" in run.stdout


def test_the_ignore_list_only_shrinks(contract):
    (layers,) = contract["contracts"]
    assert len(layers.get("ignore_imports", [])) <= MAX_IGNORED


def test_an_introduced_cycle_breaks_the_contract(contract, tmp_path):
    """A function-level import from a low layer (geometry) up to the CLI must be caught."""
    src = tmp_path / "src"
    shutil.copytree(ROOT / "src" / "twinlift", src / "twinlift",
                    ignore=shutil.ignore_patterns("__pycache__"))
    geometry = src / "twinlift" / "geometry.py"
    geometry.write_text(geometry.read_text()
                        + "\n\ndef _upward():\n    from twinlift.cli import main\n\n"
                          "    return main\n")
    run = _lint(src)
    assert run.returncode != 0
    assert "twinlift.geometry is not allowed to import twinlift.cli" in run.stdout, run.stdout
